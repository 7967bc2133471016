# A shopping centre (drawn) in San Mateo, CA: a parking lot, a plaza with bollards, a building on pilotis
# Drawn by maps/tools/draw_sites.py (edit that script, not this file).
# 1100 x 900 cells at 0.2 m = 220 x 180 m, north-aligned; heights.png / colors.png are the simulator's layers.
image: map.png
resolution: 0.2
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
geo:
  bottom_left: [37.54700000, -122.30400000]
  bottom_right: [37.54699997, -122.30151047]
  top_left: [37.54862180, -122.30400000]
  top_right: [37.54862177, -122.30151041]
  magnetic_declination: 13.3  # degrees east of true north, approximate for 2026 (WMM): check NOAA's calculator for the day of a run
