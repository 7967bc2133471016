# Course competition_field/fine_approach. Written by maps/tools/draw_sites.py; the format is in docs/sites.md.
# Positions are WGS84 degrees; headings are compass degrees (0 = north, 90 = east).
description: Thesis test 1 - the robot starts 6 m from the cone, which it sees 20 degrees to its right.
time_limit: 60
start: {latitude: 37.65938117, longitude: -121.88664003, heading: 0}
cones:
  - {name: final, latitude: 37.65943197, longitude: -121.88661677, final: true}
buttons:  # at the start line: black sets the GPS origin there; green, on the judge's signal, starts the run
  - {at: 0.5, press: black}
  - {at: 3.0, press: green}
