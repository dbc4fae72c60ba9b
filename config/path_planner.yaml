# Parameters of the path_planner node (/locoman/plan_path).
# max_planning_time and margin can be set at run time (`ros2 param set`, from the next
# request on); the others (scene_file, sample_period, jerk_limit, approach_distance,
# kinetostatic) are read-only.
/**/path_planner:
  ros__parameters:
    # Scene to plan in (absolute, or relative to the project root). The scene names its robot.
    scene_file: config/scenes/mosar_demonstrator.yaml
    # Planning budget in s for a request whose max_planning_time is 0.
    max_planning_time: 5.0
    # Headroom for a request that leaves margin unset (-1): the fraction of every joint
    # velocity, acceleration and torque limit and SI load limit kept free, in [0, 0.5).
    margin: 0.01
    # Where IK is redundant (a null space), the goal configuration with the least static load:
    # the largest of the joint torque and SI load ratios, then the torque ratio. false: IK
    # solutions as found.
    kinetostatic: true
