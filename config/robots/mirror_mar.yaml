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
# The MAR as modules (issue 26): the torso and two arms, each arm latched by its base SI
# to a mount SI on a hexagonal face of the torso. ASSUMPTIONS (MIRROR's published data is
# silent): the base and mount SIs are HOTDOCKs with the load limits above; the mount SI is
# the top of the shoulder block (the J1 housing), 0.16875 m out of the face on the J1 axis,
# where the arm's base SI meets it; the shoulder block (1.0 kg, a sphere of 0.05625 m 0.07875 m
# below J1) is the arm's ("carried" by its base): the URDF counts it in the torso link, so
# an arm off the torso takes it along. An arm weighs 16 kg, the torso module 18 kg.
modules:
  - id: torso
    links: [torso, torso_ee, torso_ee_si]
    interfaces:
      - id: torso_mount_l
        link: torso
        si_type: hotdock
        pose: {xyz: [0.21650635094611, 0.375, 0.153093108923949],
               rpy: [-1.18319964013972, 0.490882678289311, -0.333473172251832]}
      - id: torso_mount_r
        link: torso
        si_type: hotdock
        pose: {xyz: [0.21650635094611, -0.375, 0.153093108923949],
               rpy: [1.18319964013972, 0.490882678289312, 0.333473172251832]}
  - id: arm_l
    links: [arm_l_l1, arm_l_l2, arm_l_l3, arm_l_l4, arm_l_l5, arm_l_l6, ee_l, ee_l_si]
    # In J1's frame: 0.16875 m below the joint, z out of the face (towards the torso).
    base: {id: arm_l_base, si_type: hotdock,
           pose: {xyz: [0.0, 0.0, -0.16875], rpy: [3.141592653589793, 0.0, 0.0]},
           carried: {mass: 1.0, xyz: [0.0, 0.0, -0.07875],
                     inertia: {ixx: 0.001265625, iyy: 0.001265625, izz: 0.001265625}}}
  - id: arm_r
    links: [arm_r_l1, arm_r_l2, arm_r_l3, arm_r_l4, arm_r_l5, arm_r_l6, ee_r, ee_r_si]
    base: {id: arm_r_base, si_type: hotdock,
           pose: {xyz: [0.0, 0.0, -0.16875], rpy: [3.141592653589793, 0.0, 0.0]},
           carried: {mass: 1.0, xyz: [0.0, 0.0, -0.07875],
                     inertia: {ixx: 0.001265625, iyy: 0.001265625, izz: 0.001265625}}}
# The assemblies the robot may take; the first is the URDF's. A scene picks one
# (`assembly:`), the default is the first.
assemblies:
  - id: mar  # torso + arm_l + arm_r
    modules: [torso, arm_l, arm_r]
    mates:
      - {a: torso_mount_l, b: arm_l_base, rotation_index: 1}
      - {a: torso_mount_r, b: arm_r_base, rotation_index: 1}
  - id: torso_arm_l  # the right arm parked: it walks on its arm and its torso
    modules: [torso, arm_l]
    walks_on: [ee_l, torso_ee]
    mates:
      - {a: torso_mount_l, b: arm_l_base, rotation_index: 1}
  - id: torso_arm_r  # the left arm parked
    modules: [torso, arm_r]
    walks_on: [ee_r, torso_ee]
    mates:
      - {a: torso_mount_r, b: arm_r_base, rotation_index: 1}
  - id: in_series  # the torso parked, arm_r's base on ee_l: a 14-DoF walker on arm_l's base and ee_r
    modules: [arm_l, arm_r]
    mates:
      - {a: ee_l, b: arm_r_base, rotation_index: 1}
  - id: torso_in_series  # the way to in_series and back: arm_r's base on ee_l, the torso still on arm_l
    modules: [torso, arm_l, arm_r]
    walks_on: [torso_ee, ee_r]
    mates:
      - {a: torso_mount_l, b: arm_l_base, rotation_index: 1}
      - {a: ee_l, b: arm_r_base, rotation_index: 1}
