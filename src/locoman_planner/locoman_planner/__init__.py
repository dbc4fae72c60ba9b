"""locoman's planning core: models, motion and contact planning. ROS-free.

The ROS 2 nodes and the command-line client live in ``locoman_planner.ros``; nothing else in
this package imports rclpy or locoman_msgs.
"""
