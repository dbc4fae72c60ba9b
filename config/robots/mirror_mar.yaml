# MIRROR multi-arm robot (MAR): a torso with a 1-DoF HOTDOCK end effector and two 7-DoF arms.
# Numbers: ../../../shared/design/robots-and-scenes.md ("as the WM" where not published).
name: mirror_mar
urdf: ../../urdf/mirror_mar.urdf
end_effectors:
  - {id: ee_l, link: ee_l, interface_link: ee_l_si, si_type: hotdock, groundable: true}
  - {id: ee_r, link: ee_r, interface_link: ee_r_si, si_type: hotdock, groundable: true}
  # The torso EE manipulates; the paper's operating modes never ground the torso.
  - {id: torso_ee, link: torso_ee, interface_link: torso_ee_si, si_type: hotdock,
     groundable: false}
acceleration_limits:
  default: 0.5  # rad/s^2 (ASSUMPTION, as the WM)
si_load_limits:
  hotdock: {axial: 250.0, shear: 250.0, bending: 204.0, torsion: 100.0}
home: {arm_l_j3: 0.5, arm_l_j4: 1.0, arm_l_j5: 0.5, arm_r_j3: 0.5, arm_r_j4: 1.0, arm_r_j5: 0.5}
