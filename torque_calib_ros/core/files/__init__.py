"""
Every file format, written atomically (atomic.py), read back with one-line errors.

calibration_file.py (the calibration YAML), link_inertia_file.py and dynamics_file.py (its
links' and its identified dynamics' parts), samples.py (samples CSV and the wrench table),
journal.py (the calibrate node's journal), digest.py (a file's SHA-256, how an input
read is named). Formats only: the workflows that write them (the
report, planned poses, a run's identification) live with their method. May import
core.errors, model, sensor_model and estimation.
"""
