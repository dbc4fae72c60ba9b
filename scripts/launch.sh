#!/usr/bin/env bash
# Starts locoman's nodes (contact_planner, path_planner, validator, executor), each with its parameter
# file from config/, and stops them all on Ctrl-C or SIGTERM, leaving no process behind.
#
#   scripts/launch.sh [--no-respawn] [ROS arguments...]     e.g.  scripts/launch.sh -r __ns:=/other
#
# ROS arguments are passed to every node. A node that dies is started again after 1 s, at
# most 3 times within 60 s (then everything stops, with its status); with --no-respawn the
# first node that exits stops the others. Nodes stop when this script dies, even by SIGKILL.
# Exit status: 130 after SIGINT, 143 after SIGTERM (every node stopped, given 5 s each before
# SIGKILL); 3 when locoman's endpoints already have servers on this ROS_DOMAIN_ID (a second
# launch: nothing started); 1 when set-up is missing or a node could not start (its message
# says why); else the status of the node that ended the launch.
set -uo pipefail
# Traps first: a signal that arrives while the script starts must still end it cleanly
# (with its status, not killed by the signal). While the environment is sourced they only
# note the signal, so that its commands finish (a pipe cut short there prints a traceback).
early=
trap 'early=130' INT
trap 'early=143' TERM
pids=()
stopping=0
stop() {
  [ "$stopping" = 1 ] && return
  stopping=1
  local pid
  # SIGTERM, not SIGINT: a node started in the background of a script ignores SIGINT.
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null; done
  # A node answers its work in progress and exits within 2 s; give it 5, then make sure.
  for _ in $(seq 50); do
    local alive=0
    for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [ "$alive" = 0 ] && break
    sleep 0.1
  done
  for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null; done
  wait 2>/dev/null
}

respawn=1
if [ "${1:-}" = --no-respawn ]; then respawn=0; shift; fi
max_restarts=3 restart_window=60 restart_delay=1

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck source=env.sh
source "$root/scripts/env.sh" || exit 1
cd "$root"
# Keep discovery on this machine unless the caller chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
[ -n "$early" ] && exit "$early"
trap 'stop; exit 130' INT
trap 'stop; exit 143' TERM
trap 'stop' EXIT

# Foreground commands hold back the traps until they end: run them in the background and
# wait, which a signal interrupts.
in_background() {
  "$@" &
  pids+=($!)
  wait $!
  local status=$?
  unset 'pids[-1]'
  return $status
}

# A second set of nodes on the same endpoints would answer every request twice.
in_background python -m locoman_planner.ros.served "$@"
case $? in
  0) ;;
  3) exit 3 ;;
  *) echo "locoman launch: could not check the ROS graph for other servers" >&2; exit 1 ;;
esac

declare -A node_pid package_of restarts
names=(contact_planner path_planner validator executor)
package_of=([contact_planner]=locoman_planner [path_planner]=locoman_planner
            [validator]=locoman_validator [executor]=locoman_planner)
start() {  # node name; the ROS arguments are the script's
  local exe=$1
  local pkg=${package_of[$exe]}
  local path=$root/install/$pkg/lib/$pkg/$exe
  if [ ! -x "$path" ]; then
    echo "locoman launch: $path is missing; run scripts/setup.sh first" >&2
    exit 1
  fi
  # The node watches this script's pid and stops when it dies (ros/runtime.py).
  LOCOMAN_LAUNCHER_PID=$$ "$path" --ros-args --params-file "$root/config/$exe.yaml" \
    "${ros_args[@]}" &
  node_pid[$exe]=$!
  pids=("${node_pid[@]}")
}
ros_args=("$@")
for name in "${names[@]}"; do start "$name"; done

while true; do
  # Wait until a node exits (or a signal arrives and its trap runs).
  dead_pid=
  wait -n -p dead_pid "${pids[@]}"
  status=$?
  [ -z "$dead_pid" ] && continue
  dead=
  for name in "${names[@]}"; do [ "${node_pid[$name]}" = "$dead_pid" ] && dead=$name; done
  if [ "$respawn" = 0 ]; then
    echo "locoman launch: $dead exited (status $status); stopping the others" >&2
    stop
    exit "$status"
  fi
  if [ "$status" = 1 ]; then  # could not start (bad parameters): starting it again won't help
    echo "locoman launch: $dead could not start (status 1, see its message); stopping" >&2
    stop
    exit 1
  fi
  now=$(date +%s)
  recent=()
  for t in ${restarts[$dead]:-}; do [ $((now - t)) -lt $restart_window ] && recent+=("$t"); done
  if [ "${#recent[@]}" -ge $max_restarts ]; then
    echo "locoman launch: $dead exited (status $status) after $max_restarts restarts within" \
         "${restart_window} s; stopping the others" >&2
    stop
    exit "$status"
  fi
  recent+=("$now")
  restarts[$dead]="${recent[*]}"
  echo "locoman launch: $dead exited (status $status); restarting it in ${restart_delay} s" \
       "(restart ${#recent[@]} of at most $max_restarts within ${restart_window} s)" >&2
  unset "node_pid[$dead]"
  pids=("${node_pid[@]}")
  in_background sleep "$restart_delay"
  start "$dead"
done
