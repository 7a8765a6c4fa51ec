"""The calibrate node's inputs: joint states and gauge messages read, paired, handed on."""
from torque_calib_ros.core.errors import MessageError
from torque_calib_ros.nodes.plumbing.drops import DropCounter, InputDrops
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds


class PairedInputs:
    """
    The node's joint-state and gauge callbacks: read, pair (in core), hand on or drop.

    node: for its clock and log; joints, gauges: the JointStateReader and GaugeReader;
    paired: a core/calibration/capture.py PairedCapture, which pairs each gauge sample with
    the joint state of its instant as the estimator's stream does and averages it;
    on_paired(state, readings, stamp, arrival): called with each gauge sample taken, state
    the JointSample at its instant. What cannot be read or paired is dropped: counted in
    `drops` and warned of once per kind (nodes/plumbing/drops.py). The estimator hands its
    inputs to core/session/pipeline.py instead.
    """

    def __init__(self, node, joints, gauges, paired, on_paired):
        self.node = node
        self.joints = joints
        self.gauges = gauges
        self.paired = paired
        self.on_paired = on_paired
        self.drops = DropCounter()
        self.inputs = InputDrops(node, self.drops)

    def on_joint_state(self, msg):
        read = self.inputs.read_joint_state(self.joints, msg)
        if read is None:
            return
        held = self.paired.joint_state(*read)
        if held is not None:
            # A gauge sample that waited for the joint state of its instant.
            self.use_gauge(*held, may_hold=False)

    def on_gauges(self, msg):
        now = clock_seconds(self.node.get_clock())
        read = self.inputs.read(self.gauges, msg, now, 'gauge message')
        if read is not None:
            self.use_gauge(*read, now)

    def use_gauge(self, readings, stamp, arrival, may_hold=True):
        """Pair one gauge sample; hand it on when taken (not held, not dropped)."""
        try:
            state = self.paired.gauge(readings, stamp, arrival, may_hold)
        except MessageError as e:
            self.inputs.drop(e, arrival, 'gauge message')
            return
        if state is not None:
            self.on_paired(state, readings, stamp, arrival)
