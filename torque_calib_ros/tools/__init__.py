"""
What a user runs from a shell: the offline command line, the demo, and their plumbing.

cli.py (`fit`, `estimate`, `simulate`, `plan`, `report`), replay.py (`estimate --causal`
and `--bag`: the node's pipeline offline), bag.py and fit_bag.py (reading bags), demo.py
(sim, calibrate and estimators over DDS, with an accuracy table) and orchestrate.py
(starting node processes on a private ROS domain, bounded waits; used by the demo, the
harnesses and the DDS tests). May import core/, sim/ and nodes/; never harness/.
"""

# Exit code of a bad input (an argument, a file, a missing dependency): one line on stderr.
EXIT_INPUT = 2
