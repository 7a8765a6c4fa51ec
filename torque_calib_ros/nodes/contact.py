"""
The estimator's real-arm features in ROS terms: parameters, topics, services, diagnostics.

~/zero and ~/identify_payload (std_srvs/Trigger), payload_mass / payload_com, filter_cutoff,
filter_deadband and stale_timeout as parameters, ee_wrench_filtered, ~/ee_wrench_validity
(whether each wrench was solved near a singularity), ~/payload (latched) and ~/session
(latched: every change that alters the published wrench, for a replay). What they do is
core/session/pipeline.py's and core/contact/features.py's; this module only converts
requests, parameters and results.
"""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import InertiaStamped, Vector3Stamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from torque_calib_ros.core.contact.features import check_deadband, Refusal
from torque_calib_ros.core.contact.payload import check_payload_com, check_payload_mass, Payload
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.session.changes import record_pairs, SESSION_STATUS
from torque_calib_ros.nodes.contact_parameters import CONTACT_PARAMETERS
from torque_calib_ros.nodes.plumbing.messages import fill_wrench
from torque_calib_ros.nodes.plumbing.parameters import declare_parameters
from torque_calib_ros.nodes.plumbing.qos import create_publisher, LATCHED_QOS
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, time_message

FILTERED_TOPIC = 'ee_wrench_filtered'
PAYLOAD_TOPIC = '~/payload'
# Per published wrench, on its stamp and frame: x = 1 when it is valid, 0 when its pose is
# near a singularity (the solve damped: biased towards zero along the weak directions);
# y = its condition number; z = the limit beyond which the solve is damped (max_condition).
VALIDITY_TOPIC = '~/ee_wrench_validity'
SESSION_TOPIC = '~/session'
# Latched, with the records a late subscriber gets: each is the whole state, so the last
# one alone would do; those before it say what changed.
SESSION_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Parameters whose change alters the published wrench: each one is a session change.
CHANGES = ('payload_mass', 'payload_com', 'filter_cutoff', 'stale_timeout')


class ContactNode:
    """The estimator node's contact parameters, outputs and services around its Pipeline."""

    def __init__(self, node, ee_frame):
        self.node = node
        self.ee_frame = ee_frame
        self.p = declare_parameters(node, CONTACT_PARAMETERS)
        self.payload = Payload(check_payload_mass(self.p['payload_mass']),
                               tuple(check_payload_com(self.p['payload_com'])))
        check_deadband(self.p['filter_deadband'])
        self.pipeline = None
        self.filtered = WrenchStamped()
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)
        self.pub_filtered = create_publisher(node, WrenchStamped, FILTERED_TOPIC)
        self.validity = Vector3Stamped()
        self.pub_validity = create_publisher(node, Vector3Stamped, VALIDITY_TOPIC)
        self.pub_payload = create_publisher(node, InertiaStamped, PAYLOAD_TOPIC, LATCHED_QOS)
        self.pub_session = create_publisher(node, DiagnosticArray, SESSION_TOPIC, SESSION_QOS)
        self._publish_payload()
        node.create_service(Trigger, '~/zero', self._serve(self._zero))
        node.create_service(Trigger, '~/identify_payload', self._serve(self._identify))

    def start(self, pipeline, frame_id):
        """Take the node's Pipeline; say the state it starts in on ~/session."""
        self.pipeline = pipeline
        self.filtered.header.frame_id = self.validity.header.frame_id = frame_id
        self.validity.vector.z = float(pipeline.estimator.max_condition)
        self._publish_session(pipeline.record('start'))

    def published(self, out, result):
        """One published ee_wrench `out`: publish the pipeline's filtered wrench beside it."""
        # Serialising for nobody costs more than asking whether anybody listens.
        if self.pub_filtered.get_subscription_count():
            self.filtered.header.stamp = out.header.stamp
            fill_wrench(self.filtered, result.filtered)
            self.pub_filtered.publish(self.filtered)
        if self.pub_validity.get_subscription_count():
            validity = self.validity
            validity.header.stamp = out.header.stamp
            validity.vector.x = 0.0 if result.estimate.damped else 1.0
            validity.vector.y = float(result.estimate.condition)
            self.pub_validity.publish(validity)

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
        changed = [p.name for p in params if p.name in CHANGES]
        for param in params:
            if param.name in self.p:
                self.p[param.name] = param.value
            if param.name == 'payload_mass':
                self.payload = Payload(float(param.value), self.payload.com)
            elif param.name == 'payload_com':
                self.payload = Payload(self.payload.mass, tuple(float(c) for c in param.value))
        if not changed or self.pipeline is None:
            return
        values = {p.name: p.value for p in params}
        record = self.pipeline.change(
            'parameter ' + ', '.join(changed), payload=self.payload,
            stale_timeout=values.get('stale_timeout'),
            filter_cutoff=values.get('filter_cutoff'))
        self._publish_session(record)
        if {'payload_mass', 'payload_com'} & set(changed):
            self._publish_payload()
            self.node.get_logger().info(f'payload now {self.payload.mass:.4g} kg at '
                                        f'{list(self.payload.com)} m ({self.ee_frame})')

    def _now(self):
        return clock_seconds(self.node.get_clock())

    def _publish_payload(self):
        msg = InertiaStamped()
        msg.header.stamp = time_message(self._now())
        msg.header.frame_id = self.ee_frame
        msg.inertia.m = self.payload.mass
        c = msg.inertia.com
        c.x, c.y, c.z = self.payload.com
        self.pub_payload.publish(msg)

    def _publish_session(self, record):
        msg = DiagnosticArray(status=[DiagnosticStatus(
            level=DiagnosticStatus.OK, name=SESSION_STATUS, message=record.reason,
            hardware_id=self.ee_frame,
            values=[KeyValue(key=k, value=v) for k, v in record_pairs(record)])])
        msg.header.stamp = time_message(self._now())
        msg.header.frame_id = self.filtered.header.frame_id
        self.pub_session.publish(msg)

    def _serve(self, handler):
        def serve(request, response):
            try:
                if self.pipeline is None:
                    raise Refusal('no robot model yet (waiting for robot_description)')
                response.message = handler()
                response.success = True
            except Refusal as e:
                response.success, response.message = False, f'refused: {e}'
            self.node.get_logger().info(response.message)
            return response
        return serve

    def _zero(self):
        text, record = self.pipeline.zero(self._now())
        self._publish_session(record)
        return text

    def _identify(self):
        fit = self.pipeline.identify_payload(self._now())
        text = fit.text()
        if not self.p['apply_identified_payload']:
            return text + '; not applied (apply_identified_payload is false)'
        results = self.node.set_parameters([
            Parameter('payload_mass', value=fit.mass),
            Parameter('payload_com', value=[float(c) for c in fit.com])])
        refused = [r.reason for r in results if not r.successful]
        if refused:
            return text + '; not applied: ' + '; '.join(refused)
        return text + '; applied to payload_mass and payload_com'

    def status(self, now, name):
        """Return the zero, the payload and the at-rest check as one DiagnosticStatus."""
        level, message = DiagnosticStatus.OK, f'payload {self.payload.mass:g} kg'
        values = {'payload_mass_kg': f'{self.payload.mass:.6g}',
                  'payload_com_m': str(list(self.payload.com))}
        if self.pipeline is not None:
            finding, values = self.pipeline.contact.status(now)
            if finding is not None:
                level, message = DiagnosticStatus.WARN, finding.text()
        return DiagnosticStatus(level=level, name=name, message=message,
                                hardware_id=self.ee_frame,
                                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
