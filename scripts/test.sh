#!/usr/bin/env bash
# All tests: create the environment, then run pytest. Exit 5 (no tests collected) is a failure.
source "$(dirname "$0")/env.sh"
exec python -m pytest "$@"
