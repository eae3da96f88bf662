"""mobman.record: recording the bus to MCAP files, reading and playing them back."""
