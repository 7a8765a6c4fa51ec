"""
The estimator node's whole per-sample path: inputs in, what the node publishes out.

Joint states and gauge samples come in, in arrival order; for each gauge sample comes out
the wrench, the filtered wrench and what the fault monitor found.

One object, fed by the estimator node (from DDS), by `estimate --causal` (a samples file,
row by row) and by `estimate --bag` (a recording, in the order the recorder heard it). The
stream (core/estimation/stream.py) pairs, differentiates, models, solves and judges; the
contact features (core/contact/features.py) keep the still periods, filter the published
wrench and check it at rest. What alters the wrench besides the inputs (a zero, a payload,
a parameter) goes through `change`, which applies it and answers the SessionRecord the node
publishes; a replay hands the recorded ones to `schedule`, and each is applied by the same
code right before the first sample after its stamp. State flows one way: stream, then
contact; nothing here is written back into the estimator but by a change.
"""
from collections import deque
from dataclasses import replace

import numpy as np

from torque_calib_ros.core.contact.features import ContactFeatures
from torque_calib_ros.core.estimation.pairing import PairingBuffer
from torque_calib_ros.core.estimation.stream import Output, PUBLISHED, StreamEstimate
from torque_calib_ros.core.monitoring.fault_monitor import FaultMonitor
from torque_calib_ros.core.session.changes import SessionRecord, SessionState
from torque_calib_ros.core.session.rehearsal import REHEARSAL_SAMPLES, rehearse
from torque_calib_ros.core.session.settings import EstimatorOptions, Settings
from torque_calib_ros.core.session.step_test import StepMeter


def estimator_options(estimator):
    """Return the EstimatorOptions a WrenchEstimator was made with."""
    return EstimatorOptions(estimator.model, estimator.frame, estimator.force_only,
                            bool(estimator.loads.link_gravity), estimator.dynamics,
                            estimator.moment_about)


