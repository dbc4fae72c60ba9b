#!/usr/bin/env bash
# Runs all of locoman's tests, from a fresh clone: set up (idempotent), the lint (ruff,
# configured in ruff.toml), then pytest (test/test_layers.py checks the module graph).
# Arguments go to pytest, e.g.:  scripts/test.sh -k interfaces -x
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/scripts/setup.sh"
# shellcheck source=env.sh
source "$root/scripts/env.sh"
cd "$root"
ruff check --quiet . || { echo "locoman test: ruff found the problems above" >&2; exit 1; }
exec python -m pytest "$@"
