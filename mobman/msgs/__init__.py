"""mobman.msgs"""