class Pipeline:
    """
    One estimator's session: an Output per gauge sample, SessionRecords for its changes.

    estimator: core.estimation.estimation.WrenchEstimator; calibration: what it was made
    from; rule: the robot's core.model.segments.SegmentRule; settings:
    core.session.settings.Settings; payload: core.contact.payload.Payload at start;
    calibration_sha256: of the file read.
    """

    def __init__(self, estimator, calibration, rule, settings=None, payload=None,
                 calibration_sha256=''):
        settings = settings or Settings()
        s = settings.stream
        self.estimator = estimator
        self.calibration = calibration
        self.rule = rule
        self.monitor = FaultMonitor(estimator, calibration, settings.monitor)
        self.stream = StreamEstimate(estimator, self.monitor, rule, s.bandwidth,
                                     PairingBuffer(s.max_sync_error, s.stale_timeout),
                                     s.fault_sync_tolerance, s.estimator,
                                     s.estimator_bandwidth)
        self.contact = ContactFeatures(estimator, settings.contact, s.stale_timeout)
        self.state = SessionState(calibration_sha256, estimator.robot.fingerprint,
                                  estimator_options(estimator), settings,
                                  zero_offsets=tuple(self.contact.zero.offsets.tolist()))
        self.last_time = None     # of the last gauge sample computed (stamp, else arrival)
        self.steps = StepMeter()   # the outputs' step responses, at the stream's rate
        self._due = deque()       # recorded SessionRecords not applied yet
        if payload is not None:
            self._apply(replace(self.state, payload=payload))

    @property
    def settings(self):
        """Return the Settings in force."""
        return self.state.settings

    def joint_state(self, stamp, arrival, positions, velocities=None):
        """One joint state: -> the Output of a gauge sample held for it, else None."""
        stream = self.stream
        paired = stream.joint_state(stamp, arrival, positions, velocities)
        # Unwrapped, as the stream keeps them: a continuous joint at +-pi stands still.
        self.contact.joint_state(arrival, stream.motion.positions, velocities,
                                 stream.segments.last_role)
        if paired is None or isinstance(paired, Output):   # none held, or dropped
            return paired
        return self._compute(paired)

    def gauge(self, readings, stamp, arrival, tag=None):
        """One gauge sample (all gauges, sensor order; stamp None without one): -> Output."""
        paired = self.stream.pair(readings, stamp, arrival, tag)
        return paired if isinstance(paired, Output) else self._compute(paired)

    def _compute(self, paired):
        t = paired.time
        due = self._due
        while due and (due[0].after is None or t > due[0].after):
            self._apply(due.popleft().state)
        out = self.stream.compute(paired, self.contact.payload)
        self.steps.sample(t, self.last_time)
        self.last_time = t
        if out.modelled:
            self.contact.modelled(out.arrival, out.positions, out.readings)
        if out.kind == PUBLISHED:
            out.filtered = self.contact.published(t, out.estimate)
        return out

    def change(self, reason, payload=None, zero_offsets=None, stale_timeout=None,
               filter_cutoff=None):
        """Apply a change now (the node's): -> the SessionRecord to publish."""
        state, settings = self.state, self.state.settings
        if stale_timeout is not None:
            settings = replace(settings, stream=replace(settings.stream,
                                                        stale_timeout=float(stale_timeout)))
        if filter_cutoff is not None:
            settings = replace(settings, contact=replace(settings.contact,
                                                         filter_cutoff=float(filter_cutoff)))
        state = replace(state, settings=settings,
                        payload=state.payload if payload is None else payload,
                        zero_offsets=(state.zero_offsets if zero_offsets is None
                                      else tuple(float(o) for o in zero_offsets)))
        self._apply(state)
        return self.record(reason)

    def record(self, reason):
        """Return the SessionRecord of the state in force (the node publishes it)."""
        return SessionRecord(self.last_time, reason, self.state)

    def schedule(self, record):
        """
        Apply a recorded change right before the first sample after record.after.

        Samples are computed in stamp order, so that is where the node applied it. (Across
        a new time base of the gauges' stamps, a record waits for the stamps to pass it.)
        """
        self._due.append(record)

    def _apply(self, state):
        """Make a change take effect: the one way, live or replayed."""
        old, contact = self.state, self.contact
        if state.zero_offsets != old.zero_offsets:
            contact.zero.apply(np.array(state.zero_offsets))
            contact.rest.restart()
            # What the monitor excluded, summed and learnt was judged on the old biases.
            self.monitor.rebase()
        if state.payload != old.payload:
            contact.payload = state.payload
            contact.rest.restart()
        stale_timeout = state.settings.stream.stale_timeout
        self.stream.pairing.stale_timeout = stale_timeout
        contact.filter.max_gap = stale_timeout
        contact.filter.cutoff_hz = state.settings.contact.filter_cutoff
        self.state = state

    def zero(self, now):
        """~/zero: new gauge offsets from the last still window -> (text, SessionRecord)."""
        contact = self.contact
        window = contact.zero_window(now, self.settings.stream.stale_timeout)
        record = self.change('zero', zero_offsets=contact.measure_zero(window))
        text = (f'zeroed on {window.count} samples over {window.end - window.start:.2f} s at '
                f'rest, payload {contact.payload.mass:g} kg modelled; offsets from the '
                f'calibration [gauge units]: {contact.zero.text()}; fault monitor re-based')
        return text, record

    def identify_payload(self, now):
        """~/identify_payload: -> the PayloadFit of the recent still periods, or Refusal."""
        return self.contact.identify(now, self.settings.stream.stale_timeout)

    def step_response(self, interval=None):
        """Each output's response to a contact step: StepMeter.response (step_test.py)."""
        return self.steps.response(self, interval)

    def rehearse(self, samples=REHEARSAL_SAMPLES):
        """Feed a throwaway copy dummy samples (core/session/rehearsal.py): -> seconds."""
        return rehearse(self, Pipeline(self.estimator, self.calibration, self.rule,
                                       self.settings), samples)
