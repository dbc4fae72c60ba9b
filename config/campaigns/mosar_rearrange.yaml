# The MOSAR demonstrator rearranges its modules: five tasks, each planned from the world the
# one before left (config/scenes/mosar_demonstrator.yaml, the nodes' default scene).
#   locoman campaign config/campaigns/mosar_rearrange.yaml
# Task 1 is the paper's D3. Task 3 puts module_5 where task 1 took module_4 from; task 4
# moves module_6 onto the support task 3 freed; and the robot, left on the client's side,
# walks to client/c5.
name: mosar_rearrange
scene: mosar_demonstrator
defaults:
  validate: true     # the validation layer checks each plan before it is executed
  execute: true
  time_scale: 1.0    # as planned
  goal: {seed: 1, max_planning_time: 120}
tasks:
  - name: module_4 to client/c1
    goal: {task: 3, object_id: module_4, place_support: client/c1}      # LOCO_MANIPULATION
  - name: module_2 to client/c2
    goal: {task: 3, object_id: module_2, place_support: client/c2}
  - name: module_5 to servicer/s5
    goal: {task: 3, object_id: module_5, place_support: servicer/s5}
  - name: module_6 to client/c4
    goal: {task: 3, object_id: module_6, place_support: client/c4}
  - name: walk to client/c5
    goal: {task: 1, target_support: client/c5}                          # LOCOMOTION
