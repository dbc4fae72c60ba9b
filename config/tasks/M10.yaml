# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# M10 (paper, Table 2, Fig. 10e): MAR manipulation with an arm to another place; 4
# candidate plans. Here: standing on ee_l on backplane/pp3m1, the MAR moves tile_19 with
# ee_r from its parking support backplane/pp5m3 to the other free edge support
# backplane/pp5m2 (at (2.4, -1.04)), any rotation index (a parking place, not a slot).
# ASSUMED for M6..M10: Fig. 10 is not published in detail. The scene leaves one tile slot
# empty (backplane/pp4m2, at (1.8, -1.04)) and parks the 19th tile, tile_19 (12 kg), on
# backplane/pp5m3 beside it; it is the only tile that can move without colliding with its
# neighbours (slots are 1.2 m apart, tiles 1.0 m across). A tile goes into a slot at
# rotation index 1, as the installed ones (a hexagon and HOTDOCK share only the half turn).
# The paper's count of candidate plans is asked for as max_alternatives + 1 plans.
task: 2  # MANIPULATION
start: {grounded_end_effector: ee_l, base_support: backplane/pp3m1, base_rotation_index: 1}
object_id: tile_19
place_support: backplane/pp5m2
end_effector: ee_r
seed: 1
max_alternatives: 3
