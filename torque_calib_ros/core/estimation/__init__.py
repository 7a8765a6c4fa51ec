"""
The external wrench from the gauges: J' (eqs. 19-22) and the weighted solve (eq. 23).

estimation.py (WrenchEstimator, one sample), estimation_many.py (the same over a
recording), small_linalg.py (the small solves), stream.py (the estimator node's pipeline,
fed by the node and the offline commands) with pairing.py and stamp_order.py. May import
core.errors, core.model and core.sensor_model.
"""
