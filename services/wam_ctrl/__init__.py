"""services.wam_ctrl"""
