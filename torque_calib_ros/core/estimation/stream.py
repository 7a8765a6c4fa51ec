"""
The wrench of a stream of joint states and gauge samples: pairing, motion, model, monitor.

The estimator node's per-sample path up to the raw wrench; core/session/pipeline.py feeds
it (for the node, `estimate --causal` and `estimate --bag` alike) and adds what a user
changes on the fly. Each joint state is placed in its segment (core/model/segments.py) and
differentiated (core/model/joint_motion.py); each gauge sample is checked for stamp order
and paired with the joint state of its instant (pairing.py): `pair` answers a Paired
sample, or an Output when it is held for the joint state of its own instant or dropped.
`compute` models a Paired sample (the links' loads, the payload), solves it and has the
fault monitor judge it: an Output published, withheld or dropped (and why). The same inputs
give the same numbers on every path.
"""
from dataclasses import dataclass, replace

import numpy as np

from torque_calib_ros.core.errors import InputError, MessageError
from torque_calib_ros.core.estimation.momentum import (DEFAULT_ESTIMATOR_BANDWIDTH,
                                                       INVERSE_DYNAMICS, momentum_terms,
                                                       MomentumFilter)
from torque_calib_ros.core.estimation.pairing import JointSample, pair_gauge
from torque_calib_ros.core.estimation.stamp_order import StampOrder
from torque_calib_ros.core.model.joint_motion import JointMotion
from torque_calib_ros.core.model.segments import IGNORED
from torque_calib_ros.core.sensor_model.dynamics_model import RangeCheck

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
    filtered: object = None    # the low-pass filtered wrench, when PUBLISHED (the pipeline's)

    @property
    def modelled(self):
        """Say whether the estimator took the sample (published or not): ~/zero may use it."""
        return self.kind in (PUBLISHED, WITHHELD)


@dataclass
class Paired:
    """A gauge sample paired with the joint state of its instant, not yet modelled."""

    readings: object
    stamp: float               # the gauge's, None without one
    arrival: float
    tag: object
    state: JointSample         # the joint state at the gauge's stamp (interpolated)
    synchronous: bool          # the joint state is of the gauge's own instant

    @property
    def time(self):
        """Return the sample's time: its stamp, or its arrival without one."""
        return self.arrival if self.stamp is None else self.stamp


def motion(sample):
    """-> (velocities, accelerations) of a JointSample for the estimator; None at rest."""
    v, a = sample.velocities, sample.accelerations
    if v is None or (max(map(abs, v)) < AT_REST and max(map(abs, a)) < AT_REST):
        return None, None
    return v, a


