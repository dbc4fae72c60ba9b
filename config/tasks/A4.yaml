# scene: config/scenes/mirror_gallery_one_arm.yaml (the MAR with its left arm only, g/20)
# A4 (issue 26): standing on ee_l, the one-arm MAR moves tile_01 with its torso's end
# effector from backplane/pp0p0 to backplane/pp1p0, without relocating.
task: 2  # MANIPULATION
object_id: tile_01
place_support: backplane/pp1p0
seed: 1
