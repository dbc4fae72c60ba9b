# scene: config/scenes/mirror_gallery_in_series.yaml (the MAR's arms in series, the torso parked, g/20)
# A1 (issue 26): the in-series walker (arm_r's base on ee_l: 14 DoF, 32 kg) walks from
# backplane/pp2p0, where it stands upright on arm_l's base SI, to backplane/pp10p0, 4.8 m
# along the gallery. The planner chooses the feet, the supports and the rotation indices.
task: 1  # LOCOMOTION
target_support: backplane/pp10p0
seed: 1
