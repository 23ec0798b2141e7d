name: hybrid_trot
description: >
  Trot while driving (hybrid trot) at 1 m/s, then 2 m/s: the whole-body MPC plans
  torso and wheels together at 50 Hz, the WBC tracks its plan at 400 Hz.
mode: lockstep
seed: 0
duration_s: 14.0
actuators: emulated
plant:
  terrain:
    - type: flat
  start: {x_m: 0.0, y_m: 0.0, yaw_deg: 0.0}
controller:
  type: wbc
  locomotion:
    gait: drive
    limits: {max_accel_mps2: 1.0, max_speed_mps: 2.0}
  command:
    keyframes:
      - {t_s: 1.0, forward_mps: 0.0}
      - {t_s: 2.0, forward_mps: 1.0}
      - {t_s: 7.0, forward_mps: 1.0}
      - {t_s: 8.0, forward_mps: 2.0}
      - {t_s: 14.0, forward_mps: 2.0}
planner:
  enabled: true
  period_ticks: 8
  latency_ticks: 8
  gait: trot
