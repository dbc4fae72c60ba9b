# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# L9 (paper, Table 1, Fig. 9d): MAR locomotion over most of the telescope (the paper's
# graph has 71 nodes). Here: ee_l starts on backplane/pm5p0, the lattice's edge at (-3, 0),
# and walks to backplane/pp3p1 at (2.1, 0.52), 5.13 m away, across the centre.
# ASSUMED: Fig. 9d's supports are not published; distances grow from L6 to L10. The start
# pose is the robot's home (standing on ee_l), as in the scene's initial state.
# Today (core planner, seed 1, bench/tasks.py): 2 steps in about 27 s, at the edge of the
# default 30 s budget (190 candidate steps evaluated): TIMED_OUT when the machine is busy.
task: 1  # LOCOMOTION
start: {grounded_end_effector: ee_l, base_support: backplane/pm5p0, base_rotation_index: 1}
target_support: backplane/pp3p1
seed: 1
