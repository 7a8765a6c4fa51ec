"""
`estimate --causal` and `estimate --bag`: the estimator node's pipeline, fed offline.

The stream core (core/estimation/stream.py) with the node's default parameters, so that a recording
gives the node's wrenches.

A samples file is fed row by row (each row a joint state and the gauge sample of its
stamp); a bag of /joint_states and the gauge topic in the order the recorder heard them,
with its receive times as the arrival times. Every gauge sample gives a row: the wrench
when the node would publish it, NaN when it would withhold or drop it (counted, and the
fault monitor's findings said, on the output). The joint states of a bag beyond the ranges
of the run the dynamics were identified on are counted as the node counts them (RangeCheck);
a samples file's rows estimate counts itself, --causal or not.
"""
from dataclasses import dataclass, field

import numpy as np

from torque_calib_ros.core.estimation.pairing import PairingBuffer
from torque_calib_ros.core.estimation.stream import HELD, PUBLISHED, StreamEstimate
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.core.monitoring.fault_monitor import FaultMonitor
from torque_calib_ros.core.sensor_model.dynamics_model import RangeCheck
from torque_calib_ros.nodes.estimator import parameters as estimator_parameters
from torque_calib_ros.nodes.fault_status import monitor_settings

# The fault monitor's findings printed at most; the rest are counted.
MAX_FINDINGS = 20


def node_defaults():
    """Return the estimator node's parameter defaults, by name."""
    return {s.name: s.default for s in estimator_parameters()}


def stream_of(estimator, calibration, robot, bandwidth, exclude_faulty=True):
    """Set up a StreamEstimate as the estimator node sets up its own (default parameters)."""
    p = node_defaults()
    p['exclude_faulty'] = exclude_faulty
    monitor = FaultMonitor(estimator, calibration, monitor_settings(p))
    return StreamEstimate(estimator, monitor, SegmentRule.of(robot), bandwidth,
                          PairingBuffer(p['max_sync_error'], p['stale_timeout']),
                          p['fault_sync_tolerance'])


@dataclass
class Replay:
    """The rows of a replay: one per gauge sample, in the order they were fed."""

    stamps: list = field(default_factory=list)
    wrenches: list = field(default_factory=list)
    conditions: list = field(default_factory=list)
    stds: list = field(default_factory=list)
    counts: dict = field(default_factory=dict)    # output kind or drop reason -> count
    findings: list = field(default_factory=list)  # the fault monitor's changes, in words
    changes: int = 0
    ranges: RangeCheck = None   # joint states beyond the identification run's (the stream's)

    def add(self, result):
        if result is None or result.kind == HELD:
            return
        self.stamps.append(result.arrival if result.stamp is None else result.stamp)
        key = result.kind if result.error is None else f'{result.kind}: {result.error.kind}'
        self.counts[key] = self.counts.get(key, 0) + 1
        fault = result.fault
        if fault is not None and fault.changed:
            self.changes += 1
            if len(self.findings) < MAX_FINDINGS:
                said = '; '.join(f'{n}: {r}' for n, r in fault.suspects.items())
                self.findings.append(f'fault monitor at {self.stamps[-1]:.6f} s: '
                                     f'{fault.message}' + (f' ({said})' if said else ''))
        if result.kind != PUBLISHED:
            self.wrenches.append(np.full(6, np.nan))
            self.conditions.append(np.nan)
            self.stds.append(np.full(6, np.nan))
            return
        est = result.estimate
        self.wrenches.append(est.wrench)
        self.conditions.append(est.condition)
        self.stds.append(np.sqrt(np.clip(np.diagonal(est.covariance), 0.0, None)))

    def table(self):
        return np.column_stack([self.stamps, np.array(self.wrenches).reshape(-1, 6),
                                self.conditions, np.array(self.stds).reshape(-1, 6)])

    def lines(self):
        """Return what the output must say: how many samples were published, what was found."""
        total = sum(self.counts.values())
        published = self.counts.get(PUBLISHED, 0)
        out = [f'replayed as the estimator node: {published} of {total} gauge samples '
               'published' + ''.join(f', {n} {k}' for k, n in sorted(self.counts.items())
                                     if k != PUBLISHED)]
        out += self.findings
        if self.changes > len(self.findings):
            out.append(f'... {self.changes - len(self.findings)} more fault monitor changes')
        beyond = self.ranges.text() if self.ranges is not None else None
        return out + ([beyond] if beyond else [])


def replay_samples(stream, samples):
    """Feed a samples file row by row: a joint state and the gauge sample of its stamp."""
    replay = Replay()
    for k, t in enumerate(samples.stamp):
        v = None if samples.velocities is None else samples.velocities[k]
        replay.add(stream.joint_state(float(t), float(t), samples.positions[k], v))
        replay.add(stream.gauge(samples.readings[k], float(t), float(t)))
    return replay


def replay_messages(stream, messages):
    """Feed (kind, stamp, arrival, values, velocities) events, in arrival order."""
    replay = Replay(ranges=stream.ranges)
    for kind, stamp, arrival, values, velocities in messages:
        if kind == 'joint_state':
            replay.add(stream.joint_state(stamp, arrival, values, velocities))
        else:
            replay.add(stream.gauge(np.asarray(values, dtype=float), stamp, arrival))
    return replay
