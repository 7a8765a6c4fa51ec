"""
What a user runs from a shell: the offline command line, the demo, and process orchestration.

cli.py (`fit`, `estimate`, `simulate`), demo.py (sim, calibrate and estimators over DDS,
with an accuracy table) and orchestrate.py (starting node processes on a private ROS
domain, bounded waits; used by the demo and the DDS tests). May import every other layer.
"""
