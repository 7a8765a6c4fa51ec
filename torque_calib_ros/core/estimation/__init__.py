"""
The external wrench from the gauges: J' (eqs. 19-22) and the weighted solve (eq. 23).

estimation.py (WrenchEstimator: one sample, the reference; estimate_many its fast form over
a recording, in estimation_many.py), sensor_rows.py (each model's row, bias and noise per
sensor), weighted_solve.py (eq. 23 with weights, damped near singularity), solution_frame.py
(the solution in the frame asked for), sample_checks.py (one check of the inputs, for one
sample or N), stream.py (the estimator node's pipeline, fed by the node and the offline
commands) with pairing.py and stamp_order.py. May import core.errors, core.model and
core.sensor_model.
"""
