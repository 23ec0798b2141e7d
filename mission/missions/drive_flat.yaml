name: drive_flat
description: >
  Drive on flat ground with all four wheels in contact: accelerate to 4 m/s (the
  thesis' top speed), hold it, brake to a stop. Whole-body controller, EKF in the loop.
mode: lockstep
seed: 0
duration_s: 12.0
actuators: emulated
plant:
  terrain:
    - type: flat
  start: {x_m: 0.0, y_m: 0.0, yaw_deg: 0.0}
controller:
  type: wbc
  locomotion:
    gait: drive
    limits: {max_accel_mps2: 1.5, max_speed_mps: 4.0}
  command:
    keyframes:
      - {t_s: 1.0, forward_mps: 0.0}
      - {t_s: 3.7, forward_mps: 4.0}
      - {t_s: 7.0, forward_mps: 4.0}
      - {t_s: 9.7, forward_mps: 0.0}
