"""
What a real arm needs beside the wrench: the fault monitor, zero, payload, filters.

fault_monitor.py (which gauges can be trusted, per sample) composed of sensor_checks.py
(range, stuck, jump), live_noise.py (the gauges' live noise and the tests' weights),
residual_test.py (the windowed chi-square test of hypotheses over every sensor),
isolation.py (which consistent set explains it), exclusion.py (which sensors are in the
solve) and monitor_result.py; tare.py (~/zero that keeps the model),
payload.py (identification of a payload from still wrenches), still_periods.py (the still
periods they use), rest_check.py (a wrench far above its covariance at rest), lowpass.py
(the filtered output). May import core.errors, core.model, core.sensor_model and
core.estimation.
"""
