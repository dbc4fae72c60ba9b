# One segment of the contact sequence, on the plan's timeline. Walking steps and pick-and-place
# operations are each made of several segments; contact_index groups them.

# Kinds of segment.
uint8 TRANSFER = 1  # joint-space motion between two approach poses, away from any SI
uint8 APPROACH = 2  # straight Cartesian motion along the target SI's z axis, ends latched-ready
uint8 RETREAT = 3   # straight Cartesian motion along the SI's z axis, away from it after unlatching
uint8 LATCH = 4     # the robot rests while a latch command executes
uint8 UNLATCH = 5   # the robot rests while an unlatch command executes

# Phases of the task that a segment belongs to.
uint8 PHASE_LOCOMOTION = 1    # the robot relocates its base (a walking step)
uint8 PHASE_MANIPULATION = 2  # the robot picks or places an object, its base fixed
uint8 PHASE_RECONFIGURATION = 3  # a module of the robot latches to it or unlatches from it

# One of TRANSFER, APPROACH, RETREAT, LATCH, UNLATCH.
uint8 kind

# One of PHASE_LOCOMOTION, PHASE_MANIPULATION, PHASE_RECONFIGURATION.
uint8 phase

# Index (0-based) of the contact transition this segment belongs to: one walking step, one
# pick or one place. The number of walking steps is the number of distinct contact_index
# values among PHASE_LOCOMOTION segments.
uint32 contact_index

# Start and end of the segment, counted from the start of the plan.
builtin_interfaces/Duration start_time
builtin_interfaces/Duration end_time

# End effector latched to the structure (the fixed base) during the segment.
string grounded_end_effector

# End effector that moves during the segment; "" for a rest segment of the whole robot.
# A motion of both arms at once (DUAL_ARM_MANIPULATION): the first of moving_end_effectors.
string moving_end_effector

# SI the moving end effector leaves, and the SI it goes to; "" when not applicable.
string from_interface
string to_interface

# Largest joint torque over its limit in this segment's own time window, max over time and
# joints of |tau_i| / tau_limit_i (the paper's eq. 1). 1.0 = at the limit. A LATCH or UNLATCH
# rest reports the static load of holding the robot still in the contact state that carries
# it meanwhile (the one before a latch completes, the one after an unlatch).
float64 max_torque_ratio

# Contribution of this segment to the plan's cost (dimensionless, as Plan.cost); the steps'
# costs add up to Plan.cost.
float64 cost

# Largest SI load over its limit in this segment's own time window, max over time, over the
# robot's latched SIs (the grounded one, and the grasp while an object is held) and over the
# load components (axial, shear, bending, torsion). 1.0 = at the limit. Rests as above.
float64 max_wrench_ratio

# Every end effector that moves during the segment: moving_end_effector alone, or both arms of
# a DUAL_ARM_MANIPULATION motion (whose from_interface and to_interface then name one SI per
# arm, joined by "+"). Empty for a rest.
string[] moving_end_effectors
