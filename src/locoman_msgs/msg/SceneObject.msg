# A movable object of the scene (a module or a mirror tile).

# Object id, as in the scene file (e.g. "module_1").
string id

# Mass in kg.
float64 mass

# Pose of the object's body frame in the scene's world frame. In GetScene: now (the latest
# world state; the scene file's initial state before one came).
geometry_msgs/Pose pose

# Ids of the object's SIs (e.g. "module_1/bottom"), through which it latches to supports or is
# grasped by an end effector.
string[] interfaces

# What each entry of interfaces is latched to ("" when free): a support or an end effector.
# In GetScene: now, as its world says.
string[] latched_to