class StreamEstimate:
    """
    Joint states and gauge samples in, in arrival order; a Paired sample, then an Output.

    estimator: core.estimation.estimation.WrenchEstimator; monitor: its
    core.monitoring.fault_monitor.FaultMonitor; rule: the robot's
    core.model.segments.SegmentRule; bandwidth: of the joint motion's filters; pairing: a
    core.estimation.pairing.PairingBuffer (its max_sync_error and stale_timeout).
    fault_sync_tolerance: for gauges without a stamp, how far their arrival may be from
    their joint state's for the sample to count as of one instant. kind and kind_bandwidth:
    the causal estimator of a moving arm and its bandwidth (core/estimation/momentum.py).
    """

    def __init__(self, estimator, monitor, rule, bandwidth, pairing, fault_sync_tolerance,
                 kind=INVERSE_DYNAMICS, kind_bandwidth=DEFAULT_ESTIMATOR_BANDWIDTH):
        self.estimator = estimator
        # The momentum forms' filters of the rows (None: inverse dynamics, unfiltered).
        self.momentum = (None if kind == INVERSE_DYNAMICS
                         else MomentumFilter(kind, kind_bandwidth))
        self._momentum_at = None   # (segment, time) of the last sample filtered
        self.monitor = monitor
        self.motion = JointMotion(bandwidth, rule)
        self.pairing = pairing
        self.stamp_order = StampOrder()
        self.fault_sync_tolerance = fault_sync_tolerance
        self.measured = self.differentiated = 0   # joint states by velocity source
        # Joint states beyond the ranges of the run the dynamics were identified on.
        self.ranges = RangeCheck(estimator.terms.dynamics, estimator.robot.joint_names)
        self._last_positions = None   # of the last sample the monitor saw
        # The accelerations' delay behind the joint states [s]: the monitor's lag allowance.
        self.motion_delay = 0.0

    def joint_state(self, stamp, arrival, positions, velocities=None):
        """
        One joint state (stamp: its header's, or the arrival time without one).

        velocities: measured, per joint (NaN where this state has none), or None. A state
        whose stamp does not advance, or a driver's stale read (core/model/segments.py), is
        dropped and counted there: it is never paired with a gauge.
        -> the Paired gauge sample that was held for it, else None.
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
        self.motion_delay = motion.delay * (1 if motion.measured else 2)
        held = self.pairing.add(JointSample(stamp, arrival, motion.positions, v, a,
                                            motion.segment))
        return None if held is None else self.pair(*held, may_hold=False)

    @property
    def segments(self):
        """Return the Segmenter of the joint states (its counts of jumps and gaps)."""
        return self.motion.segments

    def pair(self, readings, stamp, arrival, tag=None, may_hold=True):
        """
        One gauge sample (all gauges, sensor order); stamp None when it has none.

        -> Paired, or an Output when it is held (for the joint state of its own instant)
        or dropped.
        """
        held = (readings, stamp, arrival, tag)
        try:
            paired = pair_gauge(self.pairing, self.stamp_order, held, stamp, arrival, may_hold,
                                self.fault_sync_tolerance)
        except MessageError as e:
            return Output(DROPPED, stamp, arrival, tag, error=e)
        if paired is None:
            return Output(HELD, stamp, arrival, tag)
        return Paired(readings, stamp, arrival, tag, *paired)

    def compute(self, paired, payload=None):
        """Model, solve and judge one Paired sample: -> its Output."""
        readings, stamp, arrival, tag = paired.readings, paired.stamp, paired.arrival, paired.tag
        state = paired.state
        positions = state.positions
        try:
            # The fault monitor judges the sample as measured, whatever the estimator: its
            # noise, residual and jump checks are of the gauges' own readings.
            joints = motion(state)
            system = self.estimator.linear_system(positions, readings, payload, *joints)
            filtered = (None if self.momentum is None
                        else self._filtered(paired, system, joints, payload))
        except InputError as e:
            return Output(DROPPED, stamp, arrival, tag,
                          error=MessageError('rejected by the estimator', str(e)))
        # The same pose as the last sample: only noise changes the gauges (the monitor's
        # live noise needs that when poses are held for two samples only).
        held = self._last_positions is not None and np.array_equal(positions,
                                                                   self._last_positions)
        self._last_positions = positions
        fault = self.monitor.update(paired.time, readings, system, paired.synchronous,
                                    state.segment, held, self.motion_delay)
        if not fault.publish:
            return Output(WITHHELD, stamp, arrival, tag, fault=fault,
                          error=MessageError('withheld by the fault monitor', fault.message),
                          positions=positions, readings=readings)
        self.stamp_order.used(stamp)
        # A momentum form publishes its filtered rows, solved on the rows the monitor kept.
        estimate = (fault.estimate if filtered is None
                    else self.estimator.solve(filtered, fault.estimate.active))
        return Output(PUBLISHED, stamp, arrival, tag, estimate, fault,
                      positions=positions, readings=readings)

    def _filtered(self, paired, system, joints, payload):
        """
        Return a momentum form's LinearSystem of one sample: its rows H[y] (momentum.py).

        system: the sample's (inverse dynamics) at its joint motion `joints` (velocities,
        accelerations). The filters start over with each segment of the joint stream and
        after a gap in the samples longer than the inputs' staleness.
        """
        state, t = paired.state, paired.time
        rest, p = momentum_terms(self.estimator, system, state.positions, *joints, payload)
        last = self._momentum_at
        if (last is None or last[0] != state.segment
                or t - last[1] > self.pairing.stale_timeout):
            self.momentum.restart()
        self._momentum_at = (state.segment, t)
        return replace(system, y=self.momentum.step(t, rest, p))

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
