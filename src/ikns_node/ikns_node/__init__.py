"""Intrinsic Kinematic Null Space (IKNS) decoder of an arm doing a task, and the foot-based
EKNS alternative (seed 000, section 4): calibration, natural-neighbour interpolation and
the shared command.
"""
