# A pair of SIs latched together.

# The two SIs of the pair (an end effector's, an object's or a support's).
string interface_a
string interface_b

# HOTDOCK mating orientation, 1..4, as in LatchCommand.
uint8 rotation_index
