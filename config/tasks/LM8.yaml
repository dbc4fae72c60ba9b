# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# LM8 (paper, Table 3, Fig. 11i-l): MAR loco-manipulation from the other side of the
# centre (locomotion graph of 19 nodes, 44 candidate manipulation plans). Here: ee_l
# starts on backplane/pm3p2 at (-1.2, 1.04), 4.2 m from tile_19, and the MAR re-parks
# tile_19 on backplane/pp5m2 with any end effector, any rotation index.
# ASSUMED for LM6..LM10: Fig. 11 is not published in detail. The task is the one the scene
# is set up for (see M6): tile_19 (12 kg) from its parking support backplane/pp5m3 into the
# empty slot backplane/pp4m2 at rotation index 1 (as the installed tiles), or to the other
# free edge support backplane/pp5m2; the start is far enough for the planner to relocate
# first (the paper's locomotion graphs have 2 to 98 nodes). The planner chooses the base,
# the grounding and the grasp (eq. 2); its candidate count is "candidates" in the result.
# CANNOT BE PLANNED TODAY in the default 30 s: TIMED_OUT in the locomotion search after
# about 950 candidate evaluations (issue 10, defect 4); with a 300 s budget it plans (2 steps
# to backplane/pm1p1, then ee_r re-parks the tile) in about 50 s. Kept as the paper's.
task: 3  # LOCO_MANIPULATION
start: {grounded_end_effector: ee_l, base_support: backplane/pm3p2, base_rotation_index: 1}
object_id: tile_19
place_support: backplane/pp5m2
seed: 1
