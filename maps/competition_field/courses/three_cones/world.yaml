# Course competition_field/three_cones. Written by maps/tools/draw_sites.py; the format is in docs/sites.md.
# Positions are WGS84 degrees; headings are compass degrees (0 = north, 90 = east).
description: Thesis test 3 - two bonus cones, then the final one near the halls (a simulated Pioneer 3-AT).
time_limit: 1200
start: {latitude: 37.65840811, longitude: -121.88636806, heading: 0}
cones:
  - {name: bonus_1, latitude: 37.65920098, longitude: -121.88732002, bonus: 0.5}
  - {name: bonus_2, latitude: 37.65923699, longitude: -121.88537073, bonus: 0.7}
  - {name: final, latitude: 37.66023709, longitude: -121.88573336, final: true}
obstacles:
  - {name: crate, shape: box, latitude: 37.65923702, longitude: -121.88686669, size: [1.0, 1.0], heading: 0, height: 0.8, color: [150, 110, 70]}
  - {name: barrel, shape: cylinder, latitude: 37.65974155, longitude: -121.88556337, radius: 0.3, height: 0.9, color: [40, 70, 140]}
movers:
  - {name: walker, path: [[37.65927305, -121.88618671], [37.65927304, -121.88584672]], speed: 1.0}
buttons:  # at the start line: black sets the GPS origin there; green, on the judge's signal, starts the run
  - {at: 0.5, press: black}
  - {at: 3.0, press: green}
