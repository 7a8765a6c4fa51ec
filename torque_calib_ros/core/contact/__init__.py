"""
What a user changes on a running arm, beside the fault monitor: zero, payload, filter, rest.

tare.py (~/zero that keeps the model), payload.py (a payload from still wrenches),
still_periods.py (the still periods they average), rest_check.py (a wrench far above its
covariance at rest), lowpass.py (the filtered output). May import core.errors, core.model
and core.sensor_model; the estimator and the monitor they act on are handed to them.
"""
