# Parameters of the executor node (/locoman/execute_plan, /locoman/world_state): the
# simulator bridge that plays plans and owns the world state.
/**/executor:
  ros__parameters:
    # Scene the world starts in (absolute, or relative to the project root).
    scene_file: config/scenes/mosar_demonstrator.yaml
    # Joint references (and /joint_states messages) per second of wall time, Hz.
    rate: 100.0
    # Fastest time_scale a goal may ask for: this executor drives a simulated robot, which
    # may replay a plan faster than planned as a preview. A real robot's bridge keeps 1.
    max_time_scale: 10.0
    # The validator's ValidatePlan service (relative: in the executor's namespace, where
    # scripts/launch.sh starts the validator), which simulates the plan of a goal with simulate.
    validator_service: validate_plan
    # Longest wait (s) for the validator to simulate a plan of a goal with simulate.
    validator_timeout: 120.0
    # simulated: plays plans on the simulated robot above. follow_joint_trajectory: drives a
    # ros2_control robot (its parameters: config/executor_ros2_control.yaml and
    # docs/ros2_control.md).
    robot_interface: simulated
    # A Foxglove WebSocket server of the executor's topics, live: its port (0: none) and the
    # address it binds to (it has no authentication: keep it on 127.0.0.1 unless the
    # network is yours).
    foxglove_port: 0
    foxglove_host: 127.0.0.1
