"""
The paper's sensor model, which calibration and estimation both stand on.

compliance.py (z = C L + b, eqs. 7-8, and Table 1's crosstalk), actual_frame.py (the actual
sensing frame and back, eqs. 9-17), calibration.py (what a calibration is: each sensor's
fitted model and the links' inertials used), nominal.py (the calibration of sensors that
read their nominal torque already, factory-calibrated). May import core.errors and core.model.
"""
