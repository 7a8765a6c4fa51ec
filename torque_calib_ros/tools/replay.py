"""
`estimate --causal` and `estimate --bag`: the estimator node's pipeline, fed offline.

The one pipeline (core/session/pipeline.py) with the node's default settings, or, for a bag
of a session, with the settings and every change the node recorded on its ~/session topic
(a zero, a payload, a parameter), each applied before the first sample after its stamp: a
recording gives the node's /ee_wrench and /ee_wrench_filtered.

A samples file is fed row by row (each row a joint state and the gauge sample of its
stamp); a bag of /joint_states and the gauge topic in the order the recorder heard them,
with its receive times as the arrival times. Every gauge sample gives a row: the wrench
when the node would publish it, NaN when it would withhold or drop it (counted, and the
fault monitor's findings said, on the output). The joint states of a bag beyond the ranges
of the run the dynamics were identified on are counted as the node counts them (RangeCheck);
a samples file's rows estimate counts itself, --causal or not.
"""
from dataclasses import dataclass, field, replace

import numpy as np

from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.estimation.stream import HELD, PUBLISHED
from torque_calib_ros.core.files.digest import file_sha256
from torque_calib_ros.core.model.segments import SegmentRule
from torque_calib_ros.core.sensor_model.dynamics_model import RangeCheck
from torque_calib_ros.core.session.pipeline import Pipeline
from torque_calib_ros.core.session.settings import Settings

# The fault monitor's findings printed at most; the rest are counted.
MAX_FINDINGS = 20


def pipeline_of(estimator, calibration, robot, bandwidth, exclude_faulty=True, settings=None):
    """Set up the Pipeline as the estimator node sets up its own (default settings)."""
    settings = settings or Settings()
    settings = replace(settings, stream=replace(settings.stream, bandwidth=bandwidth),
                       monitor=replace(settings.monitor, exclude_faulty=exclude_faulty))
    return Pipeline(estimator, calibration, SegmentRule.of(robot), settings)


def session_pipeline(robot, calibration, calibration_path, records, exclude_faulty, max_condition):
    """
    Set up the Pipeline of a recorded session as the node was: -> (pipeline, notes).

    records: the session's SessionRecords (core/session/changes.py); the first holds the
    estimator's options and the settings the node started with. A calibration file other
    than the session's, or a URDF of another robot, is said in the notes (the replay then
    cannot give the node's wrenches).
    """
    start = records[0].state
    options = start.options
    estimator = WrenchEstimator(robot, calibration, model=options.model, frame=options.frame,
                                force_only=options.force_only,
                                link_gravity=options.link_gravity,
                                max_condition=max_condition,
                                moment_about=options.moment_about, dynamics=options.dynamics)
    settings = replace(start.settings, monitor=replace(start.settings.monitor,
                                                       exclude_faulty=exclude_faulty))
    pipeline = Pipeline(estimator, calibration, SegmentRule.of(robot), settings)
    changes = [r.reason for r in records[1:]]
    notes = [f"session: replayed with the node's recorded settings ({options.model} model, "
             f'{options.frame} frame, dynamics {options.dynamics}, causal filters at '
             f'{settings.stream.bandwidth:g} Hz) and its {len(changes)} changes'
             + (': ' + '; '.join(changes) if changes else '')]
    if start.calibration_sha256 and start.calibration_sha256 != file_sha256(calibration_path):
        notes.append(f'warning: {calibration_path} is not the calibration file the node ran '
                     "on (its sha256 differs): the wrenches will not be the node's")
    if start.robot_fingerprint and start.robot_fingerprint != robot.fingerprint:
        notes.append('warning: the URDF is not the one the node ran on (its fingerprint '
                     "differs): the wrenches will not be the node's")
    return pipeline, notes


@dataclass
class Replay:
    """The rows of a replay: one per gauge sample, in the order they were fed."""

    stamps: list = field(default_factory=list)
    wrenches: list = field(default_factory=list)
    conditions: list = field(default_factory=list)
    stds: list = field(default_factory=list)
    filtered: list = field(default_factory=list)   # ee_wrench_filtered, NaN when none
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
            self.filtered.append(np.full(6, np.nan))
            return
        est = result.estimate
        self.wrenches.append(est.wrench)
        self.conditions.append(est.condition)
        self.stds.append(np.sqrt(np.clip(np.diagonal(est.covariance), 0.0, None)))
        self.filtered.append(result.filtered)

    def table(self, filtered=False):
        """Rows: stamp, wrench, condition, stds; and the filtered wrench when asked."""
        columns = [self.stamps, np.array(self.wrenches).reshape(-1, 6), self.conditions,
                   np.array(self.stds).reshape(-1, 6)]
        if filtered:
            columns.append(np.array(self.filtered).reshape(-1, 6))
        return np.column_stack(columns)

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


def replay_messages(pipeline, messages, records=()):
    """
    Feed (kind, stamp, arrival, values, velocities) events, in arrival order.

    records: the SessionRecords of the session, in the order the node made them: each is
    applied right before the first gauge sample after its stamp, as the node applied it.
    """
    for record in records:
        pipeline.schedule(record)
    replay = Replay(ranges=pipeline.stream.ranges)
    for kind, stamp, arrival, values, velocities in messages:
        if kind == 'joint_state':
            replay.add(pipeline.joint_state(stamp, arrival, values, velocities))
        else:
            replay.add(pipeline.gauge(np.asarray(values, dtype=float), stamp, arrival))
    return replay
