"""
The harnesses that measure the package: real-arm figures, fault drills, feeds, listeners.

real_arm.py (the deployment figures over DDS), fault_drill.py (faults injected into a
recorded stream), arm_feed.py (a simulated arm played into the estimator), wrench_listener.py
(a subscriber in its own process). Called by scripts/ and the tests, never by a user command.
May import every other layer.
"""
