# One walking step the locomotion search considered (an edge of the paper's Fig 16).

# How the step ended.
uint8 PLANNED = 0    # planned in full: a collision-free motion within the limits; child is set
uint8 FAILED = 1     # its motion could not be planned within the constraints
uint8 NO_IK = 2      # no joint configuration reaches the support (dropped before planning)
uint8 NOT_TRIED = 3  # still waiting in the queue when the search ended

# Index in LocomotionGraph.nodes of the state it starts from, and of the state it reached
# (-1 unless PLANNED).
uint32 parent
int32 child

# The end effector that steps, the support it goes to, and the rotation index (0 = the one
# needing least torque, not chosen yet).
string moving_end_effector
string to_support
uint8 rotation_index

# One of the constants above.
uint8 status

# PLANNED: the step's cost (w_vertex c_v + w_edge c_e); otherwise the lower bound it was
# queued with (dimensionless).
float64 cost

# true = a step of the walk the returned plan takes.
bool on_path
