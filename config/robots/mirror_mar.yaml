# MIRROR multi-arm robot (MAR): a torso with a 1-DoF HOTDOCK end effector and two 7-DoF arms.
# Numbers: ../../../shared/design/robots-and-scenes.md ("as the WM" where not published).
name: mirror_mar
urdf: ../../urdf/mirror_mar.urdf
end_effectors:
  - {id: ee_l, link: ee_l, interface_link: ee_l_si, si_type: hotdock, groundable: true}
  - {id: ee_r, link: ee_r, interface_link: ee_r_si, si_type: hotdock, groundable: true}
  # The torso EE manipulates; the paper's operating modes never ground the torso. Beyond
  # the paper (carrying_base), it grounds the robot while an arm carries a tile: in the
  # walk of a pick-relocate-place and in the dual-arm mode.
  - {id: torso_ee, link: torso_ee, interface_link: torso_ee_si, si_type: hotdock,
     groundable: false, carrying_base: true}
acceleration_limits:
  default: 0.5  # rad/s^2 (ASSUMPTION, as the WM)
si_load_limits:
  hotdock: {axial: 250.0, shear: 250.0, bending: 204.0, torsion: 100.0}
# Joint positions (rad) used where a scene or a goal gives none: standing on ee_l, the torso
# 1.3 m above the support, the right arm folded above the backplane (found collision-free
# in the telescope scene).
home: {arm_l_j2: -0.26, arm_l_j3: 1.1, arm_l_j4: 1.13, arm_l_j5: -0.79, arm_l_j6: -0.25, arm_r_j2: -0.52, arm_r_j3: 0.94, arm_r_j4: 1.58, arm_r_j5: 0.45, arm_r_j6: 0.07}
