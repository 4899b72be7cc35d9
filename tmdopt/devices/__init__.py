"""Devices and fair baselines: inerters, skyhook, the LQ active limit."""
