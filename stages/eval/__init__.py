"""fgs.eval"""
