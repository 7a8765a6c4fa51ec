"""
The nodes' plumbing: messages in and out, stamps, QoS, parameters, diagnostics, running.

messages.py (JointState and gauge messages to arrays), stamps.py, qos.py, parameters.py
(declared parameters and --help), diagnostics.py, drops.py (counting dropped messages, and
warning of them once per kind), paired_inputs.py (the calibrate node's joint-state side of
pairing), robot_description.py, run.py (a node's main), package_files.py. May import core/
only; never the node modules.
"""
