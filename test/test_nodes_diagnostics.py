"""The estimator's health status without DDS: the CPU it costs, and a warning past 80 %."""
from types import SimpleNamespace

from diagnostic_msgs.msg import DiagnosticStatus

from torque_calib_ros.nodes.plumbing.diagnostics import CPU_WARNING, EstimatorHealth
from torque_calib_ros.nodes.plumbing.drops import DropCounter


class FakeCpu:
    """A process CPU clock the test advances."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def period(cpu_per_sample, samples=1000, seconds=1.0):
    cpu = FakeCpu()
    health = EstimatorHealth(0.0, cpu=cpu)
    estimate = SimpleNamespace(condition=10.0, damped=False)
    for k in range(samples):
        health.gauge_received(k * seconds / samples)
        health.wrench_published(estimate, 1e-4)
        cpu.t += cpu_per_sample
    status = health.status(seconds, 'estimator: external wrench', 'x', True, 0.001, 0.1,
                           DropCounter())
    return status, {kv.key: kv.value for kv in status.values}


def test_the_cpu_per_sample_and_its_share_of_the_period_are_reported():
    status, values = period(300e-6)
    assert values['cpu_per_sample_us'] == '300'
    assert values['cpu_share_of_period'] == '0.30'
    assert status.level == DiagnosticStatus.OK


def test_past_the_warning_share_the_status_warns():
    status, values = period(1.2 * CPU_WARNING * 1e-3)
    assert float(values['cpu_share_of_period']) > CPU_WARNING
    assert status.level == DiagnosticStatus.WARN
    assert 'of the gauge sample period in CPU' in status.message
