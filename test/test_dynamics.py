"""The links' inertial loads and the joint-motion filters against independent oracles."""
from conftest import ARM_URDF, make_truth_arm, TILTED_GRAVITY
import numpy as np
import pinocchio as pin
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.model.joint_motion import (derivative_delay, joint_motion,
                                                      joint_motion_rows, JointMotion)
from torque_calib_ros.core.model.robot import LoadModel, Robot


def body_sum_loads(load_model, q, v, a):
    """
    Sum Newton-Euler body by body over each sensor's subtree.

    From classical accelerations: an oracle that shares nothing with RNEA's recursion.
    """
    model = load_model.model
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, a)
    g = load_model.robot.gravity
    out = []
    for j, placement in zip(load_model.sensor_joint, load_model.sensor_placement):
        sensor = data.oMi[j] * placement
        force, moment = np.zeros(3), np.zeros(3)
        for b in range(1, model.njoints):
            if j not in model.supports[b]:
                continue
            inertia, pose = model.inertias[b], data.oMi[b]
            rot = pose.rotation
            com = pose.act(inertia.lever)
            w = rot @ data.v[b].angular
            alpha = rot @ data.a[b].angular
            # Classical acceleration of the body's centre of mass.
            v_local = data.v[b]
            a_com_local = (data.a[b].linear + np.cross(data.a[b].angular, inertia.lever)
                           + np.cross(v_local.angular, v_local.linear
                                      + np.cross(v_local.angular, inertia.lever)))
            f = inertia.mass * (g - rot @ a_com_local)
            i_world = rot @ inertia.inertia @ rot.T
            m = (np.cross(com - sensor.translation, f)
                 - (i_world @ alpha + np.cross(w, i_world @ w)))
            force += f
            moment += m
        out.append(np.concatenate([sensor.rotation.T @ force, sensor.rotation.T @ moment]))
    return np.stack(out)


@pytest.fixture(scope='module')
def robot():
    return Robot.from_file(ARM_URDF, gravity=TILTED_GRAVITY)


def test_moving_link_loads_match_body_sum(robot, layout):
    loads = LoadModel(robot, layout)
    rng = np.random.default_rng(3)
    for _ in range(10):
        positions = rng.uniform(-3, 3, 6)
        v, a = rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
        q = robot.configuration(positions)
        got = loads.evaluate(q, v, a).link_load
        np.testing.assert_allclose(got, body_sum_loads(loads, q, v, a), atol=1e-9)
        # The inertial part is real on this arm, not a rounding error.
        assert np.abs(got - loads.evaluate(q).link_load).max() > 0.1


def test_the_inertial_part_is_the_load_less_the_weight(layout):
    # What the fault monitor weighs as the dynamic model's error; none while still.
    robot, truth = make_truth_arm(ARM_URDF, layout, TILTED_GRAVITY, seed=4)
    est = WrenchEstimator(robot, truth.oracle_calibration())
    rng = np.random.default_rng(4)
    positions, z = rng.uniform(-3, 3, 6), rng.uniform(-50, 50, 8)
    v, a = rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
    moving = est.linear_system(positions, z, velocities=v, accelerations=a)
    still = est.linear_system(positions, z)
    assert still.dynamic is None
    np.testing.assert_allclose(moving.dynamic, moving.y - still.y, rtol=1e-12, atol=1e-12)
    # The inertial part is real on this arm, not a rounding error.
    assert np.abs(moving.dynamic).max() > 0.1
    # The still evaluation after a moving one is still again (the probe's buffers zeroed).
    loads = LoadModel(robot, layout)
    q = robot.configuration(positions)
    first = loads.evaluate(q).joint_wrench.copy()
    loads.evaluate(q, v, a)
    np.testing.assert_array_equal(loads.evaluate(q).joint_wrench, first)


def test_still_is_zero_motion(robot, layout):
    loads = LoadModel(robot, layout)
    q = robot.configuration(np.linspace(-1, 1, 6))
    zero = np.zeros(6)
    np.testing.assert_array_equal(loads.evaluate(q).link_load,
                                  loads.evaluate(q, zero, zero).link_load)


def test_point_mass_acceleration_matches_finite_differences(robot, layout):
    """a_E + alpha x r + w x (w x r) against d^2/dt^2 of the point along q(t)."""
    loads = LoadModel(robot, layout)
    rng = np.random.default_rng(8)
    q0, v, a = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6), rng.uniform(-3, 3, 6)
    com = np.array([0.05, -0.02, 0.1])

    def point(t):
        kin = loads.evaluate(robot.configuration(q0 + v * t + 0.5 * a * t * t))
        return kin.ee_position + kin.ee_rotation @ com

    h = 1e-4
    accel = (point(h) - 2 * point(0.0) + point(-h)) / h**2
    kin = loads.evaluate(robot.configuration(q0), v, a)
    mass = 0.8
    expected = mass * (robot.gravity - accel)
    np.testing.assert_allclose(kin.point_mass_wrench(mass, com, robot.gravity)[:3], expected,
                               atol=1e-4)


