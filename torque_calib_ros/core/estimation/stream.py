"""
The wrench of a stream of joint states and gauge samples: the estimator node's pipeline.

One definition, fed by the estimator node (from DDS), by `estimate --causal` (a samples
file, row by row) and by `estimate --bag` (a recording of the node's inputs, in the order
the recorder heard them): each joint state is placed in its segment
(core/model/segments.py) and differentiated (core/model/joint_motion.py); each gauge
sample is checked for stamp order, paired with the joint state of its instant
(pairing.py), modelled (the links' loads, the payload), solved and judged by the fault
monitor. What comes out for a sample is an
Output: published, withheld by the monitor, dropped (and why), or held for the joint state
of its own instant. The same inputs give the same numbers on every path.
"""
from dataclasses import dataclass
import time

import numpy as np

from torque_calib_ros.core.errors import InputError, MessageError
from torque_calib_ros.core.estimation.pairing import JointSample, PairingBuffer
from torque_calib_ros.core.estimation.stamp_order import StampOrder
from torque_calib_ros.core.model.joint_motion import JointMotion
from torque_calib_ros.core.model.segments import IGNORED
from torque_calib_ros.core.sensor_model.dynamics_model import RangeCheck

# Dummy samples a rehearsal feeds: past the fault monitor's noise warm-up (100 samples), so
# that its residual test runs too.
REHEARSAL_SAMPLES = 160
# Joint motion below this (rad/s, rad/s^2) loads a sensor by far less than any gauge
# resolves: the model's still path then gives the same wrench at a third of the cost. The
# filters' outputs decay towards zero after a move but reach it only after many seconds.
AT_REST = 1e-9

PUBLISHED, WITHHELD, DROPPED, HELD = 'published', 'withheld', 'dropped', 'held'


@dataclass
class Output:
    """What became of one gauge sample."""

    kind: str                  # PUBLISHED, WITHHELD, DROPPED or HELD
    stamp: float               # the gauge's stamp, None without one
    arrival: float
    tag: object = None         # the caller's, handed back (the node: the header stamp)
    estimate: object = None    # the WrenchEstimate, when PUBLISHED
    fault: object = None       # the MonitorResult, when the monitor saw the sample
    error: MessageError = None   # why, when DROPPED or WITHHELD
    positions: object = None   # the paired joint positions, when the model took the sample
    readings: object = None

    @property
    def modelled(self):
        """Say whether the estimator took the sample (published or not): ~/zero may use it."""
        return self.kind in (PUBLISHED, WITHHELD)


def motion(sample):
    """-> (velocities, accelerations) of a JointSample for the estimator; None at rest."""
    v, a = sample.velocities, sample.accelerations
    if v is None or (max(map(abs, v)) < AT_REST and max(map(abs, a)) < AT_REST):
        return None, None
    return v, a


