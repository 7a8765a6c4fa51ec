"""
What a real arm needs beside the wrench: the fault monitor, zero, payload, filters.

fault_monitor.py (which gauges can be trusted, per sample), tare.py (~/zero that keeps the
model), payload.py (identification of a payload from still wrenches), still_periods.py (the
still periods they use), rest_check.py (a wrench far above its covariance at rest),
lowpass.py (the filtered output). May import core.errors, core.model, core.sensor_model and
core.estimation.
"""
