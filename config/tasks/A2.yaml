# scene: config/scenes/mirror_gallery_in_series.yaml (the MAR's arms in series, the torso parked, g/20)
# A2 (issue 26): the in-series walker moves tile_01 (12 kg) from backplane/pp0p0 to
# backplane/pp6p0, relocating first if a better base exists (eq. 2).
task: 3  # LOCO_MANIPULATION
object_id: tile_01
place_support: backplane/pp6p0
seed: 1
