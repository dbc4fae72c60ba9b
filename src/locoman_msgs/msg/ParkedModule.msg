# A module of a modular robot off the robot (issue 26): latched to a support by one of its
# SIs, its joints locked (held by their brakes) where it was left.

# The module's id, as in the robot file's modules.
string module

# Its SI (interface_a) latched to the support (interface_b), with the rotation index.
Latch latched_to

# Its joints' positions (rad), by name; velocities and efforts are empty.
sensor_msgs/JointState joint_state
