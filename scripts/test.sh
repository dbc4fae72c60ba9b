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
# Two processes (this machine's two cores), each given a whole test file at a time: a file's
# tests run in their order and share its module fixtures, and each process has a ROS domain
# of its own (conftest.py). `-n 0` runs everything in this process.
exec python -m pytest -n 2 --dist loadfile "$@"
