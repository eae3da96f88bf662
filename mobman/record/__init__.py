"""mobman.record"""
