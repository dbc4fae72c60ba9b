# Everything a controller or simulator bridge needs to execute a task.

# Name of the robot the plan is for (as in the robot configuration), e.g. "mosar_wm".
string robot

# Name of the scene the plan was made in, e.g. "mosar_demonstrator".
string scene

# The whole plan as one trajectory of the physical robot's joints (URDF names). Times strictly
# increase from 0; positions (rad), velocities (rad/s) and accelerations (rad/s^2) are filled
# at every point; the velocity is zero wherever a latch command happens and at the end.
trajectory_msgs/JointTrajectory trajectory

# Latch and unlatch commands, in time order, on the trajectory's timeline.
LatchCommand[] latch_commands

# The contact sequence, segment by segment, in time order.
PlanStep[] steps

# Contact state at the start and at the end of the plan.
ContactState start
ContactState end

# Total cost of the plan (dimensionless): the weighted sum the planner minimised, and exactly
# the sum of the steps' cost (each term sits on one step). c_e and c_m are largest torque
# ratios (max over time and joints of |tau_i| / tau_limit_i).
# - LOCOMOTION: sum over walking steps of w_vertex c_v + w_edge c_e, c_v the step's distance
#   to the target support over its parent's, c_e the step's largest torque ratio; each on
#   the step's TRANSFER segment.
# - MANIPULATION: w_manipulation c_m, c_m the largest torque ratio along the pick, carry and
#   release motions; on the segment where that largest ratio occurs.
# - LOCO_MANIPULATION: w_locomotion c_l(b) + w_manipulation c_m (the paper's eq. 2), c_l the
#   distance of the base b from the start over that of the pick-place midpoint; c_l on the
#   TRANSFER of the last walking step, c_m as for MANIPULATION.
# A plan slowed down to pass validation keeps the cost it was planned with.
float64 cost

# Largest joint torque over its limit along the plan, max over time and joints of
# |tau_i| / tau_limit_i (the max over the steps). Below 1.0 means within the torque limits.
float64 max_torque_ratio

# Largest SI load over its limit along the plan, max over latched SIs and load components
# (axial, shear, bending, torsion; the max over the steps). Below 1.0 means within the SI
# load limits.
float64 max_wrench_ratio

# Every pair of SIs latched at the plan's start: the world it was planned in (the grounded
# foot, any other latched foot, the grasp, and each object on its support). Empty in plans
# made before this field; they start with the objects where the scene file's initial state
# has them.
Latch[] start_latches

# The margin the plan was planned to keep (PlanTask's goal margin, or the node's default): a
# fraction of every limit left free. Every joint velocity, acceleration and torque and every
# SI load component was planned to at most (1 - margin) of its limit.
float64 margin

# The margin the plan actually keeps on each kind of limit: 1 minus the largest ratio of that
# kind along the plan (velocity and acceleration: |v_i| / v_limit_i and |a_i| / a_limit_i over
# the trajectory's points; torque and wrench: 1 - max_torque_ratio and 1 - max_wrench_ratio).
# At least margin on a plan made with it; negative would mean a limit is broken.
float64 velocity_margin
float64 acceleration_margin
float64 torque_margin
float64 wrench_margin

# A modular robot's assembly at the plan's start, and the modules parked then (issue 26):
# the robot its trajectory drives. "" when the robot is its URDF (a robot without modules,
# or the URDF's own assembly, with nothing parked), as in plans made before these fields.
string assembly
ParkedModule[] parked_modules
