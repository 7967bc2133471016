# Course brasilia_block/odometry_route. Written by maps/tools/draw_sites.py; the format is in docs/sites.md.
# Positions are WGS84 degrees; headings are compass degrees (0 = north, 90 = east).
description: Thesis test 2 - start and goal given as GPS on a Brasilia block; the route goes around a slab.
time_limit: 600
start: {latitude: -15.76458667, longitude: -47.87241336, heading: 90}
cones:
  - {name: final, latitude: -15.76404445, longitude: -47.87101357, final: true}
movers:
  - {name: resident, path: [[-15.76521926, -47.87132152], [-15.76395408, -47.87132153]], speed: 1.1}  # east of the fenced playground
buttons:  # at the start line: black sets the GPS origin there; green, on the judge's signal, starts the run
  - {at: 0.5, press: black}
  - {at: 3.0, press: green}
