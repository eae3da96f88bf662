"""Thesis chapter 5 experiments as scenarios.

The simulator and the controller hosts as separate processes in lockstep over Zenoh
(:mod:`mobman.scenarios.harness`), a JSON summary and PNG plots.

One module per scenario, each with ``run(...) -> dict`` (the summary) and ``plot(data, directory)``.
"""
