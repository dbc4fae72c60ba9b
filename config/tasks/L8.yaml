# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# L8 (paper, Table 1, Fig. 9c): MAR locomotion over half the telescope (the paper's graph
# has 47 nodes). Here: from the scene's start (ee_l on backplane/pm1p0, at (-0.6, 0)) to
# backplane/pp5m5, the lattice's corner at (1.5, -2.6), 3.34 m away, past the tiles of the
# centre and the first ring.
# ASSUMED: Fig. 9c's supports are not published; distances grow from L6 to L10.
# Today (core planner, seed 1, bench/tasks.py): 2 steps in about 17 s, over the 5 s target:
# the best-first search evaluates most one-step candidates from the start (126 here).
task: 1  # LOCOMOTION
target_support: backplane/pp5m5
seed: 1
