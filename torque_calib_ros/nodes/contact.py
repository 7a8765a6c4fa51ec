"""
The estimator's real-arm features: zero, payload, identification, filter, at-rest check.

~/zero, payload_mass / payload_com and ~/payload, ~/identify_payload, ee_wrench_filtered
and the at-rest diagnostics: ROS plumbing over core/ (tare, payload, still_periods, lowpass,
rest_check). The node hands it every joint state and every estimate. The two services
are in contact_services.py.
"""
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import InertiaStamped, WrenchStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult

from torque_calib_ros.core.contact.lowpass import LowPass
from torque_calib_ros.core.contact.payload import check_payload_com, check_payload_mass, Payload
from torque_calib_ros.core.contact.rest_check import RestCheck
from torque_calib_ros.core.contact.still_periods import StillPeriods
from torque_calib_ros.core.contact.tare import GaugeZero
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.nodes.contact_parameters import CONTACT_PARAMETERS
from torque_calib_ros.nodes.contact_services import ContactServices
from torque_calib_ros.nodes.plumbing.parameters import declare_parameters
from torque_calib_ros.nodes.plumbing.qos import create_publisher, LATCHED_QOS
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, time_message

FILTERED_TOPIC = 'ee_wrench_filtered'
PAYLOAD_TOPIC = '~/payload'


def fill_wrench(msg, wrench):
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, m.x, m.y, m.z = np.asarray(wrench, dtype=float).tolist()


class ContactOutput(ContactServices):
    """Zero, payload, filter and at-rest check of one estimator node."""

    def __init__(self, node, ee_frame, pairing):
        self.node = node
        self.ee_frame = ee_frame
        self.pairing = pairing   # its stale_timeout also bounds the filter's gaps
        p = declare_parameters(node, CONTACT_PARAMETERS)
        self.p = p
        self.payload = Payload(check_payload_mass(p['payload_mass']),
                               tuple(check_payload_com(p['payload_com'])))
        self.periods = StillPeriods(p['still_velocity'], p['zero_window'],
                                    p['identify_periods'])
        self.rest = RestCheck(p['rest_check_time'], p['rest_check_threshold'])
        self.filter = LowPass(p['filter_cutoff'], pairing.stale_timeout)
        self.estimator = None
        self.zero = None
        self.monitor = None
        self.filtered = WrenchStamped()
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)
        self.pub_filtered = create_publisher(node, WrenchStamped, FILTERED_TOPIC)
        self.pub_payload = create_publisher(node, InertiaStamped, PAYLOAD_TOPIC, LATCHED_QOS)
        self._publish_payload()
        self._create_services(node)

    def start(self, estimator, frame_id, monitor):
        """Take the node's estimator and its FaultMonitor (~/zero re-bases it)."""
        self.estimator = estimator
        self.zero = GaugeZero(estimator)
        self.monitor = monitor
        self.filtered.header.frame_id = frame_id

    def joint_state(self, now, positions, velocities, role):
        """One joint state; role: what the stream's Segmenter said of it (a jump ends a still)."""
        self.periods.joint_state(now, positions, velocities, role)

    def sample(self, arrival, positions, readings):
        """One paired sample the estimator accepted, published or not (~/zero needs them all)."""
        self.periods.add(arrival, positions, readings)

    def estimated(self, out, stamp, arrival, estimate):
        """One published ee_wrench `out`: the filtered output and the at-rest check follow."""
        self.rest.add(self.periods.still.still_since, estimate.wrench, estimate.covariance)
        self.filter.max_gap = self.pairing.stale_timeout
        smooth = self.filter.update(arrival if stamp is None else stamp, estimate.wrench)
        # Serialising for nobody costs more than asking whether anybody listens.
        if self.pub_filtered.get_subscription_count():
            self.filtered.header.stamp = out.header.stamp
            fill_wrench(self.filtered, smooth)
            self.pub_filtered.publish(self.filtered)

    def _validate(self, params):
        for param in params:
            try:
                if param.name == 'payload_mass':
                    check_payload_mass(param.value)
                elif param.name == 'payload_com':
                    check_payload_com(param.value)
            except InputError as e:
                return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _apply(self, params):
        changed = False
        for param in params:
            if param.name == 'payload_mass':
                self.payload = Payload(float(param.value), self.payload.com)
                changed = True
            elif param.name == 'payload_com':
                self.payload = Payload(self.payload.mass, tuple(float(c) for c in param.value))
                changed = True
            elif param.name == 'filter_cutoff':
                self.filter.cutoff_hz = param.value
            elif param.name == 'apply_identified_payload':
                self.p[param.name] = param.value
        if changed:
            self.rest.restart()
            self._publish_payload()
            self.node.get_logger().info(f'payload now {self.payload.mass:.4g} kg at '
                                        f'{list(self.payload.com)} m ({self.ee_frame})')

    def _publish_payload(self):
        msg = InertiaStamped()
        msg.header.stamp = time_message(clock_seconds(self.node.get_clock()))
        msg.header.frame_id = self.ee_frame
        msg.inertia.m = self.payload.mass
        c = msg.inertia.com
        c.x, c.y, c.z = self.payload.com
        self.pub_payload.publish(msg)

    def status(self, now, name):
        """Return the zero, the payload and the at-rest check as one DiagnosticStatus."""
        still_since = self.periods.still.still_since
        finding = self.rest.finding(now, still_since)
        level, message = DiagnosticStatus.OK, f'payload {self.payload.mass:g} kg'
        if finding is not None:
            level, message = DiagnosticStatus.WARN, finding.text()
        values = {
            'payload_mass_kg': f'{self.payload.mass:.6g}',
            'payload_com_m': str(list(self.payload.com)),
            'zero_offsets': (self.zero.text() if self.zero is not None
                             and self.zero.offsets.any() else 'none (calibration biases)'),
            'still_for_s': f'{self.periods.still_for(now):.2f}',
            'still_periods': len(self.periods.recent_periods()),
            'rest_wrench_sigma': f'{self.rest.distance():.3g}',
        }
        return DiagnosticStatus(level=level, name=name, message=message,
                                hardware_id=self.ee_frame,
                                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
