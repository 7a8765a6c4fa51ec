"""
The estimator's health as diagnostic_msgs: rates, drops, conditioning, stale inputs, timing.

The node reports what happens (a gauge message arrived, a wrench went out); this module
keeps the counts of the current period and turns them into one DiagnosticStatus, with how
the node takes the arm's motion into account (dynamics mode, velocity source, filter delay).
"""
import statistics
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from torque_calib_ros.nodes.plumbing.stamps import time_message

DIAGNOSTICS_TOPIC = '/diagnostics'
DIAGNOSTICS_QOS_DEPTH = 10
SECONDS_TO_MS = 1e3
# Guards the rate against a zero-length period (two timer ticks at the same clock value).
MIN_PERIOD = 1e-9   # s
# Past this share of the gauge sample period in CPU the node is close to falling behind:
# the executor, DDS and the robot PC's other processes need the rest.
CPU_WARNING = 0.8


def diagnostic_array(statuses, now):
    array = DiagnosticArray(status=list(statuses))
    array.header.stamp = time_message(now)
    return array


def age_text(age):
    return 'never' if age is None else f'{age:.3f}'


class EstimatorHealth:
    """
    Counts of one diagnostics period (rates, worst condition, damped solves, timing, CPU).

    The CPU is the process's (every thread: the executor, DDS) over the period, per gauge
    sample received: what the node costs the robot PC, beside the share of the sample
    period it takes (a warning past CPU_WARNING, when the node falls behind its inputs).
    """

    def __init__(self, now, cpu=time.process_time):
        self.published = 0
        self.received = 0
        self.last_gauge = None
        self._cpu = cpu
        self._start_period(now)

    def _start_period(self, now):
        self._start = now
        self._cpu_start = self._cpu()
        self._published_before = self.published
        self._received_before = self.received
        self._condition = 0.0
        self._damped = 0
        self._durations = []

    def gauge_received(self, now):
        self.received += 1
        self.last_gauge = now

    def wrench_published(self, estimate, duration):
        self.published += 1
        self._condition = max(self._condition, estimate.condition)
        self._damped += estimate.damped
        self._durations.append(duration)

    def status(self, now, name, hardware_id, started, joint_age, stale_timeout, drops,
               dynamics=None):
        """
        Close the period; -> its DiagnosticStatus. `started`: the robot model is loaded.

        `dynamics`: values about the joint motion (mode, velocity source, filter delay).
        """
        elapsed = max(now - self._start, MIN_PERIOD)
        rate = (self.published - self._published_before) / elapsed
        gauge_rate = (self.received - self._received_before) / elapsed
        gauge_age = None if self.last_gauge is None else now - self.last_gauge
        stale = [topic for topic, age in (('joint_states', joint_age), ('gauges', gauge_age))
                 if age is None or age > stale_timeout]
        level, message = DiagnosticStatus.OK, f'{rate:.0f} wrenches/s'
        if not started:
            level, message = DiagnosticStatus.WARN, 'waiting for robot_description'
        elif stale:
            level = DiagnosticStatus.ERROR if 'joint_states' in stale else DiagnosticStatus.WARN
            message = 'stale inputs: ' + ', '.join(stale)
        elif self._damped:
            level, message = DiagnosticStatus.WARN, 'near a singularity (damped estimate)'
        received = self.received - self._received_before
        cpu = (self._cpu() - self._cpu_start) / received if received else None
        share = None if cpu is None else cpu * gauge_rate
        if started and share is not None and share > CPU_WARNING and level == DiagnosticStatus.OK:
            level = DiagnosticStatus.WARN
            message = (f'{rate:.0f} wrenches/s; the node uses {100 * share:.0f} % of the gauge '
                       'sample period in CPU: it may fall behind its inputs')
        durations = self._durations
        values = {
            'rate_hz': f'{rate:.1f}', 'gauge_rate_hz': f'{gauge_rate:.1f}',
            'published': self.published, 'dropped': drops.total(),
            'condition_max': f'{self._condition:.3g}', 'damped': self._damped,
            'joint_state_age_s': age_text(joint_age), 'gauge_age_s': age_text(gauge_age),
            'stale_inputs': ', '.join(stale) or 'none',
            'processing_p50_ms': (f'{statistics.median(durations) * SECONDS_TO_MS:.3f}'
                                  if durations else 'n/a'),
            'processing_max_ms': (f'{max(durations) * SECONDS_TO_MS:.3f}'
                                  if durations else 'n/a'),
            'cpu_per_sample_us': 'n/a' if cpu is None else f'{cpu * 1e6:.0f}',
            'cpu_share_of_period': 'n/a' if share is None else f'{share:.2f}',
        }
        values.update(dynamics or {})
        values.update({f'dropped: {kind}': n for kind, n in sorted(drops.counts.items())})
        self._start_period(now)
        return DiagnosticStatus(level=level, name=name, message=message,
                                hardware_id=hardware_id,
                                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
