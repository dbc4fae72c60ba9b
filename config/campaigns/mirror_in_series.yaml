# The MIRROR MAR cannot pass the portal (config/scenes/mirror_portal.yaml): its torso does
# not fit the opening. It rebuilds itself as the in-series walker and threads both arms
# through (issue 26):
#   scripts/launch.sh -p scene_file:=config/scenes/mirror_portal.yaml
#   locoman campaign config/campaigns/mirror_in_series.yaml
# It parks arm_r, stands on its torso, takes arm_r back by its base on ee_l (torso_in_series),
# parks the torso where it stands (ee_r walking on), and walks in series beyond the wall to
# backplane/pp7p0, which the two-arm MAR's walk does not reach (TIMED_OUT at 60 s). Then it
# walks back and takes the torso again on arm_l's base (torso_in_series; from there to the
# two-arm MAR is not planned: docs/modules.md).
name: mirror_in_series
scene: mirror_portal
defaults:
  validate: true
  execute: true
  time_scale: 10.0
  goal: {seed: 1, max_planning_time: 120}
tasks:
  - name: detach arm_r onto backplane/pp4p0
    goal: {task: 6, reconfiguration: 1, module_id: arm_r, place_support: backplane/pp4p0}
  - name: torso_ee onto backplane/pp2p1
    goal: {task: 1, target_support: backplane/pp2p1, target_end_effector: torso_ee}
  - name: attach arm_r's base to ee_l
    goal: {task: 6, reconfiguration: 2, module_id: arm_r, assembly: torso_in_series}
  - name: detach the torso, ee_r onto backplane/pp3p0
    goal: {task: 6, reconfiguration: 1, module_id: torso, place_support: backplane/pp3p0,
           assembly: in_series}
  - name: walk in series through the portal to backplane/pp7p0
    goal: {task: 1, target_support: backplane/pp7p0}
  - name: walk back through the portal, arm_l's base onto backplane/pp3m1
    goal: {task: 1, target_support: backplane/pp3m1, target_end_effector: arm_l_base}
  - name: attach the torso by arm_l's base
    goal: {task: 6, reconfiguration: 2, module_id: torso, assembly: torso_in_series}
