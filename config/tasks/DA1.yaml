# scene: config/scenes/mirror_telescope_assembly.yaml (MIRROR MAR on the telescope backplane
# under assembly, g/20; 3 slots empty, their tiles parked beside them)
# DA1 (issue 14, beyond the paper): DUAL_ARM_MANIPULATION. The MAR stands on its torso end
# effector and its two arms place two tiles in one plan: tile_17 (parked on
# backplane/pp5m3) into the slot backplane/pp4m2 and tile_19 (parked on backplane/pp3p2)
# into the slot backplane/pp2p2, both motions planned jointly.
# ASSUMED: the torso is already latched on backplane/pp3p0 (1.2 m from both slots: the
# supports next to a slot, 0.6 m away, are covered by the 1.0 m tile once it is placed),
# rotation index 1, in the robot's home posture (collision-free there, checked by
# test_dual_arm). With the torso joint fixed, only ee_r reaches tile_17 and only ee_l
# reaches tile_19 from there; the planner assigns the arms (end_effector ""). A tile goes
# into a slot at rotation index 1, as the installed ones.
task: 5  # DUAL_ARM_MANIPULATION
start:
  grounded_end_effector: torso_ee
  base_support: backplane/pp3p0
  base_rotation_index: 1
  joint_state:
    name: [arm_l_j1, arm_l_j2, arm_l_j3, arm_l_j4, arm_l_j5, arm_l_j6, arm_l_j7,
           arm_r_j1, arm_r_j2, arm_r_j3, arm_r_j4, arm_r_j5, arm_r_j6, arm_r_j7, torso_j1]
    # The robot's home (config/robots/mirror_mar.yaml).
    position: [0.0, -0.26, 1.1, 1.13, -0.79, -0.25, 0.0,
               0.0, -0.52, 0.94, 1.58, 0.45, 0.07, 0.0, 0.0]
object_id: tile_17
place_support: backplane/pp4m2
place_rotation_index: 1
second_object_id: tile_19
second_place_support: backplane/pp2p2
second_place_rotation_index: 1
end_effector: ""
seed: 1
max_alternatives: 0
