# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# LM9 (paper, Table 3, Fig. 11m-p): MAR loco-manipulation starting on the other arm
# (locomotion graph of 23 nodes, 37 candidate manipulation plans). Here: ee_r starts on
# backplane/pm1m3 at (-1.5, -1.56), 3.6 m from tile_19 (the robot's home with the arms
# swapped), and the MAR moves tile_19 into the slot backplane/pp4m2 with any end effector.
# ASSUMED for LM6..LM10: Fig. 11 is not published in detail. The task is the one the scene
# is set up for (see M6): tile_19 (12 kg) from its parking support backplane/pp5m3 into the
# empty slot backplane/pp4m2 at rotation index 1 (as the installed tiles), or to the other
# free edge support backplane/pp5m2; the start is far enough for the planner to relocate
# first (the paper's locomotion graphs have 2 to 98 nodes). The planner chooses the base,
# the grounding and the grasp (eq. 2); its candidate count is "candidates" in the result.
task: 3  # LOCO_MANIPULATION
start:
  grounded_end_effector: ee_r
  base_support: backplane/pm1m3
  base_rotation_index: 1
  joint_state:
    name: [arm_l_j1, arm_l_j2, arm_l_j3, arm_l_j4, arm_l_j5, arm_l_j6, arm_l_j7,
           arm_r_j1, arm_r_j2, arm_r_j3, arm_r_j4, arm_r_j5, arm_r_j6, arm_r_j7, torso_j1]
    # The robot's home with the arms swapped (standing on ee_r): collision-free here.
    position: [0.0, -0.52, 0.94, 1.58, 0.45, 0.07, 0.0,
               0.0, -0.26, 1.1, 1.13, -0.79, -0.25, 0.0, 0.0]
object_id: tile_19
place_support: backplane/pp4m2
place_rotation_index: 1
seed: 1
