# drawn by draw.py: a wall with one 3 m gap and a closed pen
image: map.png
resolution: 0.2
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
geo:
  bottom_left: [-15.765400000, -47.872600000]
  bottom_right: [-15.765400000, -47.872226721]
  top_left: [-15.765128890, -47.872600000]
  top_right: [-15.765128890, -47.872226721]
