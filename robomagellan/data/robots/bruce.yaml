# Bruce: team DROID's RoboMagellan robot (UnB, 2017) on a Wild Thumper 6WD chassis.
# Frames: base_link x forward, y left, metres; angles in degrees (CCW positive).
# Figures marked "original" come from the robot's code (ORIGINAL.md), the rest are estimates.
name: bruce
description: Wild Thumper 6WD skid-steer, 11 sonars on the front arc, bumper, Pi camera, GPS, IMU
drive: skid_steer
body:
  length: 0.43          # overall, bumper included
  width: 0.30
  mass: 5.5             # kg: chassis, batteries, Raspberry Pi, two Arduino Megas, sensors
  inertia: 0.126        # kg m^2 about the vertical axis (a uniform 0.43 x 0.30 m box)
wheels:
  radius: 0.06          # original (robo_virtual)
  per_side: 3
  track_width: 0.40     # effective skid-steer track; the wheels are ~0.25 m apart (robo_virtual used 2 x 0.075)
  encoder_counts_per_rev: 1632.67   # original (ControladorVelocidade.ino)
  max_speed: 1.2        # m/s per side: what the conversion layer commands at most
motors:
  no_load_speed: 2.07   # m/s at full duty: 5.5 rev/s, the original controller's clamp
  time_constant: 0.12   # s, first-order response of wheel speed to duty
  traction: 0.8         # tyre-ground friction coefficient (grass / asphalt)
speed_controller:       # the motor board's loop on encoder speed (the original ran it every 20 ms)
  rate: 50
  kp: 0.6               # duty per m/s of error, on top of the feed-forward setpoint / no_load_speed
  ki: 4.0               # duty per m of accumulated error
odometry:               # how far the true robot differs from its nominal geometry
  wheel_radius_error: 0.01
  track_width_error: 0.05
  slip: 0.01            # mean longitudinal slip of the tyres (fraction)
bumper:
  depth: 0.03           # the touch-sensor plate across the front
  height: 0.10          # height of its middle above the ground
reading_timeout: 0.5     # s: a sonar, bumper, button or wheel-odometry reading older than this says nothing about now
sonars:
  model: hc_sr04
  rate: 10              # Hz per sensor (the original board read pairs every 200 ms: 5 Hz)
  mounts:               # [x, y, yaw]; us1 looks right (-90), us11 left (+90), 18 degree steps (bruce_tf)
    us1: [0.120, -0.150, -90]
    us2: [0.149, -0.143, -72]
    us3: [0.176, -0.121, -54]
    us4: [0.197, -0.088, -36]
    us5: [0.210, -0.046, -18]
    us6: [0.215, 0.000, 0]
    us7: [0.210, 0.046, 18]
    us8: [0.197, 0.088, 36]
    us9: [0.176, 0.121, 54]
    us10: [0.149, 0.143, 72]
    us11: [0.120, 0.150, 90]
camera:                 # Raspberry Pi camera v2 at (0.2, 0, 0.2) as in bruce_tf
  x: 0.20
  y: 0.0
  height: 0.20
  pitch: 5              # degrees down
  hfov: 62.2
  width: 320
  height_px: 240
  rate: 15
gps:
  x: -0.05
  y: 0.0
  rate: 5               # original: the board forwarded a fix every 200 ms
  cep: 2.5              # m, 50 % of fixes within this radius
imu:
  rate: 50
  yaw_noise: 1.0        # degrees (1 sigma) on the absolute heading
  yaw_rate_noise: 0.01  # rad/s (1 sigma)
  yaw_rate_bias: 0.005  # rad/s (1 sigma of the bias drawn at start)
  yaw_offset: 0         # the real BNO055's mounting (--imu; the simulator's IMU is ideal): robot heading minus
  upside_down: false    # the chip's, degrees CCW; and whether it is turned over (z down)
