"""Contact layer: locomotion search, manipulation, loco-manipulation of the core (ROS-free)."""
