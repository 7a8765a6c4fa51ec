"""
A simulated arm played from this process over DDS, for the estimator's real-arm workflow.

It publishes joint states and stamped gauges (sensor_msgs/JointState) of a TruthArm at a
fixed rate, with a payload hanging on the tool, gauge biases drifted, and pushes on the
tool as asked, and keeps the true contact wrench of every tick by its stamp, so each
ee_wrench that comes back is compared with the truth of its own gauge sample. It listens to
ee_wrench with a default-QoS (reliable) and a best-effort subscription. Used by
scripts/real_arm and the tests.
"""
from dataclasses import dataclass

from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from torque_calib_ros.core.calibration.fit import fit_calibration
from torque_calib_ros.core.estimation.estimation_many import force_rms
from torque_calib_ros.core.model.layout import load_layout
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.core.sensor_model.nominal import DEFAULT_NOISE
from torque_calib_ros.harness.estimator_remote import EstimatorRemote, TAIL
from torque_calib_ros.nodes.plumbing.qos import PUBLISHER_QOS
from torque_calib_ros.nodes.plumbing.stamps import clock_seconds, time_message
from torque_calib_ros.sim import truth
from torque_calib_ros.sim.routine import Hold, mount_gravity, MOUNT_TILT, Move, RoutinePlayer

CALIBRATION_POSES = 100  # per load of the offline calibration
CALIBRATION_LOADS = [(0.0, (0.0, 0.0, 0.0)), (0.5, truth.CALIBRATION_BAR[0]),
                     (0.5, truth.CALIBRATION_BAR[1])]
# Best effort, deep enough that this process falling behind for a moment (2 cores shared
# with the estimator) loses nothing: what is measured is the match, not this queue.
BEST_EFFORT = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
DEEP_RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def stamp_key(stamp):
    return stamp.sec, stamp.nanosec


@dataclass
class Played:
    """What one run sent and what came back."""

    ticks: int
    reliable: dict        # stamp -> ee_wrench [f; m] on the default-QoS subscription
    best_effort: dict     # the same on the best-effort subscription
    filtered: dict        # stamp -> ee_wrench_filtered [f; m]
    truth: dict           # stamp -> true contact force (ee axes) of the ticks at rest
    frames: set           # header.frame_id seen on ee_wrench and ee_wrench_filtered
    sent: set             # stamps of every tick published

    def force_rms(self, received=None):
        """Return the force RMS (per axis) [N] of the ee_wrench received at rest vs the truth."""
        received = self.reliable if received is None else received
        return force_rms([received[k][:3] - self.truth[k] for k in received if k in self.truth])


class SimulatedArm:
    """The true arm (Table 1 sensors on the bundled arm, mount tilted) and a calibration."""

    def __init__(self, urdf, sensors, seed=0):
        self.robot = Robot.from_file(urdf, gravity=mount_gravity(MOUNT_TILT))
        self.layout = load_layout(sensors)
        self.truth = truth.TruthArm(self.robot, self.layout, truth.table1_sensors(
            DEFAULT_NOISE, np.random.default_rng(seed)))
        self.rng = np.random.default_rng([seed, 1])

    def fit(self):
        """Calibrate offline on simulated samples, as the calibrate node would."""
        samples = truth.calibration_samples(
            self.truth, truth.random_positions(self.robot, CALIBRATION_POSES, self.rng),
            CALIBRATION_LOADS, self.rng)
        return fit_calibration(self.robot, self.layout, samples)

    def poses(self, count):
        return truth.random_positions(self.robot, count, self.rng)


def push_steps(poses, move_time, hold_time, max_force, rng):
    """Move to each pose, then push in a random direction up to max_force and release."""
    steps = []
    for q in poses:
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        steps += [Move(q, move_time),
                  Hold(hold_time, np.concatenate([max_force * direction, np.zeros(3)]))]
    return steps


def still_steps(poses, move_time, hold_time):
    steps = []
    for q in poses:
        steps += [Move(q, move_time), Hold(hold_time)]
    return steps


