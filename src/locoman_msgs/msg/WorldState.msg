# The world state: the scene as it is now, as the plans executed one after another leave it
# (published by the executor on /locoman/world_state, transient local: a late subscriber
# gets the latest).

# When it last changed, and how many times it has changed since the scene file was loaded.
builtin_interfaces/Time stamp
uint64 revision

# The scene it is a state of (as in the scene file).
string scene

# The robot: grounded end effector, base support and rotation index, joint positions, and
# what it holds.
ContactState robot

# Every pair of SIs latched now: the robot's feet and grasps, and each object on its support.
Latch[] latches

# A modular robot's assembly now (its robot file's assemblies; issue 26) and the modules
# parked off it. A reconfiguration plan changes them. "" while the robot is its URDF (a
# robot without modules, or the URDF's own assembly, with nothing parked).
string assembly
ParkedModule[] parked_modules
