"""fgs.extract"""
