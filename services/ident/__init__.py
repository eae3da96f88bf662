"""services.ident"""