class StreamEstimate:
    """
    Joint states and gauge samples in, in arrival order; an Output per gauge sample.

    estimator: core.estimation.WrenchEstimator; monitor: its core.fault_monitor
    FaultMonitor; rule: the robot's core.segments.SegmentRule; bandwidth: of the joint
    motion's filters; pairing: a core.pairing.PairingBuffer (its max_sync_error and
    stale_timeout). fault_sync_tolerance: for gauges without a stamp, how far their
    arrival may be from their joint state's for the sample to count as of one instant.
    """

    def __init__(self, estimator, monitor, rule, bandwidth, pairing, fault_sync_tolerance):
        self.estimator = estimator
        self.monitor = monitor
        self.motion = JointMotion(bandwidth, rule)
        self.pairing = pairing
        self.stamp_order = StampOrder()
        self.fault_sync_tolerance = fault_sync_tolerance
        self.measured = self.differentiated = 0   # joint states by velocity source
        # Joint states beyond the ranges of the run the dynamics were identified on.
        self.ranges = RangeCheck(estimator.terms.dynamics, estimator.robot.joint_names)
        self._last_positions = None   # of the last sample the monitor saw

    def joint_state(self, stamp, arrival, positions, velocities=None, payload=None):
        """
        One joint state (stamp: its header's, or the arrival time without one).

        velocities: measured, per joint (NaN where this state has none), or None. A state
        whose stamp does not advance, or a driver's stale read (core/model/segments.py), is
        dropped and counted there: it is never paired with a gauge.
        -> the Output of a gauge sample that was held for it, else None.
        """
        # As reported: the identification run's ranges are of the positions it recorded.
        self.ranges.update(positions)
        motion = self.motion
        v, a = motion.update(stamp, positions, velocities)
        if motion.segments.last_role == IGNORED:
            return None
        if motion.measured:
            self.measured += 1
        else:
            self.differentiated += 1
        # The accelerations lag by one filter stage, two where a velocity is differentiated.
        self.monitor.settings.motion_delay = motion.delay * (1 if motion.measured else 2)
        held = self.pairing.add(JointSample(stamp, arrival, motion.positions, v, a,
                                            motion.segment))
        return None if held is None else self.gauge(*held, payload=payload, may_hold=False)

    @property
    def segments(self):
        """Return the Segmenter of the joint states (its counts of jumps and gaps)."""
        return self.motion.segments

    def gauge(self, readings, stamp, arrival, tag=None, payload=None, may_hold=True):
        """One gauge sample (all gauges, sensor order); stamp None when it has none."""
        held = (readings, stamp, arrival, tag)
        try:
            self.stamp_order.check(stamp, arrival)
            joint = self.pairing.pair(stamp, arrival)
        except MessageError as e:
            if may_hold and self.pairing.hold(held, stamp, e):
                return Output(HELD, stamp, arrival, tag)
            return Output(DROPPED, stamp, arrival, tag, error=e)
        if may_hold and self.pairing.hold_for_own(held, stamp, joint):
            return Output(HELD, stamp, arrival, tag)
        state, synchronous = self.pairing.joint_at(stamp, joint)
        if stamp is None:
            synchronous = abs(arrival - joint.arrival) <= self.fault_sync_tolerance
        positions = state.positions
        try:
            system = self.estimator.linear_system(positions, readings, payload, *motion(state))
        except InputError as e:
            return Output(DROPPED, stamp, arrival, tag,
                          error=MessageError('rejected by the estimator', str(e)))
        # The same pose as the last sample: only noise changes the gauges (the monitor's
        # live noise needs that when poses are held for two samples only).
        held = self._last_positions is not None and np.array_equal(positions,
                                                                   self._last_positions)
        self._last_positions = positions
        fault = self.monitor.update(arrival if stamp is None else stamp, readings, system,
                                    synchronous, state.segment, held)
        if not fault.publish:
            return Output(WITHHELD, stamp, arrival, tag, fault=fault,
                          error=MessageError('withheld by the fault monitor', fault.message),
                          positions=positions, readings=readings)
        self.stamp_order.used(stamp)
        return Output(PUBLISHED, stamp, arrival, tag, fault.estimate, fault,
                      positions=positions, readings=readings)

    def rehearse(self, monitor, samples=REHEARSAL_SAMPLES):
        """
        Feed a throwaway copy of this stream dummy samples: -> the seconds it took.

        The copy has its own fault monitor (`monitor`, made as this stream's), filters,
        pairing and stamp order, so nothing here changes; what it does is call every kernel
        of the pipeline (the joint stream's, the step's, the monitor's) once, so that they are
        compiled or loaded from the cache before the first real message. A node calls it
        before it subscribes. Joint states swaying about a pose in the joint ranges, half
        without velocities (both filter stages) and half with; gauges that agree but for the
        calibration's noise, so that the residual test runs.
        """
        start = time.perf_counter()
        motion = self.motion
        copy = StreamEstimate(self.estimator, monitor, motion.rule, motion.bandwidth,
                              PairingBuffer(self.pairing.max_sync_error,
                                            self.pairing.stale_timeout),
                              self.fault_sync_tolerance)
        # Off the middle of the ranges, which is often a singular pose (a straight arm),
        # where the monitor's residual test pauses.
        estimator = self.estimator
        lower, upper = estimator.robot.position_limits()
        pose = np.where(np.isfinite(lower) & np.isfinite(upper), lower + 0.6 * (upper - lower),
                        0.4)
        rng = np.random.default_rng(0)
        for k in range(samples):
            t = k * 1e-3
            q = pose + 1e-3 * np.sin(5.0 * t)
            copy.joint_state(t, t, q, None if k < samples // 2 else np.full(len(q), 5e-3))
            copy.gauge(self._agreeing(q, rng), t, t)
        return time.perf_counter() - start

    def _agreeing(self, positions, rng):
        """Gauge readings of no external wrench at a still pose, with the calibration's noise."""
        # The rows are affine in the readings: two systems give each usable gauge's reading.
        e = self.estimator
        z = np.zeros(len(e.sensor_names))
        zero = e.linear_system(positions, z).y
        z[e.usable] = 1.0
        scale = e.linear_system(positions, z).y - zero
        z[e.usable] = -zero / scale + rng.normal(0.0, 1.0, len(zero)) * e.gauge_noise
        return z

    def velocity_source(self):
        """Where the joint velocities came from since the last call (for diagnostics)."""
        measured, differentiated = self.measured, self.differentiated
        self.measured = self.differentiated = 0
        if not (measured or differentiated):
            return 'none', 2
        if not differentiated:
            return 'measured', 1
        if not measured:
            return 'differentiated', 2
        return f'mixed ({measured} measured, {differentiated} differentiated)', 2
