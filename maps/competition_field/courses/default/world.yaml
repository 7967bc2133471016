# Course competition_field/default. Written by maps/tools/draw_sites.py; the format is in docs/sites.md.
# Positions are WGS84 degrees; headings are compass degrees (0 = north, 90 = east).
description: Start in the south-east park, final cone by the west hall, ~215 m away through a fence gap.
time_limit: 600
start: {latitude: 37.65857026, longitude: -121.88516676, heading: 315}
cones:
  - {name: final, latitude: 37.65993978, longitude: -121.88692335, final: true}
obstacles:  # in the world but not on the map: the robot's sonars must find them
  - {name: crate, shape: box, latitude: 37.65885858, longitude: -121.88548407, size: [1.2, 0.8], heading: 20, height: 0.8, color: [150, 110, 70]}
  - {name: barrel, shape: cylinder, latitude: 37.65930908, longitude: -121.88600538, radius: 0.3, height: 0.9, color: [40, 70, 140]}
  - {name: trailer, shape: box, latitude: 37.65956137, longitude: -121.88658336, size: [4.0, 2.0], heading: 90, height: 2.2, color: [210, 210, 210]}
  - {name: cart, shape: box, latitude: 37.65983166, longitude: -121.88686668, size: [1.6, 1.0], heading: 0, height: 1.1, color: [90, 90, 160]}
movers:
  - {name: walker, path: [[37.65920097, -121.88636804], [37.65956136, -121.88636803]], speed: 1.2}
  - {name: jogger, path: [[37.65927306, -121.88732002], [37.65927304, -121.88573338]], speed: 2.5}
buttons:  # at the start line: black sets the GPS origin there; green, on the judge's signal, starts the run
  - {at: 0.5, press: black}
  - {at: 3.0, press: green}
