# Two chained tasks (scripts/demo.sh runs this one): the WM walks to servicer/s3, then, from
# where the walk left it and without relocating, moves module_2 onto client/c2. The second
# task is a MANIPULATION: it can be planned only from the first one's end (from the scene's
# start, client/c2 is out of reach).
name: mosar_walk_and_place
scene: mosar_demonstrator
defaults:
  validate: true
  time_scale: 5.0    # a preview: the simulated robot replays 5 times faster than planned
  goal: {seed: 1, max_planning_time: 120}
tasks:
  - name: walk to servicer/s3
    goal: {task: 1, target_support: servicer/s3}
  - name: module_2 to client/c2
    goal: {task: 2, object_id: module_2, place_support: client/c2}
