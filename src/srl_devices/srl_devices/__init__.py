"""Bridges from the SRL graph to real devices: serial robots and feedback boards, LSL sensors."""
