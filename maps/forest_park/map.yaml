# A wooded park (drawn), at Golden Gate Park, San Francisco: dense trees, a stream with footbridges
# Drawn by maps/tools/draw_sites.py (edit that script, not this file).
# 1250 x 1250 cells at 0.2 m = 250 x 250 m, north-aligned; heights.png / colors.png are the simulator's layers.
image: map.png
resolution: 0.2
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
geo:
  bottom_left: [37.76800000, -122.49000000]
  bottom_right: [37.76799997, -122.48716259]
  top_left: [37.77025241, -122.49000000]
  top_right: [37.77025238, -122.48716250]
  magnetic_declination: 13.2  # degrees east of true north, approximate for 2026 (WMM): check NOAA's calculator for the day of a run
