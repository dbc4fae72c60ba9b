# D4 (paper, section 4.4.1): locomotion in 3 steps over two horizontal planes (the paper's
# graph has 17 nodes). Here: from the scene's start (ee_a on servicer/s1, top at z = 0.2) to
# client/c5 (top at z = 0.3), 2 m away; a step spans at most about 1.05 m.
task: 1  # LOCOMOTION
target_support: client/c5
seed: 1
