# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# LM10 (paper, Table 3, Figs. 11-16): MAR loco-manipulation across the telescope (the
# paper's locomotion graph has 98 nodes, 53 candidate manipulation plans, and the plan
# alternates the grounding arm several times). Here: ee_l starts on backplane/pm5p0, the
# lattice's far edge at (-3, 0), 5.3 m from tile_19, and the MAR moves tile_19 into the
# slot backplane/pp4m2 with any end effector.
# ASSUMED for LM6..LM10: Fig. 11 is not published in detail. The task is the one the scene
# is set up for (see M6): tile_19 (12 kg) from its parking support backplane/pp5m3 into the
# empty slot backplane/pp4m2 at rotation index 1 (as the installed tiles), or to the other
# free edge support backplane/pp5m2; the start is far enough for the planner to relocate
# first (the paper's locomotion graphs have 2 to 98 nodes). The planner chooses the base,
# the grounding and the grasp (eq. 2); its candidate count is "candidates" in the result.
# CANNOT BE PLANNED TODAY in the default 30 s: TIMED_OUT in the locomotion search. With a
# 300 s budget it plans in about 230 s (2 steps to backplane/pm1p0, then ee_r moves the
# tile), after 1161 graph nodes over the locomotion searches towards one candidate base
# after another (issue 10, defects 3 and 4). Kept as the paper's, not shortened.
task: 3  # LOCO_MANIPULATION
start: {grounded_end_effector: ee_l, base_support: backplane/pm5p0, base_rotation_index: 1}
object_id: tile_19
place_support: backplane/pp4m2
place_rotation_index: 1
seed: 1
