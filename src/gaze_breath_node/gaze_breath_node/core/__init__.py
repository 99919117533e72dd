"""ROS-agnostic core of the gaze + diaphragmatic-respiration HMI (seed 002); no rclpy here.

- ``respiration``: belt filter, adaptive two-level thresholds, FORWARD / REST / BACKWARD.
- ``gaze_selection``: dwell-time target selection from a gaze ray.
- ``command``: selection + breathing state -> planar XRA rotation and extension.
- ``trial_scoring``: UR trial outcome (success, NE, TE, WE) from a recorded trajectory.
"""
