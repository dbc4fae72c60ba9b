# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# LM7 (paper, Table 3, Fig. 11e-h): MAR loco-manipulation (locomotion graph of 22 nodes, 52
# candidate manipulation plans). Here: from the scene's start (ee_l on backplane/pm1p0),
# move tile_19 into the slot backplane/pp4m2 with the torso end effector (ASSUMED: the
# paper's modes allow a walk then torso manipulation; which LM task uses it is not
# published). The walk leaves both arms latched: the trailing one must unlatch first.
# ASSUMED for LM6..LM10: Fig. 11 is not published in detail. The task is the one the scene
# is set up for (see M6): tile_19 (12 kg) from its parking support backplane/pp5m3 into the
# empty slot backplane/pp4m2 at rotation index 1 (as the installed tiles), or to the other
# free edge support backplane/pp5m2; the start is far enough for the planner to relocate
# first (the paper's locomotion graphs have 2 to 98 nodes). The planner chooses the base,
# the grounding and the grasp (eq. 2); its candidate count is "candidates" in the result.
# TODAY THE PLAN IS WRONG: it plans (2 steps, then the torso) but leaves the trailing arm
# latched on its support while the torso moves, a closed chain (issue 10, defect 2), which
# the issue reports never validates. test/test_mar_tasks.py holds it as a strict xfail.
task: 3  # LOCO_MANIPULATION
object_id: tile_19
place_support: backplane/pp4m2
place_rotation_index: 1
end_effector: torso_ee
seed: 1
