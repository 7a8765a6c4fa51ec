"""
The demo: sim -> calibrate -> estimators over DDS on this machine, and its accuracy table.

command.py (`demo`: its options and main; __main__.py runs it), settings.py (what runs and
for how long), runner.py (Demo: the node processes, the routines, the ~/compute call),
recorder.py (what it hears during validation), figures.py (the errors by phase: the nodes'
and the recording replayed offline through tools/replay.py, as estimate --bag), logs.py
(what it reads in the nodes' logs), tables.py (the table it prints), processes.py (the
node processes and a session to talk to them, which the DDS tests use too). May import core/,
sim/, nodes/ (the sim node's topics) and tools/; never harness/.
"""
