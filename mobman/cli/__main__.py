"""``python -m mobman.cli``: the ``mobman`` command."""

from mobman.cli import main

main()
