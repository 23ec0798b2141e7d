"""Planner (its own process on the LPC, 20-50 Hz): whole-body MPC (``planner.mpc``) and the
gait sequence generator. Pure libraries; the process shell wires them to Zenoh."""
