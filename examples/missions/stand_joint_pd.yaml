name: stand_joint_pd
description: Stand on four wheels under a user's joint-space PD controller (examples/joint_pd.py) in the loop, through CAN.
mode: lockstep
seed: 0
duration_s: 10.0
actuators: emulated
plant:
  terrain:
    - type: flat
  start: {x_m: 0.0, y_m: 0.0, yaw_deg: 0.0}
controller:
  type: examples.joint_pd:JointPd
  params: {kp_leg_nm_per_rad: 300.0, kd_leg_nms_per_rad: 8.0}
