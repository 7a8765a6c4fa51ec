"""
The ROS-free core: the paper's method and everything around it, as rooms stacked in order.

    model < sensor_model < estimation < monitoring < calibration < identification < files

Each room may import errors.py, compiled.py (how the kernels that live with their equations
are compiled and cached) and the rooms before it, never one after it (test_layout.py):
model/ the robot, its sensor layout and its joint motion; sensor_model/ the paper's sensor
model and what a calibration is; estimation/ the wrench (eqs. 19-23) and the pipeline of a
stream; monitoring/ the fault monitor, zero, payload and filters; calibration/ the fit
(eqs. 7-17) with the links' inertials, outliers, identifiability and pose planning;
identification/ the arm's dynamics from a run of it moving (inertials, offsets, friction)
and the excitation that makes them visible; files/ every file format. Imports numpy,
scipy, numba, pinocchio, yaml and the standard library only: never rclpy, nor anything
under nodes/, tools/ or harness/.
"""
