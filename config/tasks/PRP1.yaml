# scene: config/scenes/mirror_gallery.yaml (MIRROR MAR on a 11.7 m strip of backplane, g/20)
# PRP1 (beyond the paper, issue 14): pick-relocate-place. tile_01 (12 kg), parked on
# backplane/pp0p0, goes into the slot backplane/pp16p0 9.6 m away. No base reaches both: the
# MAR's two arms span 8.6 m at most, so LOCO_MANIPULATION fails here (NO_CONTACT_SEQUENCE).
# The MAR picks the tile with one arm, walks on the other arm and its torso with the tile
# held above the torso, and places it. The planner chooses the holding arm, the bases and
# the rotation indices.
task: 4  # PICK_RELOCATE_PLACE
object_id: tile_01
place_support: backplane/pp16p0
seed: 1
# The default budget (30 s) is too short today: seed 1 timed out in the carry walk at 30 s
# (bench/tasks.py); about 60 s are needed.
max_planning_time: 120.0
