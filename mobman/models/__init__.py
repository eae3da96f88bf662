"""mobman.models"""
