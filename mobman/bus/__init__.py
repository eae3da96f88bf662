"""mobman.bus"""
