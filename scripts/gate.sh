#!/usr/bin/env bash
# The CPU regression gate (benchmarks/gate.py): the twil_wam stack's CPU per simulated tick,
# colocated and isolated, and the recorder's, against the bare PyBullet tick's, the least of 3
# trials each, checked against benchmarks/gate_reference.json. Exit 1 when a figure is over its limit.
source "$(dirname "$0")/env.sh"
exec python benchmarks/run.py --gate --json out/gate.json "$@"
