# Load on one latched SI along a simulated plan, in the SI's own frame (z out of the mating face).

# The SI the load is measured at (the grounded end effector's SI).
string interface

# Sample times, in seconds from the start of the plan.
float64[] time

# Force (N) and torque (N m) that the structure applies to the robot through the SI, one per
# sample time, in the SI's frame.
geometry_msgs/Wrench[] wrench
