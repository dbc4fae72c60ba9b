# D5 (paper, section 4.4.1): the inverse of D4, in 3 steps (the paper's graph has 11 nodes).
# Here: from ee_b on client/c5 (where D4 ends) back to servicer/s1.
task: 1  # LOCOMOTION
start: {grounded_end_effector: ee_b, base_support: client/c5, base_rotation_index: 1}
target_support: servicer/s1
seed: 1
