# scene: config/scenes/mirror_telescope.yaml (MIRROR MAR on the telescope backplane, g/20)
# L7 (paper, Table 1, Fig. 9b): MAR locomotion over a short distance (the paper's graph has
# 26 nodes). Here: from the scene's start (ee_l on backplane/pm1p0, at (-0.6, 0)) past
# tile_10 and tile_14 to backplane/pp3m1 at (1.5, -0.52), 2.16 m away.
# ASSUMED: Fig. 9b's supports are not published; the distances grow from L6 to L10 as the
# paper's graphs do. The MAR spans up to about 4.3 m (two 1.8 m arms and the torso), so
# this may take a single step; the paper's robot stayed in a smaller part of its workspace.
task: 1  # LOCOMOTION
target_support: backplane/pp3m1
seed: 1
