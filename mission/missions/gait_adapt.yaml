name: gait_adapt
description: >
  Online gait generation: straight driving, a gentle and a sharp turn. The contact
  sequence comes from the kinematic leg utilities (thesis section 5.5.2): pure driving
  straight, steps where the non-steerable wheels would be dragged sideways.
mode: lockstep
seed: 0
duration_s: 16.0
actuators: emulated
plant:
  terrain:
    - type: flat
  start: {x_m: 0.0, y_m: 0.0, yaw_deg: 0.0}
controller:
  type: wbc
  locomotion:
    gait: drive
    limits: {max_accel_mps2: 1.0, max_speed_mps: 1.5, max_yaw_rate_radps: 0.8}
  command:
    keyframes:
      - {t_s: 1.0, forward_mps: 0.0}
      - {t_s: 2.0, forward_mps: 1.0}
      - {t_s: 5.0, forward_mps: 1.0, yaw_rate_radps: 0.0}
      - {t_s: 5.5, forward_mps: 1.0, yaw_rate_radps: 0.2}
      - {t_s: 8.5, forward_mps: 1.0, yaw_rate_radps: 0.2}
      - {t_s: 9.0, forward_mps: 0.5, yaw_rate_radps: 0.6}
      - {t_s: 13.0, forward_mps: 0.5, yaw_rate_radps: 0.6}
      - {t_s: 13.5, forward_mps: 0.5, yaw_rate_radps: 0.0}
      - {t_s: 15.0, forward_mps: 0.0}
planner:
  enabled: true
  gait: generated
