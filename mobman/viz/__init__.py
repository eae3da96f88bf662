"""mobman.viz: Rerun logging (rerun_log, blueprint, convert, live), Foxglove types, PNG plots.

Import the submodules directly; this package imports nothing heavy (models, control and ident
never import it).
"""
