"""mobman.ident"""
