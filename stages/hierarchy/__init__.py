"""fgs.hierarchy"""
