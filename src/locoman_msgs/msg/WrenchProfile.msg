# Load on one latched SI along a simulated plan, in the SI's own frame (z out of the mating face).

# The SI the load is measured at: an end effector latched to the structure (e.g. "ee_a"), or
# "end effector|SI" for one latched to an object (a grasp, e.g. "ee_b|module_2/top").
string interface

# Sample times, in seconds from the start of the plan.
float64[] time

# Force (N) and torque (N m) that the structure applies to the robot through the SI (for a
# grasp: that the end effector applies to the held object), one per sample time, in the SI's
# frame.
geometry_msgs/Wrench[] wrench
