#!/usr/bin/env bash
# The static checks CI runs before the tests (.ci/run): ruff lint, ruff format --check, mypy
# (strict on models, control, ident, msgs; a ratchet on the rest's error count,
# scripts/mypy_ratchet.py) and the import rules of ARCHITECTURE.md (tests/test_architecture.py and
# the two import tests). Each check runs even when an earlier one failed; the exit status is
# non-zero if any failed.
set -uo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
set +e
failed=()
step() {
  local name=$1
  shift
  echo "== lint: $name"
  "$@" || failed+=("$name")
}
step "ruff check" ruff check .
step "ruff format --check" ruff format --check .
step "mypy" python scripts/mypy_ratchet.py
step "import rules" python -m pytest -q -p no:cacheprovider \
  tests/test_architecture.py tests/test_control_imports.py tests/test_ident_imports.py
if [ "${#failed[@]}" -ne 0 ]; then
  echo "lint: FAILED: ${failed[*]}" >&2
  exit 1
fi
echo "lint: all checks passed"