def sinusoid(times, amplitude, hz):
    w = 2 * np.pi * hz
    return (amplitude * np.sin(w * times), amplitude * w * np.cos(w * times),
            -amplitude * w * w * np.sin(w * times))


@pytest.mark.parametrize('jitter', [False, True])
def test_joint_motion_tracks_a_sinusoid_with_the_stated_delay(jitter):
    times = np.arange(0.0, 5.0, 0.002)
    if jitter:
        # Stamps off by up to 0.4 ms and one message in ten dropped.
        rng = np.random.default_rng(2)
        times = np.sort(times + rng.uniform(-4e-4, 4e-4, len(times)))
        times = times[rng.uniform(size=len(times)) > 0.1]
    q, v, a = sinusoid(times[:, None], np.array([0.3, 0.5]), 0.3)
    bandwidth = 20.0
    v_est, a_est = joint_motion(times, q, bandwidth=bandwidth)
    late = times > 1.0
    delay = derivative_delay(bandwidth)
    # Shifted by the stated delays (one stage for v, two for a) they agree closely;
    # unshifted they are off by the phase the delay costs.
    tol = 1e-2 if jitter else 2e-3
    _, v_late, _ = sinusoid(times[:, None] - delay, np.array([0.3, 0.5]), 0.3)
    _, _, a_late = sinusoid(times[:, None] - 2 * delay, np.array([0.3, 0.5]), 0.3)
    assert np.abs(v_est[late] - v_late[late]).max() < tol * np.abs(v).max()
    assert np.abs(a_est[late] - a_late[late]).max() < tol * np.abs(a).max()
    unshifted = np.abs(a_est[late] - a[late]).max()
    assert unshifted > 3 * np.abs(a_est[late] - a_late[late]).max()
    with_velocity = joint_motion(times, q, velocities=v, bandwidth=bandwidth)[1]
    _, _, a_one = sinusoid(times[:, None] - delay, np.array([0.3, 0.5]), 0.3)
    assert np.abs(with_velocity[late] - a_one[late]).max() < 1e-3 * np.abs(a).max()


def test_zero_phase_has_no_delay_and_rejects_encoder_steps():
    times = np.arange(0.0, 8.0, 0.001)
    q, v, a = sinusoid(times[:, None], np.array([0.4]), 0.3)
    step = 4.79e-5   # a 17-bit encoder
    measured = np.round(q / step) * step
    inner = (times > 1.0) & (times < 7.0)
    v_zp, a_zp = joint_motion(times, measured, bandwidth=20.0, zero_phase=True)
    v_c, a_c = joint_motion(times, measured, bandwidth=20.0)
    # Unshifted, without the causal filter's 32 ms: well under 1 % of the peak.
    assert np.abs(v_zp[inner] - v[inner]).max() < 5e-3 * np.abs(v).max()
    assert np.abs(a_zp[inner] - a[inner]).max() < 1e-2 * np.abs(a).max()
    assert np.abs(a_c[inner] - a[inner]).max() > 4 * np.abs(a_zp[inner] - a[inner]).max()


def test_an_arm_already_moving_starts_on_its_slope():
    """A stream that starts mid-motion reads no false deceleration (error near 0, not 100 %)."""
    times = np.arange(0.0, 0.3, 0.001)
    q, v, a = sinusoid(times[:, None], np.array([0.5]), 0.3)   # at peak speed at t = 0
    v_est, a_est = joint_motion(times, q, bandwidth=20.0)
    delay = derivative_delay(20.0)
    _, v_late, _ = sinusoid(times[:, None] - delay, np.array([0.5]), 0.3)
    assert np.abs(v_est[1:] - v_late[1:]).max() < 0.01 * np.abs(v).max()
    # Started at rest the velocity stage would ramp up to 0.94 rad/s within ~30 ms, an
    # acceleration blip of tens of rad/s^2; started on the slope it stays near the truth.
    assert np.abs(a_est - a).max() < 0.12 * np.abs(a).max()


def test_joint_motion_holds_on_repeated_stamps_and_restarts_after_a_gap_or_jump():
    """A stamp that does not advance is a stale read whatever its pose; a gap restarts."""
    motion = JointMotion(10.0)
    motion.update(0.0, [0.0])
    v1, _ = motion.update(0.01, [0.01])
    # The same stamp again, the same pose to within the step tolerance: a duplicate.
    v2, _ = motion.update(0.01, [0.0105])
    np.testing.assert_array_equal(v1, v2)
    v3, a3 = motion.update(3.0, [1.0])
    np.testing.assert_array_equal(v3, [0.0])
    np.testing.assert_array_equal(a3, [0.0])
    # The same stamp with another pose: no joint moves in no time, a jump restarts too.
    # The same stamp with another pose: a driver's read that missed the new cycle, not a
    # jump and not a move in no time: dropped, counted, the estimate held.
    v4, a4 = motion.update(3.01, [1.01])
    v5, a5 = motion.update(3.01, [5.0])
    np.testing.assert_array_equal(v5, v4)
    np.testing.assert_array_equal(a5, a4)
    assert motion.segments.jumps == 0 and motion.segments.repeated == 2


