"""
Static calibration samples from streams: detect still periods, average the gauges.

The calibrate node and `fit --bag` feed PairedCapture with joint states and gauge samples,
which pairs each gauge with the joint state of its instant as the estimator's stream does,
and poll its AutoCapture: one averaged sample per still period (core/model/stillness.py
StillAverage). No ROS here: times are plain seconds.
"""
from torque_calib_ros.core.estimation.pairing import JointSample, pair_gauge
from torque_calib_ros.core.estimation.stamp_order import StampOrder
from torque_calib_ros.core.model.segments import IGNORED, Segmenter, SegmentRule
from torque_calib_ros.core.model.stillness import StillAverage, StillDetector

# The calibrate node's defaults of its still_time and average_window (fit --bag's too):
STILL_TIME = 0.5       # s: joints still this long make a still period
AVERAGE_WINDOW = 0.3   # s: the gauges are averaged over its last this long


class AutoCapture:
    """
    One averaged sample per still period, once the joints have been still long enough.

    The samples are core/model/stillness.py StillMean: the window's mean stamp, positions
    and readings, its sample count, the largest joint speed in it, the readings' noise.

    A still period ends at a split of the joint stream (core/model/segments.py): a rig that holds
    a pose and then reports the next one gives one sample per pose, zero velocities or not.
    """

    def __init__(self, still_velocity, still_time, average_window, rule=None):
        self.still = StillDetector(still_velocity)
        self.segments = None if rule is None else Segmenter(rule)
        self.window = StillAverage(average_window)
        self.still_time = still_time
        self._captured_since = None   # still_since of the period already sampled

    def follow(self, rule):
        """Split the joint stream by this robot's SegmentRule from now on (the robot is known)."""
        self.segments = Segmenter(rule)

    def joint_state(self, t, stamp, positions, velocities=None):
        """
        One joint state, arrived at t (the clock of poll) with its header stamp.

        -> its role in its segment (core/model/segments.py: IGNORED when it is dropped).
        """
        if self.segments is None:
            self.segments = Segmenter(SegmentRule.default(len(positions)))
        role = self.segments.update(stamp, positions, velocities)
        # A continuous joint's still pose at +-pi reads either sign: unwrapped, it averages.
        self.still.update(t, self.segments.unwrapped, velocities, role)
        return role

    def gauge(self, t, stamp, positions, readings):
        """One gauge sample with the joint positions paired with it."""
        if self.segments is not None:
            positions = self.segments.unwrap(positions)
        self.window.add(t, positions, readings, stamp, self.still.speed)

    def load_changed(self, t):
        """
        Start the window over and wait for the arm to move: a sample must not mix two loads.

        The still period the change fell in counts as sampled, so an operator who sets
        load_mass and load_com one after the other gets no sample in between; the next one
        comes from the next pose (or from ~/capture).
        """
        self.still.restart(t)
        self.window.clear()
        self._captured_since = self.still.still_since

    def poll(self, now):
        """Return the sample of the current still period when it is due, else None."""
        since = self.still.still_since
        if since is None or since == self._captured_since:
            return None
        if now - since < self.still_time:
            return None
        sample = self.window.recent(now, since=since)
        if sample is not None:
            self._captured_since = since
        return sample

    def capture_now(self, now):
        """
        Return the operator's sample: the last window, still or not (None if no data).

        It counts as this still period's sample, so auto capture does not take the same
        pose twice.
        """
        sample = self.window.recent(now)
        if sample is not None and self.still.still_since is not None:
            self._captured_since = self.still.still_since
        return sample


class PairedCapture:
    """
    AutoCapture fed as the calibrate node feeds it, each gauge paired as the estimator's is.

    Joint states go to the capture's still detection and, unless their segment drops them,
    to `pairing` (a core/estimation/pairing.py PairingBuffer: unwrapped, with their measured
    velocities and segment); each gauge sample is paired with the joint state of its instant
    (pair_gauge: stamp order, nearest, held for its own, interpolated) and averaged with it.
    The node and `fit --bag` both take their samples through here.
    """

    def __init__(self, capture, pairing):
        self.capture = capture
        self.pairing = pairing
        self.stamp_order = StampOrder()

    def joint_state(self, t, stamp, positions, velocities=None):
        """One joint state arrived at t: -> the gauge item held for it (for gauge()), or None."""
        if self.capture.joint_state(t, stamp, positions, velocities) == IGNORED:
            return None
        segments = self.capture.segments
        return self.pairing.add(JointSample(stamp, t, segments.unwrapped, velocities,
                                            segment=segments.segment))

    def gauge(self, readings, stamp, arrival, may_hold=True):
        """
        One gauge sample (stamp None when it has none) that arrived at `arrival`.

        -> the JointSample at its instant, once averaged; None while it is held for the
        joint state of its instant (joint_state() hands it back). MessageError: dropped.
        """
        paired = pair_gauge(self.pairing, self.stamp_order, (readings, stamp, arrival), stamp,
                            arrival, may_hold)
        if paired is None:
            return None
        state = paired[0]
        self.capture.gauge(arrival, arrival if stamp is None else stamp, state.positions,
                           readings)
        self.stamp_order.used(stamp)
        return state
