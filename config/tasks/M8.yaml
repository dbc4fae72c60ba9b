# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# M8 (paper, Table 2, Fig. 10c): MAR manipulation with the other arm; 4 candidate plans.
# Here: standing on ee_r on backplane/pp3m3 (at (0.9, -1.56)), the MAR moves tile_19 with
# ee_l from backplane/pp5m3 into the slot backplane/pp4m2.
# ASSUMED for M6..M10: Fig. 10 is not published in detail. The scene leaves one tile slot
# empty (backplane/pp4m2, at (1.8, -1.04)) and parks the 19th tile, tile_19 (12 kg), on
# backplane/pp5m3 beside it; it is the only tile that can move without colliding with its
# neighbours (slots are 1.2 m apart, tiles 1.0 m across). A tile goes into a slot at
# rotation index 1, as the installed ones (a hexagon and HOTDOCK share only the half turn).
# The paper's count of candidate plans is asked for as max_alternatives + 1 plans.
task: 2  # MANIPULATION
start:
  grounded_end_effector: ee_r
  base_support: backplane/pp3m3
  base_rotation_index: 1
  joint_state:
    name: [arm_l_j1, arm_l_j2, arm_l_j3, arm_l_j4, arm_l_j5, arm_l_j6, arm_l_j7,
           arm_r_j1, arm_r_j2, arm_r_j3, arm_r_j4, arm_r_j5, arm_r_j6, arm_r_j7, torso_j1]
    # The robot's home with the arms swapped (standing on ee_r): collision-free here.
    position: [0.0, -0.52, 0.94, 1.58, 0.45, 0.07, 0.0,
               0.0, -0.26, 1.1, 1.13, -0.79, -0.25, 0.0, 0.0]
object_id: tile_19
place_support: backplane/pp4m2
place_rotation_index: 1
end_effector: ee_l
seed: 1
max_alternatives: 3
