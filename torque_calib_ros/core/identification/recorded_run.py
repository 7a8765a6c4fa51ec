"""
A samples file (or a bag's pairs) of the arm moving -> the Run that identification takes.

Its joint motion is what estimate takes of the same file (core/model/file_motion.py: the
v: and a: columns, or the positions differentiated within segments, zero phase), so the
identified model is judged on the accelerations the estimate will use. A file of still or
independent poses is refused: there is no motion to identify from.
"""
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.identification.model_terms import Run
from torque_calib_ros.core.model.file_motion import (joint_motion_of, motion_source, POSES,
                                                     STATIC)
from torque_calib_ros.core.model.segments import SegmentRule


def run_of(samples, robot, bandwidth, source):
    """Return (Run, FileMotion) of Samples `samples` read from `source` (for messages)."""
    motion = joint_motion_of(samples, 'full', bandwidth, SegmentRule.of(robot))
    if motion_source(samples, 'full', True, motion.segmentation) in (STATIC, POSES) \
            or motion.accelerations is None:
        raise InputError(f'{source}: not a run of the arm moving (independent poses or no '
                         'joint motion): identify needs a recording of it moving')
    return Run(samples.positions, motion.velocities, motion.accelerations,
               samples.readings), motion
