"""The estimator node's /diagnostics: its periodic report, and sensor faults said at once."""
from diagnostic_msgs.msg import DiagnosticArray

from torque_calib_ros.nodes.dynamics import dynamics_status
from torque_calib_ros.nodes.fault_status import fault_status
from torque_calib_ros.nodes.plumbing.diagnostics import (diagnostic_array, DIAGNOSTICS_QOS_DEPTH,
                                                         DIAGNOSTICS_TOPIC)
from torque_calib_ros.nodes.plumbing.qos import create_publisher
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds

FAULT_LOG_PERIOD = 1.0     # s between fault warnings in the log


class EstimatorDiagnostics:
    """
    The external wrench, zero and payload, and sensor fault statuses of one estimator node.

    node: the EstimatorNode (its parameters `p`, `calibration`, `drops`, `health`, `contact`
    and, once its robot model is in, `pipeline`). `fault_seen` takes each fault monitor
    report; `publish` runs on the node's diagnostics timer.
    """

    def __init__(self, node):
        self.node = node
        self.fault = None
        self._fault_logged = -float('inf')
        self._beyond_logged = 0   # joint states beyond the identification run's, when said
        self.pub = create_publisher(node, DiagnosticArray, DIAGNOSTICS_TOPIC,
                                    DIAGNOSTICS_QOS_DEPTH)

    def fault_seen(self, fault, now):
        """Keep the fault monitor's latest report; say at once what changed or is suspect."""
        self.fault = fault
        if fault.changed or fault.suspects:
            self._report_fault(now)

    def _name(self, what):
        return f'{self.node.get_fully_qualified_name()}: {what}'

    def _warn_beyond_ranges(self, stream):
        """Log, when more joint states went beyond the identification run's ranges."""
        ranges = stream.ranges
        if ranges.beyond > self._beyond_logged:
            self._beyond_logged = ranges.beyond
            self.node.get_logger().warning(ranges.text())

    def _fault_status(self):
        pipeline = self.node.pipeline
        return fault_status(self._name('sensor faults'),
                            self.node.calibration.robot_fingerprint[:12], self.fault,
                            None if pipeline is None else pipeline.monitor)

    def _report_fault(self, now):
        """Say it at once: a diagnostics message of its own, and the log (throttled)."""
        if self.fault.changed:
            self.pub.publish(diagnostic_array([self._fault_status()], now))
        # Throttled here: rclpy's throttle_duration_sec inspects the caller's source file on
        # every call, about a tenth of a millisecond per suspect sample.
        if self.fault.suspects and now - self._fault_logged >= FAULT_LOG_PERIOD:
            self._fault_logged = now
            reasons = '; '.join(f'{n}: {r}' for n, r in self.fault.suspects.items())
            self.node.get_logger().warning(f'{self.fault.message} ({reasons})')

    def publish(self):
        """Publish the periodic report: the wrench's health, zero and payload, sensor faults."""
        node = self.node
        now = clock_seconds(node.get_clock())
        pipeline = node.pipeline
        stream = None if pipeline is None else pipeline.stream
        latest = None if stream is None else stream.pairing.latest
        p = node.p
        dynamics = dynamics_status(p['dynamics'] if pipeline is None else
                                   pipeline.estimator.dynamics, pipeline, p)
        status = node.health.status(
            now, self._name('external wrench'), node.calibration.robot_fingerprint[:12],
            pipeline is not None, None if latest is None else now - latest.arrival,
            p['stale_timeout'], node.drops, dynamics)
        if stream is not None:
            self._warn_beyond_ranges(stream)
        contact = node.contact.status(now, self._name('zero and payload'))
        self.pub.publish(diagnostic_array([status, contact, self._fault_status()], now))
