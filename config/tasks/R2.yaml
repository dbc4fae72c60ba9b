# scene: config/scenes/mirror_gallery_arm_r_parked.yaml (the one-arm MAR after R1, arm_r parked, g/20)
# R2 (issue 26): RECONFIGURE, ATTACH. The one-arm MAR, where R1 left it, brings its torso's
# free mount (torso_mount_r) onto the parked arm's base SI and latches it: the robot is the
# two-arm MAR again, standing on ee_l with ee_r still latched on backplane/pp4p0 (its next
# motion unlatches ee_r and retreats it, as a walk's trailing foot).
task: 6  # RECONFIGURE
reconfiguration: 2  # ATTACH
module_id: arm_r
seed: 1
