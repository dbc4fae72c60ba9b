# The MIRROR robot places the last three tiles of the telescope's outer ring, each parked at
# the backplane's edge beside its slot (config/scenes/mirror_telescope_assembly.yaml):
#   scripts/launch.sh -p scene_file:=config/scenes/mirror_telescope_assembly.yaml
#   locoman campaign config/campaigns/mirror_tiles.yaml
# Each tile is a loco-manipulation: the robot relocates to the base the planner chooses, then
# moves the tile into its slot; the next tile is planned from where it then stands.
name: mirror_tiles
scene: mirror_telescope_assembly
defaults:
  validate: true
  execute: true
  time_scale: 1.0
  goal: {seed: 1, max_planning_time: 180, place_rotation_index: 1}
tasks:
  - name: tile_17 into backplane/pp4m2
    goal: {task: 3, object_id: tile_17, place_support: backplane/pp4m2}
  - name: tile_18 into backplane/pp4p0
    goal: {task: 3, object_id: tile_18, place_support: backplane/pp4p0}
  - name: tile_19 into backplane/pp2p2
    goal: {task: 3, object_id: tile_19, place_support: backplane/pp2p2}
