"""Perception (the APC): a robot-centric elevation map fused from depth scans with the
EKF's pose, its traversability, a coarse global map, and artifact confirmation.

Onboard: imports only ``rwlink`` and the shared contracts (``robot_model``), never MuJoCo
or the plant. The pure core is :class:`~perception.core.PerceptionCore`.
"""
