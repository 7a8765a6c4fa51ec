"""
The nodes' plumbing: messages in and out, stamps, QoS, parameters, diagnostics, running.

messages.py (the gauge message types; the conversion to arrays is
core/estimation/inputs.py's), stamps.py, qos.py, parameters.py (declared parameters and
--help), diagnostics.py, drops.py (reading inputs: dropped messages counted, warned of once
per kind), paired_inputs.py (the calibrate node's inputs, paired by core), robot_description.py,
run.py (a node's main), package_files.py. May import core/
only; never the node modules.
"""
