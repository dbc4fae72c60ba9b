# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# LM6 (paper, section 5.3, Table 3, Fig. 11a-d): MAR loco-manipulation with a short
# relocation (the paper's locomotion graph has 2 nodes; 57 candidate manipulation plans).
# Here: from the scene's start (ee_l on backplane/pm1p0, at (-0.6, 0)), 2.6 m from the
# slot, move tile_19 into backplane/pp4m2 with any end effector.
# ASSUMED for LM6..LM10: Fig. 11 is not published in detail. The task is the one the scene
# is set up for (see M6): tile_19 (12 kg) from its parking support backplane/pp5m3 into the
# empty slot backplane/pp4m2 at rotation index 1 (as the installed tiles), or to the other
# free edge support backplane/pp5m2; the start is far enough for the planner to relocate
# first (the paper's locomotion graphs have 2 to 98 nodes). The planner chooses the base,
# the grounding and the grasp (eq. 2); its candidate count is "candidates" in the result.
task: 3  # LOCO_MANIPULATION
object_id: tile_19
place_support: backplane/pp4m2
place_rotation_index: 1
seed: 1
