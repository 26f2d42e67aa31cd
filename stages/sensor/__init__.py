"""fgs.sensor"""