def irregular_stamps(rng):
    """Jittered 1 kHz stamps, dropped rows, repeated and backward stamps, gaps over MAX_GAP."""
    t = np.sort(np.arange(0.0, 3.0, 0.001) + rng.uniform(-4e-4, 4e-4, 3000))
    t = t[rng.uniform(size=len(t)) > 0.1]
    t[100:110] = t[100]
    t[500:] += 0.7
    t[1000] = t[999] - 0.01
    t[2000:] += 1.0
    t[2001:] += 1.0
    return t


@pytest.mark.parametrize('measured', [False, True])
@pytest.mark.parametrize('zero_phase', [False, True])
@pytest.mark.parametrize('bandwidth', [20.0, 40.0, 300.0])
def test_array_filters_match_the_nodes_row_by_row(measured, zero_phase, bandwidth):
    """joint_motion's loop gives JointMotion's numbers (the node's, streaming) to the bit."""
    rng = np.random.default_rng(1)
    for t in (np.arange(0.0, 3.0, 0.001), irregular_stamps(rng)):
        q = np.sin(t[:, None] * [1.0, 2.0, 3.0]) * [0.3, 0.5, 1.0]
        q += rng.normal(size=q.shape) * 1e-5
        v = np.cos(t[:, None] * [1.0, 2.0, 3.0]) if measured else None
        fast = joint_motion(t, q, v, bandwidth, zero_phase)
        rows = joint_motion_rows(t, q, v, bandwidth, zero_phase)
        for x, y in zip(fast, rows):
            np.testing.assert_array_equal(x, y)
    one = joint_motion(np.zeros(1), np.ones((1, 2)), None, bandwidth, zero_phase)
    np.testing.assert_array_equal(one[0], [[0.0, 0.0]])


@pytest.mark.parametrize('bandwidth', [0.0, -1.0, float('nan')])
def test_bad_bandwidth_is_refused(bandwidth):
    with pytest.raises(InputError, match='bandwidth must be a positive number of Hz'):
        JointMotion(bandwidth)


def test_full_dynamics_removes_the_phantom_force(layout):
    robot, arm = make_truth_arm(ARM_URDF, layout, TILTED_GRAVITY, seed=4)
    cal = arm.oracle_calibration()
    full = WrenchEstimator(robot, cal)
    static = WrenchEstimator(robot, cal, dynamics='static')
    assert full.dynamics == 'full'
    rng = np.random.default_rng(1)
    full_err, static_err = [], []
    for _ in range(30):
        positions = rng.uniform(-2, 2, 6)
        v, a = rng.uniform(-1, 1, 6), rng.uniform(-2, 2, 6)
        push = np.concatenate([rng.uniform(-5, 5, 3), np.zeros(3)])
        z = arm.readings(positions, push, velocities=v, accelerations=a)
        full_err.append(full.estimate(positions, z, velocities=v, accelerations=a).wrench[:3]
                        - push[:3])
        static_err.append(static.estimate(positions, z, velocities=v, accelerations=a)
                          .wrench[:3] - push[:3])
    assert np.abs(full_err).max() < 1e-6
    assert np.sqrt(np.mean(np.square(static_err))) > 0.3


def test_moving_point_mass_payload_is_taken_out(layout):
    from torque_calib_ros.core.contact.payload import Payload
    robot, arm = make_truth_arm(ARM_URDF, layout, TILTED_GRAVITY, seed=4)
    est = WrenchEstimator(robot, arm.oracle_calibration())
    positions, v, a = np.full(6, 0.4), np.full(6, 0.8), np.full(6, -1.5)
    com = (0.0, 0.02, 0.08)
    z = arm.readings(positions, load_kg=1.2, load_com=com, velocities=v, accelerations=a)
    contact = est.estimate(positions, z, Payload(1.2, com), velocities=v, accelerations=a)
    assert np.abs(contact.wrench).max() < 1e-6


def test_motion_inputs_are_checked(robot, layout):
    _, arm = make_truth_arm(ARM_URDF, layout, TILTED_GRAVITY, seed=4)
    est = WrenchEstimator(robot, arm.oracle_calibration())
    z = arm.readings(np.zeros(6))
    with pytest.raises(InputError, match='expected 6 joint velocities, got 5'):
        est.estimate(np.zeros(6), z, velocities=np.zeros(5))
    with pytest.raises(InputError, match='joint accelerations contain NaN'):
        est.estimate(np.zeros(6), z, accelerations=[0, 0, 0, float('nan'), 0, 0])
    with pytest.raises(InputError, match='dynamics must be full or static'):
        WrenchEstimator(robot, arm.oracle_calibration(), dynamics='quasi')
