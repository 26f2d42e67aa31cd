"""fgs.realize"""
