#!/usr/bin/env bash
# Starts locoman's nodes (contact_planner, path_planner, validator), each with its parameter
# file from config/, and stops them all on Ctrl-C or SIGTERM, leaving no process behind.
# Arguments are passed to every node as ROS arguments, e.g.:  scripts/launch.sh -r __ns:=/other
# If one node exits by itself, the others are stopped too and its exit status is returned.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck source=env.sh
source "$root/scripts/env.sh" || exit 1
cd "$root"
# Keep discovery on this machine unless the caller chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}

pids=()
start() {  # package executable [ROS arguments...]
  local pkg=$1 exe=$2
  shift 2
  local path=$root/install/$pkg/lib/$pkg/$exe
  if [ ! -x "$path" ]; then
    echo "locoman launch: $path is missing; run scripts/setup.sh first" >&2
    exit 1
  fi
  "$path" --ros-args --params-file "$root/config/$exe.yaml" "$@" &
  pids+=($!)
}

stopping=0
stop() {
  [ "$stopping" = 1 ] && return
  stopping=1
  local pid
  # SIGTERM, not SIGINT: a node started in the background of a script ignores SIGINT.
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null; done
  # Give each node 5 s to shut down cleanly, then make sure.
  for _ in $(seq 50); do
    local alive=0
    for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [ "$alive" = 0 ] && break
    sleep 0.1
  done
  for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null; done
  wait 2>/dev/null
}

trap 'stop; exit 130' INT
trap 'stop; exit 143' TERM
trap 'stop' EXIT

start locoman_planner contact_planner "$@"
start locoman_planner path_planner "$@"
start locoman_validator validator "$@"

# Wait until any node exits (or a signal arrives and the trap runs).
wait -n "${pids[@]}"
status=$?
echo "locoman launch: a node exited (status $status); stopping the others" >&2
stop
exit "$status"
