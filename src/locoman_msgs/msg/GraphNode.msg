# One contact state the locomotion search reached (a node of the paper's Fig 16).

# End effector latched to the structure in this state, the support, and its rotation index.
string grounded_end_effector
string base_support
uint8 base_rotation_index

# Cheapest cost-to-come found for this state (dimensionless, as Plan.cost of a locomotion).
float64 cost

# true = the search expanded it (tried steps from it).
bool expanded

# true = on the walk the returned plan takes; start = the search's start; goal = where
# that walk ends.
bool on_path
bool start
bool goal
