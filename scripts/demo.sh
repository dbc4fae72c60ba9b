#!/usr/bin/env bash
# locoman's main job, from a fresh clone: set up, start the nodes, and use them.
# It draws both robots in their scenes, checks that every endpoint answers over DDS, then
# plans the paper's D3 loco-manipulation through the action, has the validation layer check
# it by simulation, and prints the plan's summary; then writes the plan's HTML report (3D
# replay, plots, locomotion graph, the validator's profiles) and its ROS 2 bag (MCAP); and
# runs a short campaign of two chained tasks, executed on the simulated robot.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$root/scripts/setup.sh"
# shellcheck source=env.sh
source "$root/scripts/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}

mkdir -p "$root/out"
for scene in mosar_demonstrator mirror_telescope; do
  echo "locoman demo: the $scene scene"
  locoman scene "$root/config/scenes/$scene.yaml" --png "$root/out/$scene.png" | tail -n 1
done

logdir=$root/log/demo
mkdir -p "$logdir"
echo "locoman demo: starting the nodes (logs in log/demo/nodes.log)"
"$root/scripts/launch.sh" >"$logdir/nodes.log" 2>&1 &
launch=$!
trap 'kill -TERM "$launch" 2>/dev/null; wait "$launch" 2>/dev/null || true' EXIT

echo "locoman demo: calling every endpoint"
locoman --timeout 20 status

echo
echo "locoman demo: planning D3 (config/tasks/D3.yaml): relocate one step, then move module_4"
echo "              from the servicer to the client; then validate it by simulation"
locoman --timeout 30 plan --validate --goal-file "$root/config/tasks/D3.yaml" \
  --output "$root/out/D3_plan.yaml" --graph "$root/out/D3_graph.yaml"

echo
echo "locoman demo: the plan's report (open it in a browser) and its bag (open it in Foxglove)"
locoman --timeout 30 report "$root/out/D3_plan.yaml" --graph "$root/out/D3_graph.yaml" \
  --validate --html "$root/out/D3_report.html"
locoman export "$root/out/D3_plan.yaml" --mcap "$root/out/D3_plan.mcap"

echo
echo "locoman demo: a campaign of two chained tasks (config/campaigns/mosar_walk_and_place.yaml):"
echo "              walk to servicer/s3, then from there, without relocating, move module_2 onto"
echo "              client/c2; each task is planned from the world state the one before left,"
echo "              validated, and executed on the simulated robot (5 times faster than planned)"
rm -rf "$root/out/campaign"  # this demo's own log and plans from an earlier run
locoman --timeout 30 campaign "$root/config/campaigns/mosar_walk_and_place.yaml" \
  --log "$root/out/campaign/mosar_walk_and_place.jsonl" --plans "$root/out/campaign"
