"""
The ROS-free core: the paper's method and everything around it, as rooms stacked in order.

    model < sensor_model < estimation < files < monitoring < contact < calibration
          < identification < session

Each room may import errors.py, compiled.py (how the kernels that live with their equations
are compiled and cached), forked.py (independent fits on a process per core) and the rooms
before it, never one after it (test_layout.py):
model/ the robot, its sensor layout and its joint motion; sensor_model/ the paper's sensor
model and what a calibration is; estimation/ the wrench (eqs. 19-23) and the stream of
joint states and gauges it is computed from; files/ every file format; monitoring/ the
fault monitor; contact/ what a user changes on a running arm (zero, payload, filter, rest
check); calibration/ the fit (eqs. 7-17) with the links' inertials, outliers,
identifiability, pose planning and the report; identification/ the arm's dynamics from a
run of it moving (inertials, offsets, friction) and the excitation that makes them
visible; session/ the estimator node's whole per-sample pipeline and the record of what
changed during a session, so that a recording replays. Imports numpy, scipy, numba,
pinocchio, yaml and the standard library only: never rclpy, nor anything under nodes/,
tools/ or harness/.
"""
