"""
The robot: kinematics and loads from the URDF (Pinocchio), the sensor layout, joint motion.

robot.py (LoadModel: each sensor's load, eqs. 3-6 with the links' own weight and dynamics),
kinematics_many.py (the same over whole recordings), layout.py (the sensor layout YAML),
sensor_frames.py (a joint sensor's nominal frame from its joint's axis),
segments.py (where a joint stream is one motion: gaps and jumps), joint_motion.py (velocities
and accelerations by filters), stillness.py (is the arm still), file_motion.py (what a
samples file says of the motion). May import core.errors only.
"""
