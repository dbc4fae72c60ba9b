#!/usr/bin/env bash
# Runs all of locoman's tests, from a fresh clone: set up (idempotent), then pytest.
# Arguments go to pytest, e.g.:  scripts/test.sh -k interfaces -x
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/scripts/setup.sh"
# shellcheck source=env.sh
source "$root/scripts/env.sh"
cd "$root"
# Two processes (this machine's two cores), each given a whole test file at a time: a file's
# tests run in their order and share its module fixtures, and each process has a ROS domain
# of its own (conftest.py). `-n 0` runs everything in this process.
exec python -m pytest -n 2 --dist loadfile "$@"
