# robot_localization's test2.bag (a Clearpath Jackal) as this robot's executive topics; its IMU is aligned
# with the body.
topics:
  /imu/data:
    to: /imu
  /jackal_velocity_controller/odom:
    to: /odom
    twist_only: true
    level_with: /imu/data
