# scene: config/scenes/mirror_gallery_one_arm.yaml (the MAR with its left arm only, g/20)
# A5 (issue 26): the one-arm MAR moves tile_01 from backplane/pp0p0 to backplane/pp6p0,
# 3.6 m away: it walks (arm and torso) to a base that reaches both, carrying nothing, then
# manipulates with whichever end effector is free.
task: 3  # LOCO_MANIPULATION
object_id: tile_01
place_support: backplane/pp6p0
seed: 1
