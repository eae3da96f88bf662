#!/usr/bin/env bash
# The main job: create the environment, then run the whole stack on the embedded default.
source "$(dirname "$0")/env.sh"
exec mobman main "$@"
