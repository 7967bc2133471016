# robot_localization's test1.bag (a Clearpath Husky outdoors) as this robot's executive topics.
# The IMU's mounting is the static transform of robot_localization's own test launch file
# (base_link -> imu_link: yaw -90 deg, roll +90 deg).
topics:
  /imu/data:
    to: /imu
    mount: {roll: 90, pitch: 0, yaw: -90}
  /husky_velocity_controller/odom:
    to: /odom
    twist_only: true
    level_with: /imu/data
  /fix:
    to: /gps/fix
