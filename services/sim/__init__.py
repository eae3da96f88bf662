"""services.sim"""
