# A support: a standard interconnect fixed on the structure, where an end effector or an
# object can latch.

# Support id, as in the scene file (e.g. "servicer/s3").
string id

# Structure body the support belongs to (e.g. "servicer").
string body

# SI type (e.g. "hotdock"); only SIs of compatible types mate.
string si_type

# Pose of the SI's mating frame in the scene's world frame (z out of the mating face).
geometry_msgs/Pose pose

# What is latched to the support: an object's SI, an end effector, or "" when free. In
# GetScene: now, as its world says (the scene file's initial state before a world state came).
string latched_to
