name: side_ramp_roll_monitor
description: >
  Drive at 0.6 m/s with the right wheels over a low ramp beside the track (6 deg, 0.13 m
  high) and the left ones on the ground, so that the base rolls about 10 deg and back.
  A user's monitor node on the operator host (examples/roll_monitor.py) reads the
  estimator's state and publishes an alarm when the roll passes 8 deg.
mode: lockstep
seed: 0
duration_s: 9.5
actuators: ideal
plant:
  terrain:
    - type: flat
    - {type: incline, start_x_m: 0.8, length_m: 1.2, angle_deg: 6.0, plateau_m: 0.4, width_m: 0.4}
  start: {x_m: 0.0, y_m: 0.3, yaw_deg: 0.0}
controller:
  type: wbc
  command:
    keyframes:
      - {t_s: 1.0, forward_mps: 0.0}
      - {t_s: 1.5, forward_mps: 0.6}
      - {t_s: 9.0, forward_mps: 0.6}
      - {t_s: 9.5, forward_mps: 0.0}
nodes:
  - name: roll_monitor
    host: operator
    entry: examples.roll_monitor:RollMonitor
    period_ticks: 4                       # every state the loop publishes (100 Hz)
    latency_ticks: 1
    subscribes: {state: lpc/controller/state}
    publishes: {alarm: Alarm}
    params: {roll_limit_deg: 8.0, clear_margin_deg: 1.0}
