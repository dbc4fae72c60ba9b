# D1 (paper, section 4.4.1): manipulation, a module from the servicer to the client without
# relocating. The paper finds 3 candidate plans and chooses r = 2. Here: the WM stands on
# servicer/s3 and moves module_2 (8.6 kg, on servicer/s4) onto client/c2.
# The YAML syntax of `ros2 action send_goal`:  locoman plan --goal-file config/tasks/D1.yaml
task: 2  # MANIPULATION
start: {grounded_end_effector: ee_a, base_support: servicer/s3, base_rotation_index: 1}
object_id: module_2
place_support: client/c2
place_rotation_index: 1
seed: 1
max_alternatives: 3
