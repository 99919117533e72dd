"""Bring-up of the SRL control workspace: the demo, graph tools and evaluation."""
