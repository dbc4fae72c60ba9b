# One latch or unlatch of a pair of standard interconnects (SIs), at a time on the plan's timeline.
# The robot is at rest (zero joint velocity) when a latch command happens.

# Time of the command, counted from the start of the plan (same timeline as Plan.trajectory).
builtin_interfaces/Duration time_from_start

# First SI of the mating pair: an end effector's SI (e.g. "wm/ee_a") or an object's SI.
string interface_a

# Second SI of the pair: the support's SI, or the object's SI that interface_a grasps.
string interface_b

# HOTDOCK mating orientation, 1..4: interface_a's frame is interface_b's mating frame turned
# by (rotation_index - 1) * 90 degrees about interface_b's z axis.
uint8 rotation_index

# true = latch (the two SIs become one rigid body), false = unlatch (they separate).
bool latch
