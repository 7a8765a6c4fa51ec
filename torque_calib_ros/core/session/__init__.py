"""
The estimator node's whole per-sample path, and what changed during a session.

pipeline.py (joint states and gauge samples in; the wrench, the filtered wrench and the
contact features out), changes.py (each change that alters the published wrench, as the
node publishes it and a replay applies it). May import every other room.
"""
