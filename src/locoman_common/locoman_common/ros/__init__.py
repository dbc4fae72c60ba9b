"""The ROS plumbing every locoman node shares: start-up, parameters, durations."""
