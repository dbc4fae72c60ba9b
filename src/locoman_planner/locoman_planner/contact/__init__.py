"""Contact layer of the core (ROS-free): locomotion search, manipulation, loco-manipulation,
and beyond the paper pick-relocate-place (carry.py) and dual-arm manipulation (dual_arm.py)."""
