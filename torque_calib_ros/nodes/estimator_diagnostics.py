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
    The external wrench, zero and payload, and sensor fault statuses of the estimator node.

    The node sets `p` (its parameters), `calibration`, `pairing`, `drops`, `health`
    (EstimatorHealth) and `contact` (ContactOutput), and from its robot model on `estimator`,
    `monitor` and `stream` (None before); it calls `_create_diagnostics` once, then
    `_fault_seen` with each fault monitor report and `_publish_diagnostics` periodically.
    """

    def _create_diagnostics(self):
        self.fault = None
        self._fault_logged = -float('inf')
        self._beyond_logged = 0   # joint states beyond the identification run's, when said
        self.pub_diagnostics = create_publisher(self, DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                DIAGNOSTICS_QOS_DEPTH)

    def _fault_seen(self, fault, now):
        """Keep the fault monitor's latest report; say at once what changed or is suspect."""
        self.fault = fault
        if fault.changed or fault.suspects:
            self._report_fault(now)

    def _warn_beyond_ranges(self):
        """Log, when more joint states went beyond the identification run's ranges."""
        ranges = None if self.stream is None else self.stream.ranges
        if ranges is not None and ranges.beyond > self._beyond_logged:
            self._beyond_logged = ranges.beyond
            self.get_logger().warning(ranges.text())

    def _dynamics_status(self):
        return dynamics_status(self.p['dynamics'] if self.estimator is None else
                               self.estimator.dynamics, self.stream,
                               self.p['differentiation_bandwidth'])

    def _fault_status(self):
        return fault_status(f'{self.get_fully_qualified_name()}: sensor faults',
                            self.calibration.robot_fingerprint[:12], self.fault, self.monitor)

    def _report_fault(self, now):
        """Say it at once: a diagnostics message of its own, and the log (throttled)."""
        if self.fault.changed:
            self.pub_diagnostics.publish(diagnostic_array([self._fault_status()], now))
        # Throttled here: rclpy's throttle_duration_sec inspects the caller's source file on
        # every call, about a tenth of a millisecond per suspect sample.
        if self.fault.suspects and now - self._fault_logged >= FAULT_LOG_PERIOD:
            self._fault_logged = now
            reasons = '; '.join(f'{n}: {r}' for n, r in self.fault.suspects.items())
            self.get_logger().warning(f'{self.fault.message} ({reasons})')

    def _publish_diagnostics(self):
        now = clock_seconds(self.get_clock())
        latest = self.pairing.latest
        status = self.health.status(
            now, f'{self.get_fully_qualified_name()}: external wrench',
            self.calibration.robot_fingerprint[:12], self.estimator is not None,
            None if latest is None else now - latest.arrival, self.pairing.stale_timeout,
            self.drops, self._dynamics_status())
        self._warn_beyond_ranges()
        contact = self.contact.status(now, f'{self.get_fully_qualified_name()}: zero and payload')
        self.pub_diagnostics.publish(diagnostic_array([status, contact, self._fault_status()],
                                                      now))
