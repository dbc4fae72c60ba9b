"""locoman's validation layer: dynamic simulation of whole plans and constraint checks.

It uses only the planner core's model layer (robot, scene, collision, dynamics), never its
search or motion code, so that it stays an independent check.
"""
