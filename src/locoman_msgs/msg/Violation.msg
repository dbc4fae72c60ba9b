# One constraint broken along a plan, found by the validation layer.

uint8 COLLISION = 1           # robot or held object intersects the structure or another object
uint8 SELF_COLLISION = 2      # two non-adjacent links of the robot intersect
uint8 POSITION_LIMIT = 3      # a joint is outside its position range (rad)
uint8 VELOCITY_LIMIT = 4      # a joint moves faster than its velocity limit (rad/s)
uint8 ACCELERATION_LIMIT = 5  # a joint accelerates beyond its acceleration limit (rad/s^2)
uint8 TORQUE_LIMIT = 6        # a joint needs more torque than its drive gives (N m)
uint8 WRENCH_LIMIT = 7        # an SI's load exceeds its axial, shear, bending or torsion limit
uint8 TRACKING_ERROR = 8      # the simulated joint departs from the reference beyond tolerance (rad)
uint8 DISCONTINUITY = 9       # the trajectory jumps, its times do not increase, or fields are missing
uint8 LATCH_MISMATCH = 10     # a latch command names SIs that are not mated in the geometry
uint8 GROUNDING_LOST = 11     # an unlatch leaves the robot with no SI tied to the structure
uint8 LATCH_STATE = 12        # a latch or unlatch that does not match the current latch graph
uint8 OBJECT_UNSUPPORTED = 13 # an object is left with neither a support nor a grasp
uint8 CLOSED_CHAIN_MOTION = 14  # joints move while two SIs hold the robot, pulling one off
uint8 NOT_AT_REST = 15        # a latch or unlatch while the robot moves (rad/s)
uint8 START_MISMATCH = 16     # the plan's start differs from its first point or the scene

# One of the constants above.
uint8 code

# Time of the (first) violation, in seconds from the start of the plan.
float64 time

# What broke the constraint: a joint name, an SI id and load component, or "body_a|body_b".
string subject

# The value reached, in the unit of the constraint (rad, rad/s, rad/s^2, N m, N, m).
float64 value

# The limit that value broke, in the same unit.
float64 limit

# A sentence a person can act on.
string message
