"""fgs.quality"""
