"""Contact layer of the core (ROS-free): task_planner.TaskPlanner takes a task and hands it
to its kind (task_kinds.py): the paper's locomotion, manipulation and loco-manipulation
(locomotion_task.py, manipulation_task.py, loco_manipulation.py), and beyond the paper
pick-relocate-place (pick_relocate_place.py) and dual-arm manipulation (dual_arm.py); the
kinds plan with services.py, on the locomotion search (locomotion.py) and the manipulation
planner (manipulation.py)."""
