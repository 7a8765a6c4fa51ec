"""
The ROS-free core: the paper's equations, the file formats, and the calibrate node's logic.

The kinematics and loads (robot.py), compliance and actual frames, J' estimation, the fit,
identifiability, the calibration YAML and samples CSV, still detection and averaging
(capture.py) and the calibrate node's samples journal (journal.py). Imports numpy,
pinocchio, yaml and the standard library only: never rclpy, nor anything under nodes/ or
tools/, so the command line, the nodes and offline tools run the same code.
"""
