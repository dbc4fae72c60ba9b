#!/usr/bin/env bash
# Runs all of locoman's tests, from a fresh clone: set up (idempotent), then pytest.
# Arguments go to pytest, e.g.:  scripts/test.sh -k interfaces -x
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/scripts/setup.sh"
# shellcheck source=env.sh
source "$root/scripts/env.sh"
cd "$root"
exec python -m pytest "$@"
