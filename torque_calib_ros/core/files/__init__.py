"""
Every file format, written atomically (atomic.py), read back with one-line errors.

calibration_file.py (the calibration YAML), link_inertia_file.py and dynamics_file.py (its
links' and its identified dynamics' parts), samples.py (samples CSV and the wrench table),
journal.py (the calibrate node's journal), run_recording.py (a run of the arm moving, and
its identification), poses_file.py (planned poses), report.py (the report PNG). May import
every other room.
"""
