"""What locoman's planner and validator share, and nothing that plans or simulates: error
codes (``errors``), configuration files (``config``), the URDF (``urdf``), robot and scene
files read into plain data (``robot``, ``scene``), poses and the SI's mating frames
(``spatial``), contact states (``state``) and the ROS plumbing of the nodes (``ros``).
The validator depends on this package alone, so that it shares no planning or physics code
with the planner whose plans it checks."""
