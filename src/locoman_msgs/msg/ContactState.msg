# The robot's contact configuration: where it stands, how it is posed, what it holds.

# End effector whose SI is latched to the base support, the robot's fixed base (e.g. "ee_a").
string grounded_end_effector

# Support the grounded end effector is latched to. In a goal, "" means: the scene's initial state.
string base_support

# Rotation index (1..4) of the grounded end effector on the base support; 0 = unknown or any.
uint8 base_rotation_index

# Joint positions (rad) by physical joint name, as in the robot's URDF. Velocities and efforts
# may be empty.
sensor_msgs/JointState joint_state

# Object (module or tile) the robot holds; "" when it holds none.
string held_object

# End effector that holds held_object; "" when none.
string holding_end_effector

# The held object's SI latched to the holding end effector; "" when none.
string grasp_interface

# Rotation index (1..4) of the holding end effector on grasp_interface; 0 when none.
uint8 tip_rotation_index
