"""fgs.viz"""
