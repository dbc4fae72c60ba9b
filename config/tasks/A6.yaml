# scene: config/scenes/mirror_portal_in_series.yaml (the in-series walker before a portal, g/20)
# A6 (issue 26): a wall crosses the gallery at x = -2.8 m with an opening 0.85 m high over
# the strip. The MAR cannot cross it: its torso (a 0.918 m sphere) does not pass the
# opening (config/scenes/mirror_portal.yaml, the same walk: test/test_assemblies.py). The
# in-series walker, the torso parked, threads its arms through and walks from
# backplane/pp2p0 to backplane/pp8p0 beyond the wall.
task: 1  # LOCOMOTION
target_support: backplane/pp8p0
seed: 1
