"""Test-session settings shared by every test directory.

ROS 2 isolation: every node a test starts, and every client in this process, uses a domain
id of this session's own and discovers peers on this machine only. Set here, before any test
module imports rclpy.
"""

import os

os.environ["ROS_DOMAIN_ID"] = str(20 + os.getpid() % 80)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
