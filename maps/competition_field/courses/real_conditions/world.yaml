# Course competition_field/real_conditions. Written by maps/tools/draw_sites.py; the format is in docs/sites.md.
# Positions are WGS84 degrees; headings are compass degrees (0 = north, 90 = east).
description: What real photos show and the other courses lack - a collared cone before an orange construction fence, a slender 28-inch cone against a red brick wall, a collapsible cone, all into a low sun with glare, motion blur when turning.
time_limit: 300
start: {latitude: 37.65947128, longitude: -121.88777334, heading: 90}
cones:
  - {name: bonus_1, latitude: 37.65945326, longitude: -121.88749001, bonus: 0.5, collar: true}
  - {name: bonus_2, latitude: 37.65956137, longitude: -121.88715002, bonus: 0.7, collar: true, shape: slender}
  - {name: final, latitude: 37.65943523, longitude: -121.88675336, final: true, collar: true, shape: collapsible}
obstacles:
  - {name: brick_wall, shape: box, latitude: 37.65956137, longitude: -121.88712508, size: [0.3, 5.0], heading: 90, height: 2.0, color: [160, 62, 42]}
  - {name: barrier, shape: box, latitude: 37.65945505, longitude: -121.88673069, size: [0.5, 2.0], heading: 90, height: 0.9, color: [225, 60, 40]}
banners:  # flat pictures without a body: the construction fence's mesh right behind the first cone
  - {name: construction_fence, from: [37.65943073, -121.88748321], to: [37.65948029, -121.88748321], bottom: 0.0, top: 1.1, color: [245, 110, 25]}
lighting: {brightness: 0.85, color_temperature: 3600, sun_azimuth: 95, sun_elevation: 9, shadows: true, exposure: 0.033, glare: true}
buttons:  # at the start line: black sets the GPS origin there; green, on the judge's signal, starts the run
  - {at: 0.5, press: black}
  - {at: 3.0, press: green}
