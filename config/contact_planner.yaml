# Parameters of the contact_planner node (/locoman/plan_task, /locoman/get_scene).
# "/**/contact_planner" matches the node in any namespace, so a remap of __ns keeps them.
# Read-only (`ros2 param set` is refused; restart the node to change them): scene_file,
# sample_period, feedback_period, result_keep_time, kinetostatic. The others can be set at
# run time and apply from the next goal on (a goal in flight keeps the values it started
# with).
/**/contact_planner:
  ros__parameters:
    # Scene to plan in (absolute, or relative to the project root). The scene names its robot.
    scene_file: config/scenes/mosar_demonstrator.yaml
    # Planning budget in s for a goal whose max_planning_time is 0.
    max_planning_time: 30.0
    # Cost weights for a goal that gives 0: locomotion node (distance) and edge (torque)
    # weights, loco-manipulation relocation and manipulation weights (the paper's eq. 2).
    w_vertex: 1.0
    w_edge: 1.0
    w_locomotion: 1.0
    w_manipulation: 1.0
    # Limits of the locomotion search. The search is bounded by the goal's time budget and
    # by the scene (one state per end effector and support); these optional limits are off
    # (0). A search that stops on one answers TIMED_OUT naming it, never NO_CONTACT_SEQUENCE.
    max_nodes: 0          # states reached before the search stops
    max_branch_cost: 0.0  # a branch costing more than this is not explored
    # The most time one walking step's motion may take to plan, s (at most what is left).
    step_planning_time: 3.0
    # Once a walk of cost C is found, the search stops when nothing left in its queue can
    # cost less than C / (1 + walk_optimality_gap); 0 = until the cheapest walk is proven.
    walk_optimality_gap: 1.0
    # Loco-manipulation: once a plan of eq. 2 cost C is found, go on only with groundings
    # whose lower bound (w_l c_l + w_m static bound of c_m) is below C / (1 + optimality_gap);
    # 0 = until no grounding left can beat C.
    optimality_gap: 1.0
    # Headroom for a goal that leaves margin unset (-1): every joint velocity, acceleration
    # and torque and every SI load component is planned to at most (1 - margin) of its limit,
    # in [0, 0.5). 0.01 is the largest that plans every shipped task: D3 holds module_4 on an
    # SI whose axial load at rest is 0.981 of its limit whatever the posture.
    margin: 0.01
    # Rest while an SI latches or unlatches, s (ASSUMPTION: HOTDOCK's time is not published).
    latch_duration: 2.0
    # Rest at latched-ready before each latch command, s: a robot whose model is not exact
    # lags its reference a little at the end of an approach, and a latch closes only on an
    # SI at rest (the validator's rest_velocity_tolerance). 0.5 s: about two time constants
    # of the validator controller's slowest pole; 0 = latch as the approach ends.
    settle_time: 0.5
    # Period of the plan's trajectory samples, s.
    sample_period: 0.01
    # Where IK is redundant (a null space), the configuration with the least static load at
    # latch, grasp, place and rest poses: the largest of the joint torque and SI load ratios,
    # then the torque ratio. false: IK solutions as found.
    kinetostatic: true
    # Time between feedback messages while a goal is planned, s.
    feedback_period: 0.25
    # A goal with validate: the fraction of its budget kept for validation once a plan is
    # found; the search stops improving its plan then (it looks for a first plan until the
    # deadline).
    validation_reserve: 0.2
    # How long to wait for the validator's answer on one plan when a goal sets validate, s.
    validation_timeout: 60.0
    # How long a finished goal's result is kept for clients that ask for it, s (rclpy's
    # default is 900 s; a D1 result is about 8 MB).
    result_keep_time: 60.0
