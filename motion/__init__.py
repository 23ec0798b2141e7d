"""What the loop (``controller``) and the planner (``planner``) both speak, below both.

* ``motion.gait``: the gait library, contact scheduler and swing profile.
* ``motion.plan_frame``: the velocity command, its limits, and the plan frame integrated
  from it (:class:`~motion.plan_frame.VelocityCommand`,
  :class:`~motion.plan_frame.DriveLimits`, :class:`~motion.plan_frame.PlanState`,
  :func:`~motion.plan_frame.advance_plan`, :func:`~motion.plan_frame.plan_rotation`).
* ``motion.plan``: the whole-body plan the MPC makes and the loop tracks
  (:class:`~motion.plan.MpcPlan`, :func:`~motion.plan.sample_plan`); its wire form is
  ``motion.plan_message``.

Pure: no I/O, no wall clock, no Pinocchio and no MuJoCo; time is sim time passed in.
"""
