name: step_up
description: >
  Blind step up: a 0.20 m step met at 1 m/s, the whole-body MPC planning torso and
  wheels together. The robot drives; a wheel stopped by the riser (felt from its
  encoders and contact force, no terrain map) makes the loop brake and the planner's
  step reflex step the legs over one at a time (front pair, then hind pair), then it
  drives on at 1 m/s on top (docs/notes/blind-step-up.md).
mode: lockstep
seed: 0
duration_s: 14.0
actuators: emulated
plant:
  terrain:
    - type: flat
    - {type: step, start_x_m: 2.5, height_m: 0.20, length_m: 6.0, width_m: 3.0}
  start: {x_m: 0.0, y_m: 0.0, yaw_deg: 0.0}
controller:
  type: wbc
  locomotion:
    gait: drive
    limits: {max_accel_mps2: 1.0, max_speed_mps: 1.0}
    stall_brake: true
    hold_own_reference: true
    step_normal: true
  command:
    keyframes:
      - {t_s: 1.0, forward_mps: 0.0}
      - {t_s: 2.0, forward_mps: 1.0}
      - {t_s: 13.0, forward_mps: 1.0}
      - {t_s: 14.0, forward_mps: 0.0}
planner:
  enabled: true
  gait: drive
  step_reflex: true
