#!/usr/bin/env bash
# Every wheel the image needs, for containers that reach no package index:
#   bash scripts/wheelhouse.sh [DIR]   (default DIR: wheelhouse, in the build context)
# then: docker build --build-arg WHEELHOUSE=DIR …  (the Dockerfile installs with --no-index).
#
# pip download on the host for the image's Python (3.11: python:3.11-slim and bookworm's
# python3 alike) and manylinux x86_64, whatever the host's own Python is. DIR is a cache: a
# second run only fetches what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
DIR=${1:-wheelhouse}
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] && PY=.venv/bin/python
mkdir -p "$DIR"
"$PY" -m pip download -q -d "$DIR" --only-binary=:all: --python-version 3.11 \
  --platform manylinux2014_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux_2_28_x86_64 \
  ".[viz]" setuptools wheel pip 2>&1 | grep -v "^WARNING: Location" || true
echo "$DIR: $(ls "$DIR" | wc -l) wheels, $(du -sm "$DIR" | cut -f1) MB"
