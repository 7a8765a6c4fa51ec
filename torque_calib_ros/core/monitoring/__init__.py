"""
Which gauges can be trusted, per sample: the fault monitor.

fault_monitor.py composed of sensor_checks.py (range, stuck, jump), live_noise.py (the
gauges' live noise and the tests' weights), residual_test.py (the windowed chi-square test
of hypotheses over every sensor), isolation.py (which consistent set explains it),
exclusion.py (which sensors are in the solve) and monitor_result.py. May import
core.errors, core.model, core.sensor_model and core.estimation.
"""
