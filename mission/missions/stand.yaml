name: stand
description: Stand on four wheels and hold the pose under the joint impedance controller.
mode: lockstep
seed: 0
duration_s: 10.0
actuators: emulated
plant:
  terrain:
    - type: flat
  start: {x_m: 0.0, y_m: 0.0, yaw_deg: 0.0}
controller:
  type: impedance
  period_ticks: 1
  latency_ticks: 1
