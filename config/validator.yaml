# Parameters of the validator node (/locoman/validate_plan). Every hard limit (joint
# position, velocity, acceleration, torque, SI load) is compared with no slack unless one of
# the *_tolerance parameters below is set; the result reports the tolerances in force.
# Every parameter can be set at run time (`ros2 param set`, from the next request on) but
# scene_file, model_uncertainty and contact_penetration, which the plant is built with.
/**/validator:
  ros__parameters:
    # Scene the plans are checked in (absolute, or relative to the project root).
    scene_file: config/scenes/mosar_demonstrator.yaml
    # Forward-dynamics integration rate in Hz (the robots' joint control runs at 1 kHz).
    rate: 1000.0
    # Joint controller: PD gains on top of inverse-dynamics feed-forward (1/s^2, 1/s).
    kp: 400.0
    kd: 40.0
    # Integral gain on the joint position error (1/s^3), so that a plant heavier than the
    # model does not sag: 1000 keeps the error dynamics s^3 + kd s^2 + kp s + ki with real
    # poles (-26.2, -10, -3.8 rad/s); a joint's integral stops while its drive saturates.
    ki: 1000.0
    # Bumpless transfer (s): when the controller's base moves to a newly latched SI (both
    # latched), its feed-forward blends from the old base's model to the new one's over this
    # time; at a release the integral takes over the load the released SI carried. 0 = an
    # instant switch, no hand-over.
    transfer_time: 0.5
    # Plan time between collision checks, and between clearance measurements (s).
    collision_period: 0.01
    clearance_period: 0.1
    # Tolerances of hard limits, each 0 (exact) unless a known effect is modelled: position
    # in rad; velocity, acceleration, torque and SI load as fractions of their limits.
    position_tolerance: 0.0
    velocity_tolerance: 0.0
    acceleration_tolerance: 0.0
    torque_tolerance: 0.0
    wrench_tolerance: 0.0
    # Controller and hardware effects (not limits of the robot):
    # largest allowed difference between simulated and planned joint positions (rad);
    tracking_tolerance: 0.02
    # overlap of touching bodies that is not a collision: SIs mate face to face (m);
    contact_penetration: 0.001
    # capture range of a latch (m, rad);
    latch_position_tolerance: 0.002
    latch_angle_tolerance: 0.02
    # a joint slower than this is at rest when an SI latches or unlatches (rad/s).
    rest_velocity_tolerance: 0.001
    # Plant masses and inertias this much heavier than the model's (0.1 = 10 %): the margin
    # that remains is the result's figures.
    model_uncertainty: 0.0
    # Bounds on one request: longest plan (s) and most trajectory points.
    max_plan_duration: 3600.0
    max_points: 1000000.0
    # Dispersion studies (ValidatePlan's dispersions; docs/dispersions.md): the Dask
    # scheduler that runs their samples ("" = a cluster of this machine's cores, started at
    # the first study), how long to wait for it to answer (s), and the most samples one
    # request may ask for.
    dask_scheduler: ""
    dask_timeout: 10.0
    max_dispersions: 10000
