"""
The simulated robot: an arm whose torque sensors crosstalk, and what it does over time.

truth.py holds the ground-truth sensor model (the paper's Table 1 rows, random actual
frames, axial sensitivity) that the sim node, the tests and `simulate` draw readings from;
routine.py the operator's calibration and validation sessions as timed steps. May import
the core; never rclpy, nodes/ or tools/. The product's math never imports from here.
"""
