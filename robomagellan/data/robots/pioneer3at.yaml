# Adept MobileRobots Pioneer 3-AT, the robot of the thesis's simulation test (Gazebo, thesis 4.4).
# Frames: base_link x forward, y left, metres; angles in degrees (CCW positive).
# It keeps Bruce's sensor set (11 sonars us1..us11, bumper, camera) so the same behaviours run on it.
name: pioneer3at
description: Pioneer 3-AT 4-wheel differential (skid-steer) drive with Bruce's sensor set
drive: differential
body:
  length: 0.51          # overall, bumper included (the P3-AT is 0.508 x 0.497 m)
  width: 0.49
  mass: 14.0            # kg: 12 kg robot + laptop and sensors
  inertia: 0.58         # kg m^2 (a uniform box)
wheels:
  radius: 0.11          # 21.5 cm pneumatic tyres
  per_side: 2
  track_width: 0.48     # effective track; the wheels are 0.40 m apart
  encoder_counts_per_rev: 52600   # ~76 ticks/mm, approximate
  max_speed: 0.7        # m/s, the P3-AT's rated top speed
motors:
  no_load_speed: 0.9
  time_constant: 0.15
  traction: 0.8
speed_controller:
  rate: 50
  kp: 0.8
  ki: 5.0
odometry:
  wheel_radius_error: 0.005
  track_width_error: 0.03
  slip: 0.01
bumper:
  depth: 0.03
  height: 0.12
reading_timeout: 0.5     # s: a sonar, bumper, button or wheel-odometry reading older than this says nothing about now
sonars:
  model: hc_sr04
  rate: 10
  mounts:
    us1: [0.150, -0.245, -90]
    us2: [0.181, -0.233, -72]
    us3: [0.209, -0.198, -54]
    us4: [0.231, -0.144, -36]
    us5: [0.245, -0.076, -18]
    us6: [0.250, 0.000, 0]
    us7: [0.245, 0.076, 18]
    us8: [0.231, 0.144, 36]
    us9: [0.209, 0.198, 54]
    us10: [0.181, 0.233, 72]
    us11: [0.150, 0.245, 90]
camera:
  x: 0.18
  y: 0.0
  height: 0.40
  pitch: 8
  hfov: 62.2
  width: 320
  height_px: 240
  rate: 15
gps:
  x: 0.0
  y: 0.0
  rate: 5
  cep: 2.5
imu:
  rate: 50
  yaw_noise: 1.0
  yaw_rate_noise: 0.01
  yaw_rate_bias: 0.005
