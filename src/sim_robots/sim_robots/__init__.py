"""Simulated robots that consume the shared command (wearable extra finger, planar extra arm,
Franka Panda), the per-DoF command mux and their safety layer.
"""
