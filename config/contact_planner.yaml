# Parameters of the contact_planner node (/locoman/plan_task, /locoman/get_scene).
# "/**/contact_planner" matches the node in any namespace, so a remap of __ns keeps them.
/**/contact_planner:
  ros__parameters:
    # Scene to plan in (absolute, or relative to the project root). The scene names its robot.
    scene_file: config/scenes/mosar_demonstrator.yaml
    # Planning budget in s for a goal whose max_planning_time is 0.
    max_planning_time: 30.0
