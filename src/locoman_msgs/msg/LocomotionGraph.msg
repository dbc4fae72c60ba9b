# The graph the locomotion search built (the paper's Fig 16): the contact states it reached
# and the steps it considered. The searches of one loco-manipulation share it. Filled only
# when the goal asks for it (PlanTask include_graph); empty otherwise.
GraphNode[] nodes
GraphEdge[] edges
