"""
What a user runs from a shell: the offline command line, the demo, and their plumbing.

cli.py (the dispatcher of `fit`, `estimate`, `nominal`, `simulate`, `plan`, `identify`,
`report`, each a module of commands/), arguments.py (their argument types), replay.py
(`estimate --causal` and `--bag`: the node's pipeline offline), bag.py (reading bags),
validation.py (the true_* columns and errors by phase) and demo/ (sim, calibrate and
estimators over DDS, with an accuracy table; its processes.py starts node processes on a
private ROS domain with bounded waits, for the harnesses and the DDS tests too). May
import core/, sim/ and nodes/; never harness/.
"""

# Exit code of a bad input (an argument, a file, a missing dependency): one line on stderr.
EXIT_INPUT = 2
