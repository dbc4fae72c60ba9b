"""locoman's validation layer: dynamic simulation of whole plans and constraint checks.

It imports nothing of locoman_planner: from locoman_common it takes error codes, plain data
read from the robot and scene files, contact states and the nodes' ROS plumbing. Its plant,
collision model and SI mating geometry are its own, so that it stays an independent check:
a bug in the planner's model shows up as a violation, not repeated here.
"""
