"""services.twil_ctrl"""
