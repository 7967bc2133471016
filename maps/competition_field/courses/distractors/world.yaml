# Course competition_field/distractors. Written by maps/tools/draw_sites.py; the format is in docs/sites.md.
# Positions are WGS84 degrees; headings are compass degrees (0 = north, 90 = east).
description: A cone among orange things a detector must reject, in warm evening light with shadows.
time_limit: 120
start: {latitude: 37.65939019, longitude: -121.88732001, heading: 90}
cones:
  - {name: final, latitude: 37.65939469, longitude: -121.88722935, final: true}
obstacles:
  - {name: orange_bin, shape: box, latitude: 37.65935865, longitude: -121.88725202, size: [0.7, 0.6], heading: 0, height: 1.0, color: [235, 110, 20]}
  - {name: site_fence, shape: box, latitude: 37.65943523, longitude: -121.88717268, size: [5.0, 0.08], heading: 0, height: 1.0, color: [240, 100, 30]}
movers:
  - {name: person, path: [[37.65945325, -121.88729735], [37.65945325, -121.88718402]], speed: 0.8, shirt: [240, 110, 30]}
banners:  # flat pictures without a body: a sign on a pole, not on the ground
  - {name: sign, from: [37.65941722, -121.88725202], to: [37.65941992, -121.88724068], bottom: 1.8, top: 2.4, color: [245, 120, 20]}
lighting: {brightness: 0.75, color_temperature: 3800, sun_azimuth: 250, sun_elevation: 15, shadows: true}
buttons:  # at the start line: black sets the GPS origin there; green, on the judge's signal, starts the run
  - {at: 0.5, press: black}
  - {at: 3.0, press: green}
