"""services.supervisor"""
