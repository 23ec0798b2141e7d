name: drive_course
description: >
  The driving course at 1 m/s, blind: a 0.20 m step down (as in the thesis), bumps,
  a 10 deg incline up and down, then a gentle curve made by yawing the base, and a stop.
mode: lockstep
seed: 0
duration_s: 24.0
actuators: emulated
plant:
  terrain:
    - type: flat
    - {type: step, start_x_m: -3.0, height_m: 0.20, length_m: 5.0, width_m: 3.0}
    - {type: bumps, start_x_m: 4.0, length_m: 3.0, height_m: 0.03, spacing_m: 0.8, width_m: 3.0}
    - {type: incline, start_x_m: 9.0, length_m: 3.0, angle_deg: 10.0, plateau_m: 1.0, width_m: 3.0}
  start: {x_m: 0.0, y_m: 0.0, yaw_deg: 0.0}
controller:
  type: wbc
  locomotion:
    gait: drive
    limits: {max_accel_mps2: 1.0, max_speed_mps: 2.0, max_yaw_rate_radps: 0.3}
  command:
    keyframes:
      - {t_s: 1.0, forward_mps: 0.0}
      - {t_s: 2.0, forward_mps: 1.0}
      - {t_s: 18.5, forward_mps: 1.0, yaw_rate_radps: 0.0}
      - {t_s: 19.0, forward_mps: 1.0, yaw_rate_radps: 0.2}
      - {t_s: 20.5, forward_mps: 1.0, yaw_rate_radps: 0.2}
      - {t_s: 21.0, forward_mps: 1.0, yaw_rate_radps: 0.0}
      - {t_s: 22.0, forward_mps: 0.0}