class ArmFeed(EstimatorRemote):
    """Plays routines of a SimulatedArm into the estimator named `estimator`."""

    def __init__(self, session, arm, rate=500.0, estimator='/estimator'):
        super().__init__(session, estimator)
        self.arm, self.rate = arm, rate
        node = session.node
        self.pub_joints = node.create_publisher(JointState, 'joint_states', PUBLISHER_QOS)
        self.pub_gauges = node.create_publisher(JointState, 'gauges', PUBLISHER_QOS)
        self._reliable, self._best_effort, self._filtered = {}, {}, {}
        self.frames = set()
        node.create_subscription(WrenchStamped, 'ee_wrench',
                                 lambda m: self._heard(self._reliable, m), 10)
        node.create_subscription(WrenchStamped, 'ee_wrench',
                                 lambda m: self._heard(self._best_effort, m), BEST_EFFORT)
        node.create_subscription(WrenchStamped, 'ee_wrench_filtered',
                                 lambda m: self._heard(self._filtered, m), DEEP_RELIABLE)
        self.payload = (0.0, (0.0, 0.0, 0.0))
        self.drift = np.zeros(len(arm.layout.names))
        self.positions = arm.poses(1)[0]
        self._truth = {}
        self._sent = set()
        self._plan = []
        self._timer = None
        self._ticks = 0

    def _heard(self, store, msg):
        f, m = msg.wrench.force, msg.wrench.torque
        store[stamp_key(msg.header.stamp)] = np.array([f.x, f.y, f.z, m.x, m.y, m.z])
        self.frames.add(msg.header.frame_id)

    def wait_for_estimator(self, timeout):
        node = self.session.node
        self.session.spin_until(
            lambda: self.pub_joints.get_subscription_count() > 0
            and self.pub_gauges.get_subscription_count() > 0
            and node.count_publishers('ee_wrench') > 0
            and len(node.get_subscriptions_info_by_topic('ee_wrench')) > 0,
            timeout, 'the estimator')

    def play(self, steps, timeout):
        """Publish the steps tick by tick at `rate`; -> Played (received during this run)."""
        self.start(steps)
        return self.finish(timeout)

    def start(self, steps):
        """
        Start playing; the ticks go out while this session spins (e.g. in call()).

        Every tick's gauges are computed first, so the timer only publishes: this process
        then keeps up with its subscriptions too.
        """
        for store in (self._reliable, self._best_effort, self._filtered, self.frames,
                      self._sent):
            store.clear()
        self._truth = {}
        player = RoutinePlayer(steps, self.positions, 0.0)
        mass, com = self.payload
        self._plan = []
        while True:
            state = player.state(len(self._plan) / self.rate)
            if state.done:
                break
            z, _ = self.arm.truth.measure(state.positions, wrench_ee=state.wrench,
                                          load_kg=mass, load_com=com, rng=self.arm.rng)
            # The truth of ticks at rest only: the model is static (no inertial loads).
            contact = None if np.any(state.velocities) else np.array(state.wrench[:3])
            self._plan.append((state.positions.tolist(), state.velocities.tolist(),
                               (z + self.drift).tolist(), contact))
        self.positions = player.from_positions
        self._ticks = 0
        self._timer = self.session.node.create_timer(1.0 / self.rate, self._tick)

    def elapsed(self):
        """Routine time played so far [s]."""
        return self._ticks / self.rate

    def wait_until(self, elapsed, timeout):
        self.session.spin_until(lambda: self.elapsed() >= elapsed, timeout,
                                f'{elapsed:g} s of the routine')

    def finish(self, timeout):
        """Spin until the routine is done; -> Played."""
        try:
            self.session.spin_until(lambda: self._ticks >= len(self._plan), timeout,
                                    'the routine to finish')
        finally:
            self._stop()
        self.session.spin_for(TAIL)
        return Played(self._ticks, dict(self._reliable), dict(self._best_effort),
                      dict(self._filtered), dict(self._truth), set(self.frames),
                      set(self._sent))

    def _stop(self):
        if self._timer is not None:
            self._timer.cancel()
            self.session.node.destroy_timer(self._timer)
            self._timer = None

    def _tick(self):
        if self._ticks >= len(self._plan):
            return
        positions, velocities, gauges, contact = self._plan[self._ticks]
        self._ticks += 1
        stamp = time_message(clock_seconds(self.session.node.get_clock()))
        self._sent.add(stamp_key(stamp))
        if contact is not None:
            self._truth[stamp_key(stamp)] = contact
        joints = JointState(name=self.arm.robot.joint_names, position=positions,
                            velocity=velocities)
        joints.header.stamp = stamp
        self.pub_joints.publish(joints)
        message = JointState(name=self.arm.layout.names, effort=gauges)
        message.header.stamp = stamp
        self.pub_gauges.publish(message)
