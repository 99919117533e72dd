"""Vibrotactile feedback (ViPro, seed 001 chapter 7, eq. 7.1) and the chest haptic display of
seed 002: robot state to duty cycles and tactor commands.
"""
