# The MIRROR robot takes its parked right arm back, walks with both arms, and parks the arm
# again further along (issue 26; config/scenes/mirror_gallery_arm_r_parked.yaml):
#   scripts/launch.sh -p scene_file:=config/scenes/mirror_gallery_arm_r_parked.yaml
#   locoman campaign config/campaigns/mirror_reconfigure.yaml
# Each reconfiguration changes the robot's assembly in the world state: the walk is planned
# for the two-arm MAR the attach made, the detach leaves the one-arm MAR (torso + arm_l)
# with arm_r parked where the walk put its foot.
name: mirror_reconfigure
scene: mirror_gallery_arm_r_parked
defaults:
  validate: true
  execute: true
  time_scale: 10.0
  goal: {seed: 1, max_planning_time: 120}
tasks:
  - name: attach arm_r
    goal: {task: 6, reconfiguration: 2, module_id: arm_r}
  - name: walk to backplane/pp8p0
    goal: {task: 1, target_support: backplane/pp8p0}
  - name: detach arm_r, ee_l onto backplane/pp10p0
    goal: {task: 6, reconfiguration: 1, module_id: arm_r, place_support: backplane/pp10p0}
