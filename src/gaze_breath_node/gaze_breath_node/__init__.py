"""Gaze target selection and diaphragmatic-respiration decoder (seed 002): adaptive two-level
thresholds on the belt signal, dwell-time gaze selection and the shared command.
"""
