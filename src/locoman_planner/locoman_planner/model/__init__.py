"""Model layer: robot (re-rootable kinematic tree), scene, collision, dynamics of the core (ROS-free)."""
