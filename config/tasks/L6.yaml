# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# L6 (paper, section 5.3, Table 1, Fig. 9a): MAR locomotion of one step (the paper's graph
# has 2 nodes: the start and the target). Here: from the scene's start (ee_l on
# backplane/pm1p0, at (-0.6, 0)) over the edge of tile_10 to backplane/pp1m1 at
# (0.3, -0.52), 1.04 m away; ee_r latches there.
# ASSUMED: Fig. 9a's supports are not published; any support one step away recreates it.
# The YAML syntax of `ros2 action send_goal`:  locoman plan --goal-file config/tasks/L6.yaml
# (with the nodes on this scene: scripts/launch.sh -p scene_file:=config/scenes/mirror_telescope.yaml).
task: 1  # LOCOMOTION
target_support: backplane/pp1m1
seed: 1
