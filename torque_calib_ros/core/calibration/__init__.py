"""
The calibration (the paper's Fig. 7): from static samples under a known weight to a model.

fit.py (the whole fit), bilinear.py and link_inertia.py (the sensors with the links' masses
and CoMs), outliers.py, identifiability.py, goodness_of_fit.py (is the model right, and if
not why), pose_planning.py (which poses to visit) and poses_file.py (as `plan` writes
them), capture.py (static samples from streams), progress.py (the calibrate node's running
account), report.py (the report PNG). May import core.errors, files, model, sensor_model,
estimation (the held-out error) and monitoring.
"""
