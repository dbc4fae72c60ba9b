# The executor on a real robot (docs/ros2_control.md): give this file after the others,
#   scripts/launch.sh --params-file config/executor_ros2_control.yaml
# Each motion segment between latch commands goes to the robot's joint_trajectory_controller
# as a FollowJointTrajectory goal; each latch command to its SI driver (CommandLatch).
/**/executor:
  ros__parameters:
    robot_interface: follow_joint_trajectory
    # The controller's action: /<controller name>/follow_joint_trajectory.
    controller_action: /joint_trajectory_controller/follow_joint_trajectory
    # The SI driver's service (locoman_msgs/srv/CommandLatch).
    si_driver_service: /si_driver/command_latch
    # The robot's measured joints (its joint_state_broadcaster), and how far (rad) they may
    # be from a plan's start before anything is sent.
    joint_states_topic: /joint_states
    controller_start_tolerance: 0.01
    # Each segment's path and goal tolerances (rad, every joint; 0: the controller's own)
    # and the time past a segment's end to reach its goal tolerance (s).
    controller_path_tolerance: 0.05
    controller_goal_tolerance: 0.01
    controller_goal_time_tolerance: 1.0
    # Longest waits (s): the controller and the driver to be found and accept; a latch.
    controller_timeout: 5.0
    latch_timeout: 30.0
    # A real robot runs as planned, never faster.
    max_time_scale: 1.0
