# A university campus (drawn) at UnB's Darcy Ribeiro campus, Brasilia: narrow passages, fenced yards
# Drawn by maps/tools/draw_sites.py (edit that script, not this file).
# 1200 x 1000 cells at 0.2 m = 240 x 200 m, north-aligned; heights.png / colors.png are the simulator's layers.
image: map.png
resolution: 0.2
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
geo:
  bottom_left: [-15.76600000, -47.87200000]
  bottom_right: [-15.76599999, -47.86976032]
  top_left: [-15.76419260, -47.87200000]
  top_right: [-15.76419259, -47.86976034]
  magnetic_declination: -21.9  # degrees east of true north, approximate for 2026 (WMM): check NOAA's calculator for the day of a run
