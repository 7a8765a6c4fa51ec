"""
Identification of the arm's dynamics from motion: what the URDF gets wrong, from a run.

dynamics_fit.py (each moving body's 10 inertial parameters, physically consistent through
their log-Cholesky form, with the sensors' offsets and the joints' friction, from the URDF
as a prior), regressor.py (the gauges' readings linear in those parameters), model_terms.py
(which terms, chosen by held-out error), excitation_check.py (whether a run excites them:
refused before any fit), held_out.py (the report set, and whether it repeats the training
data), recorded_run.py (a samples file as a run), run_recording.py (a run of the arm
moving, recorded by the calibrate node, and its identification), excitation.py (a Fourier-
series trajectory to play on the arm). May import core.errors, core.files, model,
sensor_model, estimation (the held-out phantom force), monitoring and calibration.
"""
