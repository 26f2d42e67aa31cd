"""fgs.hand"""
