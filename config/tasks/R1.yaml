# scene: config/scenes/mirror_gallery.yaml (MIRROR MAR on a 11.7 m strip of backplane, g/20)
# R1 (issue 26): RECONFIGURE, DETACH. Standing on ee_l, the MAR parks its right arm on
# backplane/pp4p0 (ee_r latches there), then the torso's mount unlatches the arm's base: the
# robot goes on as torso + arm_l, the arm stays on the support, its joints locked.
task: 6  # RECONFIGURE
reconfiguration: 1  # DETACH
module_id: arm_r
place_support: backplane/pp4p0
seed: 1
