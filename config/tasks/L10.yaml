# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# L10 (paper, Table 1, Fig. 9e): MAR locomotion traversing the whole telescope (the paper's
# graph has 112 nodes). Here: ee_l starts on backplane/pm5p0, the lattice's edge at (-3, 0),
# and walks to backplane/pp5p0, the opposite edge at (3, 0): 6 m, the telescope's width,
# across the centre tile and both rings.
# ASSUMED: Fig. 9e's supports are not published; edge to opposite edge recreates "the whole
# telescope". The start pose is the robot's home (standing on ee_l).
# CANNOT BE PLANNED TODAY: TIMED_OUT in the default 30 s; with 300 s the search stops at its
# fixed cap of 400 states (locomotion.py max_nodes) and answers NO_CONTACT_SEQUENCE after
# about 180 s (issue 10, defect 3). The task is kept as the paper's, not shortened.
task: 1  # LOCOMOTION
start: {grounded_end_effector: ee_l, base_support: backplane/pm5p0, base_rotation_index: 1}
target_support: backplane/pp5p0
seed: 1
