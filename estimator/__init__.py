"""State estimation on the locomotion PC (EKF: IMU, leg kinematics, wheel odometry).

Not built yet (issue 4). The stand controller needs no estimate: it works from
the joint encoders alone.
"""
