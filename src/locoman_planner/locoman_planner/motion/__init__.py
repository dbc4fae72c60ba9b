"""Motion layer: IK, joint-space paths, Cartesian moves, timing of the core (ROS-free)."""
