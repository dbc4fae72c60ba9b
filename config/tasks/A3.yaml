# scene: config/scenes/mirror_gallery_one_arm.yaml (the MAR with its left arm only, g/20)
# A3 (issue 26): the one-arm MAR (torso + arm_l, 8 DoF, 34 kg) walks on its arm and its
# torso's end effector from backplane/pp2p0 to backplane/pp8p0, 3.6 m away.
task: 1  # LOCOMOTION
target_support: backplane/pp8p0
seed: 1
