"""
Everything that imports rclpy: the calibrate, estimator and sim nodes and their features.

One module per node (calibrate.py, estimator.py, sim.py), each a thin adapter that turns
parameters and messages into core calls and publishes the results; beside them the
features they carry (contact.py: filter, payload, ~/zero, ~/identify_payload and
~/session; calibrate_services.py: the calibrate node's services;
estimator_diagnostics.py; fault_status.py; dynamics.py; remote_load.py; their parameters)
and, in plumbing/, the plumbing. May import core/ and sim/ (the sim node); never tools/ or
harness/.
"""
