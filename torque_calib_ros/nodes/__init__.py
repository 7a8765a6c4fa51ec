"""
Everything that imports rclpy: the calibrate, estimator and sim nodes and their plumbing.

One module per node (calibrate.py, estimator.py, sim.py), each a thin adapter that turns
parameters and messages into core calls and publishes the results; beside them small
modules named for what they hold: message readers, pairing, drop counting, parameters and
--help, the robot description source, diagnostics, running a node. May import core/ and
sim/ (the sim node); never tools/.
"""
