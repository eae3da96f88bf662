"""mobman.viz"""
