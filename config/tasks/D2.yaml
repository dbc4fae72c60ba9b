# D2 (paper, section 4.4.1): manipulation, a module from the client to the servicer. The
# paper finds 3 candidate plans and chooses r = 3. Here: the WM stands on client/c1 and
# moves module_5 (9.5 kg, on client/c4) onto servicer/s3.
task: 2  # MANIPULATION
start: {grounded_end_effector: ee_a, base_support: client/c1, base_rotation_index: 1}
object_id: module_5
place_support: servicer/s3
place_rotation_index: 1
seed: 1
max_alternatives: 3
