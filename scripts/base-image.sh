#!/usr/bin/env bash
# A Debian bookworm base image with python3, from Debian's packages, for sites that cannot pull
# python:3.11-slim: bash scripts/base-image.sh [NAME]   (root; default NAME mobman-base:bookworm)
#
# debootstrap --variant=minbase into a temporary folder (as apt is configured: Debian's mirror),
# then `docker import`. Does nothing when NAME exists. About a minute.
set -euo pipefail
NAME=${1:-mobman-base:bookworm}
if docker image inspect "$NAME" >/dev/null 2>&1; then
  echo "$NAME: present"
  exit 0
fi
command -v debootstrap >/dev/null || DEBIAN_FRONTEND=noninteractive apt-get install -y -q debootstrap >/dev/null
rootfs=$(mktemp -d)
trap 'rm -rf "$rootfs"' EXIT
debootstrap --variant=minbase --include=python3,python3-venv,ca-certificates bookworm "$rootfs" >/dev/null
tar -C "$rootfs" -c . | docker import - "$NAME" >/dev/null
echo "$NAME: built with debootstrap ($(docker image inspect -f '{{.Size}}' "$NAME" | awk '{printf "%.0f MB", $1 / 1e6}'))"
