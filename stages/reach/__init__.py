"""fgs.reach"""
