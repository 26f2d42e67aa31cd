"""fgs.plan"""
