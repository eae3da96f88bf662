"""mobman.runtime: config loading, process launching, loop pacing, the controller host, components."""
