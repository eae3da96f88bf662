"""The recorder service: records the stack's key expressions to MCAP (``mobman bag record``)."""
