# A movable object of the scene (a module or a mirror tile).

# Object id, as in the scene file (e.g. "module_1").
string id

# Mass in kg.
float64 mass

# Pose of the object's body frame in the scene's world frame, in the initial state.
geometry_msgs/Pose pose

# Ids of the object's SIs (e.g. "module_1/bottom"), through which it latches to supports or is
# grasped by an end effector.
string[] interfaces

# Id of the SI each entry of interfaces is latched to in the initial state ("" when free).
string[] latched_to
