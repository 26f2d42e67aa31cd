"""fgs.geometry"""
