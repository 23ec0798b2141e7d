"""Whole-body MPC and gait sequence generation (its own process on the LPC). Not built yet (issue 7)."""
