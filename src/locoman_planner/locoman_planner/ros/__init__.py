"""The ROS 2 side of locoman: thin rclpy nodes, message conversions and the CLI."""
