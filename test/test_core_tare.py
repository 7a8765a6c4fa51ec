"""Zero that keeps the model: drifted biases recovered at one pose hold in every pose."""
from conftest import ARM_URDF, SENSORS, TILTED_GRAVITY
import numpy as np
import pytest

from torque_calib_ros.core.contact.payload import Payload
from torque_calib_ros.core.contact.tare import GaugeZero
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.sim import truth

PAYLOAD = Payload(0.8, (0.03, -0.05, 0.07))


@pytest.fixture(scope='module')
def oracle():
    robot = Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)
    arm = truth.TruthArm(robot, load_layout(SENSORS),
                         truth.table1_sensors(0.01, np.random.default_rng(0)))
    return robot, arm, arm.oracle_calibration()


@pytest.mark.parametrize('model', ['compliance', 'actual_frame'])
def test_offsets_are_the_drift_and_the_payload_weight_is_kept(oracle, model):
    robot, arm, cal = oracle
    estimator = WrenchEstimator(robot, cal, model=model)
    zero = GaugeZero(estimator)
    rng = np.random.default_rng(1)
    drift = 40.0 * arm.noise * np.sign(rng.normal(size=len(arm.noise)))
    q0, *others = truth.random_positions(robot, 20, rng)
    z0 = arm.readings(q0, load_kg=PAYLOAD.mass, load_com=PAYLOAD.com) + drift
    offsets = zero.measure(q0, z0, PAYLOAD)
    # Measured, not applied: the estimator keeps the calibration's biases until set.
    assert np.array_equal(estimator.bias, zero.calibration_bias)
    zero.apply(offsets)
    if model == 'compliance':
        # Exact model: the offsets are the drift itself.
        assert list(offsets) == pytest.approx(list(drift), abs=1e-6)
    for q in others:
        push = np.array([1.0, -2.0, 3.0, 0.0, 0.0, 0.0])
        z = arm.readings(q, wrench_ee=push, load_kg=PAYLOAD.mass, load_com=PAYLOAD.com) + drift
        error = estimator.estimate(q, z, PAYLOAD).wrench[:3] - push[:3]
        # The paper's model cannot hold Table 1's axial terms: error at its own level.
        assert np.linalg.norm(error) < (1e-6 if model == 'compliance' else 20.0)


def test_a_second_zero_replaces_the_first(oracle):
    robot, arm, cal = oracle
    estimator = WrenchEstimator(robot, cal)
    zero = GaugeZero(estimator)
    q = truth.random_positions(robot, 1, np.random.default_rng(2))[0]
    zero.apply(zero.measure(q, arm.readings(q) + 5.0, Payload()))
    offsets = zero.measure(q, arm.readings(q) + 2.0, Payload())
    zero.apply(offsets)
    assert list(offsets) == pytest.approx([2.0] * len(offsets), abs=1e-6)
    assert estimator.bias == pytest.approx(zero.calibration_bias + 2.0, abs=1e-6)
    assert 's1 +2' in zero.text()
