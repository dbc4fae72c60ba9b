# MOSAR ground demonstrator (MOSAR D2.4/D3.6): a servicer bench and a client bench inside a
# 2.6 m x 1.0 m x 1.0 m envelope, HOTDOCK supports at a 0.4 m pitch on horizontal and vertical
# faces, six 0.35 m cube modules (four on the servicer, two on the client), 1 g.
# Layout and heights are ASSUMPTIONS (not published). World: x along the benches, servicer
# at -x (top at z = 0.2), client at +x (top at z = 0.3, a second horizontal plane); z up.
# Supports form two rows, y = -0.2 (odd numbers) and y = +0.2 (even numbers), 0.4 m apart in
# x across both benches. Schema: README.md beside this file.
name: mosar_demonstrator
robot: ../robots/mosar_wm.yaml
gravity: [0.0, 0.0, -9.81]

bodies:
  - {id: servicer, pose: {xyz: [-0.65, 0.0, 0.1]}, shape: {box: [1.2, 1.0, 0.2]}}
  - {id: client, pose: {xyz: [0.65, 0.0, 0.15]}, shape: {box: [1.2, 1.0, 0.3]}}

supports:
  # Poses in the body's frame; z out of the face.
  - {id: servicer/s1, body: servicer, pose: {xyz: [-0.35, -0.2, 0.1]}, si_type: hotdock}
  - {id: servicer/s2, body: servicer, pose: {xyz: [-0.35, 0.2, 0.1]}, si_type: hotdock}
  - {id: servicer/s3, body: servicer, pose: {xyz: [0.05, -0.2, 0.1]}, si_type: hotdock}
  - {id: servicer/s4, body: servicer, pose: {xyz: [0.05, 0.2, 0.1]}, si_type: hotdock}
  - {id: servicer/s5, body: servicer, pose: {xyz: [0.45, -0.2, 0.1]}, si_type: hotdock}
  - {id: servicer/s6, body: servicer, pose: {xyz: [0.45, 0.2, 0.1]}, si_type: hotdock}
  - {id: client/c1, body: client, pose: {xyz: [-0.45, -0.2, 0.15]}, si_type: hotdock}
  - {id: client/c2, body: client, pose: {xyz: [-0.45, 0.2, 0.15]}, si_type: hotdock}
  - {id: client/c3, body: client, pose: {xyz: [-0.05, -0.2, 0.15]}, si_type: hotdock}
  - {id: client/c4, body: client, pose: {xyz: [-0.05, 0.2, 0.15]}, si_type: hotdock}
  - {id: client/c5, body: client, pose: {xyz: [0.35, -0.2, 0.15]}, si_type: hotdock}
  - {id: client/c6, body: client, pose: {xyz: [0.35, 0.2, 0.15]}, si_type: hotdock}
  # On the client's face towards the servicer (z along -x), between the rows: the end
  # effector can stand there, but a module on it would sit in the servicer bench.
  - {id: client/v3, body: client, pose: {xyz: [-0.6, 0.0, 0.0], rpy: [0.0, -1.5707963267948966, 0.0]}, si_type: hotdock}
  # On the servicer's end face (z along -x).
  - {id: servicer/v1, body: servicer, pose: {xyz: [-0.6, -0.2, 0.0], rpy: [0.0, -1.5707963267948966, 0.0]}, si_type: hotdock}
  - {id: servicer/v2, body: servicer, pose: {xyz: [-0.6, 0.2, 0.0], rpy: [0.0, -1.5707963267948966, 0.0]}, si_type: hotdock}

objects:
  # 0.35 m cubes, 8.6 to 12.7 kg (MOSAR), frame at the centre; a passive SI at the bottom
  # (latches on supports) and one on top (for grasping).
  - id: module_1
    mass: 10.0
    shape: {box: [0.35, 0.35, 0.35]}
    interfaces:
      - {id: module_1/bottom, pose: {xyz: [0.0, 0.0, -0.175], rpy: [3.141592653589793, 0.0, 0.0]}, si_type: hotdock}
      - {id: module_1/top, pose: {xyz: [0.0, 0.0, 0.175]}, si_type: hotdock}
    latched_to: {interface: module_1/bottom, support: servicer/s2, rotation_index: 1}
  - id: module_2
    mass: 8.6
    shape: {box: [0.35, 0.35, 0.35]}
    interfaces:
      - {id: module_2/bottom, pose: {xyz: [0.0, 0.0, -0.175], rpy: [3.141592653589793, 0.0, 0.0]}, si_type: hotdock}
      - {id: module_2/top, pose: {xyz: [0.0, 0.0, 0.175]}, si_type: hotdock}
    latched_to: {interface: module_2/bottom, support: servicer/s4, rotation_index: 1}
  - id: module_3
    mass: 12.7
    shape: {box: [0.35, 0.35, 0.35]}
    interfaces:
      - {id: module_3/bottom, pose: {xyz: [0.0, 0.0, -0.175], rpy: [3.141592653589793, 0.0, 0.0]}, si_type: hotdock}
      - {id: module_3/top, pose: {xyz: [0.0, 0.0, 0.175]}, si_type: hotdock}
    latched_to: {interface: module_3/bottom, support: servicer/s6, rotation_index: 1}
  - id: module_4
    mass: 11.0
    shape: {box: [0.35, 0.35, 0.35]}
    interfaces:
      - {id: module_4/bottom, pose: {xyz: [0.0, 0.0, -0.175], rpy: [3.141592653589793, 0.0, 0.0]}, si_type: hotdock}
      - {id: module_4/top, pose: {xyz: [0.0, 0.0, 0.175]}, si_type: hotdock}
    latched_to: {interface: module_4/bottom, support: servicer/s5, rotation_index: 1}
  - id: module_5
    mass: 9.5
    shape: {box: [0.35, 0.35, 0.35]}
    interfaces:
      - {id: module_5/bottom, pose: {xyz: [0.0, 0.0, -0.175], rpy: [3.141592653589793, 0.0, 0.0]}, si_type: hotdock}
      - {id: module_5/top, pose: {xyz: [0.0, 0.0, 0.175]}, si_type: hotdock}
    latched_to: {interface: module_5/bottom, support: client/c4, rotation_index: 1}
  - id: module_6
    mass: 10.5
    shape: {box: [0.35, 0.35, 0.35]}
    interfaces:
      - {id: module_6/bottom, pose: {xyz: [0.0, 0.0, -0.175], rpy: [3.141592653589793, 0.0, 0.0]}, si_type: hotdock}
      - {id: module_6/top, pose: {xyz: [0.0, 0.0, 0.175]}, si_type: hotdock}
    latched_to: {interface: module_6/bottom, support: client/c6, rotation_index: 1}

initial_state:
  grounded_end_effector: ee_a
  base_support: servicer/s1
  base_rotation_index: 1
  joint_positions: {wm_j1: 0.0, wm_j2: 0.0, wm_j3: 0.6, wm_j4: 1.2, wm_j5: 0.6, wm_j6: 0.0, wm_j7: 0.0}
