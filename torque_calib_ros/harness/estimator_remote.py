"""
The estimator node seen from another process: its services, parameters and diagnostics.

What a harness asks of a running estimator (~/zero, ~/identify_payload, set and get
parameters, the counts in its /diagnostics), apart from what it feeds it (arm_feed.py).
"""
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python
from std_srvs.srv import Trigger

SERVICE_TIMEOUT = 10.0   # s
TAIL = 0.5               # s listened after the last tick, for the last outputs


class EstimatorRemote:
    """Services, parameters and /diagnostics of the estimator named `estimator`."""

    def __init__(self, session, estimator='/estimator'):
        self.session = session
        node = session.node
        self.diagnostics = []
        node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)
        self.estimator = estimator
        self.services = {name: node.create_client(Trigger, f'{estimator}/{name}')
                         for name in ('zero', 'identify_payload')}
        self.parameters = node.create_client(SetParameters, f'{estimator}/set_parameters')
        self.get_client = node.create_client(GetParameters, f'{estimator}/get_parameters')

    def call(self, service):
        return self.session.call(self.services[service], Trigger.Request(), SERVICE_TIMEOUT)

    def set_parameters(self, **values):
        request = SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()])
        return self.session.call(self.parameters, request, SERVICE_TIMEOUT).results

    def published(self, timeout, after=None):
        """
        Return the estimator's count of published ee_wrench, from its /diagnostics.

        From the first report stamped more than TAIL after the stamp key `after` (so every
        output of the ticks up to then is counted), or the next one.
        """
        start = len(self.diagnostics)
        later = None if after is None else after[0] + after[1] * 1e-9 + TAIL

        def report():
            found = [s for d in self.diagnostics[start:] if later is None
                     or d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 > later
                     for s in self.named(d, 'external wrench')]
            return found[-1] if found else None
        self.session.spin_until(report, timeout, f'diagnostics of {self.estimator}')
        return int({kv.key: kv.value for kv in report().values}['published'])

    def named(self, array, suffix):
        """Return the statuses of this estimator named '<node>: <suffix>' in one array."""
        return [s for s in array.status if s.name == f'{self.estimator}: {suffix}']

    def statuses(self, suffix, start=0):
        """Return this estimator's statuses named '<node>: <suffix>', from index `start`."""
        return [s for d in self.diagnostics[start:] for s in self.named(d, suffix)]

    def get_parameters(self, *names):
        answer = self.session.call(self.get_client, GetParameters.Request(names=list(names)),
                                   SERVICE_TIMEOUT)
        return [parameter_value_to_python(v) for v in answer.values]
