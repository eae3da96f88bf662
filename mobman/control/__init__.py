"""mobman.control"""
