#!/usr/bin/env bash
# Sets locoman up from nothing: a project-local virtual environment (.venv) with the pinned
# wheels of requirements.lock, then a colcon build of src/ into install/.
# Idempotent: when requirements.lock is unchanged the install is skipped, and colcon only
# rebuilds what changed. Writes nothing outside the project's folder.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
venv=$root/.venv
python=${LOCOMAN_PYTHON:-python3.11}
quiet=${LOCOMAN_QUIET:-0}
say() { [ "$quiet" = 1 ] || echo "locoman setup: $*"; }

if ! command -v "$python" >/dev/null; then
  echo "locoman setup: $python not found; install Python 3.11 or set LOCOMAN_PYTHON" >&2
  exit 1
fi

want=$(sha256sum requirements.lock | cut -d' ' -f1)
stamp=$venv/.locoman-lock.sha256
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
  say "installing the pinned wheels into .venv (first run, or requirements.lock changed)"
  [ -x "$venv/bin/python" ] || "$python" -m venv "$venv"
  log=$venv/pip-install.log
  if ! "$venv/bin/pip" install --disable-pip-version-check -r requirements.lock >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    echo "locoman setup: pip install failed; the whole log is $log" >&2
    exit 1
  fi
  # The message wheels were built in a manylinux container, and their CMake export files name
  # that machine's Python and NumPy include directories (/opt/python/cp311-cp311/...). CMake's
  # generate step rejects an interface target whose include directory does not exist, so a
  # package that depends on trajectory_msgs does not build until those paths point at this
  # environment's. Rewrite them in the copies inside .venv (and only where they occur, so
  # untouched files keep their timestamps and CMake does not re-run for nothing).
  py_inc=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
  np_inc=$("$venv/bin/python" -c 'import numpy; print(numpy.get_include())')
  # (None left is fine: a .venv set up before has them rewritten already; grep then exits 1.)
  { grep -rlF /opt/python/cp311-cp311 "$venv/share" --include='*.cmake' || true; } | while read -r f; do
    sed -i -e "s#/opt/python/cp311-cp311/include/python3.11#$py_inc#g" \
           -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$np_inc#g" "$f"
  done
  rm -rf build/locoman_msgs  # its CMake cache may hold the old paths
  echo "$want" >"$stamp"
fi

# The report's test opens the HTML in headless Chromium (Debian's package). Install it when it
# is missing and we may (root, apt-get present); otherwise that test says what to install.
if ! command -v chromium >/dev/null && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  say "installing Debian's chromium (for the HTML report's test)"
  log=$root/log/setup-chromium.log
  mkdir -p "$root/log"
  if ! { apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y \
         --no-install-recommends chromium fonts-dejavu-core; } >"$log" 2>&1; then
    tail -n 20 "$log" >&2
    echo "locoman setup: installing chromium failed (the whole log is $log); the report's" \
         "test will be skipped with that reason" >&2
  fi
fi

# shellcheck source=env.sh
source "$root/scripts/env.sh"
say "building the workspace (colcon)"
log=$root/log/setup-build.log
mkdir -p "$root/log"
if ! colcon --log-level error build --symlink-install --event-handlers console_direct- \
     summary- >"$log" 2>&1; then
  tail -n 40 "$log" >&2
  echo "locoman setup: colcon build failed; the whole log is $log" >&2
  exit 1
fi
# Re-source so that packages built for the first time are on the paths of this shell.
source "$root/scripts/env.sh"

say "ready. In a shell, use it with:  source scripts/env.sh"
say "  start the nodes:  scripts/launch.sh      talk to them:  locoman --help"
