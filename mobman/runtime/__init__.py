"""mobman.runtime"""
