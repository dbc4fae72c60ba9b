# D3 (paper, section 4.4.1): loco-manipulation. From its start support the WM cannot do the
# manipulation (the place is out of reach); it relocates one 0.4 m step on the same plane,
# then moves a module from the servicer to the client. Here: from the scene's start
# (ee_a on servicer/s1), move module_4 (11 kg, on servicer/s5) onto client/c1.
task: 3  # LOCO_MANIPULATION
object_id: module_4
place_support: client/c1
place_rotation_index: 1
seed: 1
