"""Torque sensor crosstalk calibration with actual sensing frames, and wrench estimation."""
