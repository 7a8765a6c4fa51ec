"""
real_arm: the estimator's real-arm features measured over DDS on the simulated arm.

Starts an estimator process with a calibration fitted on simulated samples and plays a
simulated arm into it from this process (harness/arm_feed.py, 500 Hz): QoS (every ee_wrench
reaches a default-QoS and a best-effort subscriber), the contact-force error as force RMS
(per axis) with and without a 0.8 kg payload, ~/identify_payload on payloads of 0.3-1.5 kg,
~/zero after the gauges drift, and the refusals of bad input. About three minutes on 2 cores.
"""
import argparse
from dataclasses import dataclass, field
import json
import math
import os
import sys
import tempfile

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np

from torque_calib_ros.core.contact.lowpass import LowPass
from torque_calib_ros.core.files.calibration_file import write_calibration
from torque_calib_ros.harness.arm_feed import ArmFeed, push_steps, SimulatedArm, still_steps
from torque_calib_ros.harness.wrench_listener import READY
from torque_calib_ros.nodes.contact_parameters import CONTACT_PARAMETERS
from torque_calib_ros.nodes.plumbing.package_files import bundled_file
from torque_calib_ros.sim.routine import Hold, Move
from torque_calib_ros.tools.demo.processes import NodeProcess, private_domain, Session

RATE = 500.0             # Hz of joint states and gauges
STARTUP = 30.0           # s for the estimator process to come up
PUSH_POSES = 10
MOVE_TIME = 0.6          # s
PUSH_TIME = 1.2          # s: each push rises to MAX_FORCE and back
MAX_FORCE = 5.0          # N
STILL_POSES = 8
STILL_TIME = 1.0         # s at each identification pose
PAYLOAD = (0.8, (0.03, -0.05, 0.07))   # kg, m in the ee frame
IDENTIFY_CASES = 4       # payloads of 0.3-1.5 kg within 10 cm of the flange
MAX_COM_DISTANCE = 0.1   # m
DRIFT_NOISES = 40.0      # each gauge's bias drifts by this many times its noise
ZERO_HOLD = 3.0          # s still without contact, ~/zero called after 1 s of it
REST_HOLD = 5.0          # s at rest, longer than the at-rest check's default 3 s
DEFAULTS = {s.name: s.default for s in CONTACT_PARAMETERS}
STALE_TIMEOUT = 0.1      # s, the estimator's default
# Samples after which a difference in the filter's past has decayed below 1e-9 of itself
# (10 Hz at 500 Hz: 0.88 per sample).
FILTER_MEMORY = 200


@dataclass
class Figures:
    ticks: int = 0
    published: int = 0                    # ee_wrench the estimator published in the run
    listener_default: int = 0             # of those, received by the listener process's
    listener_best_effort: int = 0         # default-QoS and best-effort subscriptions
    reliable: int = 0
    best_effort: int = 0
    # Force RMS (per axis, estimation_many.force_rms) of ee_wrench on the pushes:
    baseline_rms: float = math.nan        # N, no payload
    payload_rms: float = math.nan         # N, 0.8 kg hanging, payload parameters set
    unset_payload_rms: float = math.nan   # N, the same without telling the estimator
    identified: list = field(default_factory=list)  # (mass, com, fit mass, fit com, answer)
    drift_baseline_rms: float = math.nan  # N, payload set, no drift
    drifted_rms: float = math.nan
    zeroed_rms: float = math.nan
    zero_answer: str = ''
    refusals: dict = field(default_factory=dict)
    frames: set = field(default_factory=set)
    filtered: int = 0                     # ee_wrench_filtered messages of the first run
    filter_error: float = math.nan        # largest |filtered - LowPass(ee_wrench)|
    filter_compared: int = 0              # over this many samples
    rest_warning: str = ''                # at rest, payload hanging but not set
    rest_warning_with_payload_set: str = ''


def timeout_for(steps):
    return 30.0 + 3.0 * sum(s.duration for s in steps)


def identify_cases(rng):
    """Mass and centre of mass: the range's ends, then random ones."""
    masses = [0.3, 1.5] + list(rng.uniform(0.3, 1.5, IDENTIFY_CASES - 2))
    cases = []
    for mass in masses:
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        cases.append((float(mass), direction * MAX_COM_DISTANCE * rng.uniform(0.3, 1.0)))
    return cases


def filter_error(played):
    """
    Largest difference between ee_wrench_filtered and the filter applied here to ee_wrench.

    Compared where the raw samples before were all heard here: after one is missed, the
    reference differs from what the estimator filtered until that sample has decayed away
    (FILTER_MEMORY samples).
    """
    raw = {**played.best_effort, **played.reliable}
    oracle = LowPass(DEFAULTS['filter_cutoff'], STALE_TIMEOUT)
    worst, clean, compared = 0.0, 0, 0
    for key in sorted(played.sent):
        if key not in raw:
            clean = 0
            continue
        expected = oracle.update(key[0] + key[1] * 1e-9, raw[key])
        clean += 1
        if clean > FILTER_MEMORY and key in played.filtered:
            worst = max(worst, float(np.max(np.abs(played.filtered[key] - expected))))
            compared += 1
    return worst, compared


def rest_warning(feed):
    """Hold still for REST_HOLD; -> the at-rest warning diagnostics gave, or ''."""
    start = len(feed.diagnostics)
    feed.play([Hold(REST_HOLD)], timeout_for([Hold(REST_HOLD)]))
    warnings = [s.message for s in feed.statuses('zero and payload', start)
                if s.level == DiagnosticStatus.WARN]
    return warnings[-1] if warnings else ''


def listened(listener, path, played):
    """Stop the listener process; -> how many of the run's ee_wrench each subscription got."""
    listener.stop()
    with open(path, encoding='utf-8') as f:
        heard = json.load(f)
    return [len({tuple(k) for k in heard[kind]} & played.sent)
            for kind in ('default', 'best_effort')]


def identify(feed, arm, mass, com, figures):
    feed.payload = (mass, tuple(com))
    steps = still_steps(arm.poses(STILL_POSES), MOVE_TIME, STILL_TIME)
    feed.start(steps + [Hold(2.0)])
    feed.wait_until(STILL_POSES * (MOVE_TIME + STILL_TIME), timeout_for(steps))
    answer = feed.call('identify_payload')
    feed.finish(timeout_for(steps))
    fit_mass, fit_com = feed.get_parameters('payload_mass', 'payload_com')
    figures.identified.append((mass, com, fit_mass, np.array(fit_com), answer.message))


def refusals(feed, arm, pushes, figures, fresh_node):
    r = figures.refusals
    feed.start(pushes[:2])
    feed.wait_until(MOVE_TIME / 2, timeout_for(pushes[:2]))
    r['zero while moving'] = feed.call('zero').message
    r['identify while moving'] = feed.call('identify_payload').message
    feed.finish(timeout_for(pushes[:2]))
    r['zero with stale inputs'] = feed.call('zero').message
    for name, value in (('payload_mass', -1.0), ('payload_com', [0.0, 0.0]),
                        ('payload_com', [math.nan, 0.0, 0.0]), ('payload_mass', 'heavy')):
        result = feed.set_parameters(**{name: value})[0]
        r[f'{name} := {value}'] = 'accepted' if result.successful else result.reason
    fresh = ArmFeed(feed.session, arm, RATE, estimator=fresh_node)
    r['zero before any input'] = fresh.call('zero').message
    r['identify before any input'] = fresh.call('identify_payload').message


def measure_qos(feed, listener, heard, pushes, figures, log):
    """Play the pushes without a payload: what reaches each subscriber, the force RMS."""
    published = feed.published(STARTUP)
    played = feed.play(pushes, timeout_for(pushes))
    figures.published = feed.published(STARTUP, after=max(played.sent)) - published
    figures.listener_default, figures.listener_best_effort = listened(listener, heard,
                                                                      played)
    figures.ticks, figures.reliable = played.ticks, len(played.reliable)
    figures.best_effort = len(played.best_effort)
    figures.baseline_rms = played.force_rms()
    figures.frames = played.frames
    figures.filtered = len(played.filtered)
    figures.filter_error, figures.filter_compared = filter_error(played)
    log(f'no payload: {played.ticks} gauge samples sent, {figures.published} ee_wrench '
        f'published; received by a listener process: {figures.listener_default} with '
        f'default QoS, {figures.listener_best_effort} best effort; here (with the arm): '
        f'{figures.reliable} default QoS, {figures.best_effort} best effort, '
        f'{figures.filtered} ee_wrench_filtered; force RMS (per axis) '
        f'{figures.baseline_rms:.4f} N; '
        f'ee_wrench_filtered vs the filter here: {figures.filter_error:.2g} at most over '
        f'{figures.filter_compared} samples')


def measure_payload(feed, pushes, figures, log):
    """Play the pushes with PAYLOAD, not set and set; the rest check's warning each time."""
    feed.payload = PAYLOAD
    figures.unset_payload_rms = feed.play(pushes, timeout_for(pushes)).force_rms()
    figures.rest_warning = rest_warning(feed)
    feed.set_parameters(payload_mass=PAYLOAD[0], payload_com=list(PAYLOAD[1]))
    figures.rest_warning_with_payload_set = rest_warning(feed)
    log(f'at rest: payload not set: {figures.rest_warning!r}; set: '
        f'{figures.rest_warning_with_payload_set!r}')
    figures.payload_rms = feed.play(pushes, timeout_for(pushes)).force_rms()
    log(f'{PAYLOAD[0]} kg payload: force RMS (per axis) '
        f'{figures.unset_payload_rms:.4f} N not set, '
        f'{figures.payload_rms:.4f} N with payload_mass/payload_com set')


def measure_identify(feed, arm, seed, figures, log):
    """Call ~/identify_payload on IDENTIFY_CASES payloads."""
    for mass, com in identify_cases(np.random.default_rng([seed, 7])):
        identify(feed, arm, mass, com, figures)
        _, _, fit_mass, fit_com, answer = figures.identified[-1]
        log(f'identify {mass:.3f} kg at {np.round(com, 4).tolist()} m: mass error '
            f'{100 * (fit_mass - mass) / mass:+.2f} %, CoM error '
            f'{1000 * np.linalg.norm(fit_com - com):.2f} mm ({answer})')


def measure_zero(feed, arm, pushes, seed, figures, log):
    """Drift the gauges, then ~/zero at rest: the force RMS before, drifted and after."""
    feed.payload = PAYLOAD
    feed.set_parameters(payload_mass=PAYLOAD[0], payload_com=list(PAYLOAD[1]))
    figures.drift_baseline_rms = feed.play(pushes, timeout_for(pushes)).force_rms()
    signs = np.sign(np.random.default_rng([seed, 8]).normal(size=len(feed.drift)))
    feed.drift = DRIFT_NOISES * arm.truth.noise * signs
    figures.drifted_rms = feed.play(pushes, timeout_for(pushes)).force_rms()
    rest = [Move(arm.poses(1)[0], MOVE_TIME), Hold(ZERO_HOLD)]
    feed.start(rest)
    feed.wait_until(MOVE_TIME + 1.0, timeout_for(rest))
    figures.zero_answer = feed.call('zero').message
    feed.finish(timeout_for(rest))
    figures.zeroed_rms = feed.play(pushes, timeout_for(pushes)).force_rms()
    log(f'gauges drifted by {DRIFT_NOISES:g} noise sigma: force RMS (per axis) '
        f'{figures.drift_baseline_rms:.4f} N before, {figures.drifted_rms:.4f} N drifted, '
        f'{figures.zeroed_rms:.4f} N after ~/zero ({figures.zero_answer})')


def measure(folder, seed=0, log=print):
    """Run everything; -> Figures."""
    private_domain()
    arm = SimulatedArm(bundled_file('urdf', 'arm6.urdf'), bundled_file('config', 'sensors.yaml'),
                       seed)
    calibration = os.path.join(folder, 'calibration.yaml')
    write_calibration(calibration, arm.fit())
    # ArmFeed's gauges carry the links' weight only (its moves between poses are faster than
    # any arm's): the estimator models the same, so its moving ticks stay consistent.
    parameters = {'calibration_file': calibration, 'urdf_file': bundled_file('urdf', 'arm6.urdf'),
                  'gauge_type': 'joint_state', 'dynamics': 'static'}
    figures = Figures()
    heard = os.path.join(folder, 'listener.json')
    with NodeProcess('nodes.estimator', os.path.join(folder, 'estimator.log'),
                     parameters) as node, \
            NodeProcess('nodes.estimator', os.path.join(folder, 'estimator_fresh.log'),
                        parameters, ros_args=['-r', '__ns:=/fresh']) as fresh, \
            NodeProcess('harness.wrench_listener', os.path.join(folder, 'listener.log'),
                        args=['--out', heard]) as listener, \
            Session('real_arm') as session:
        node.wait_for_log('wrench ON the tool', STARTUP)
        fresh.wait_for_log('wrench ON the tool', STARTUP)
        listener.wait_for_log(READY, STARTUP)
        feed = ArmFeed(session, arm, RATE)
        feed.wait_for_estimator(STARTUP)
        session.spin_until(lambda: len(session.node.get_subscriptions_info_by_topic(
            '/ee_wrench')) >= 4, STARTUP, 'the listener subscribing')
        pushes = push_steps(arm.poses(PUSH_POSES), MOVE_TIME, PUSH_TIME, MAX_FORCE, arm.rng)
        measure_qos(feed, listener, heard, pushes, figures, log)
        measure_payload(feed, pushes, figures, log)
        measure_identify(feed, arm, seed, figures, log)
        measure_zero(feed, arm, pushes, seed, figures, log)
        refusals(feed, arm, pushes, figures, '/fresh/estimator')
        for what, text in figures.refusals.items():
            log(f'{what}: {text}')
        log('load average (1, 5, 15 min) at the end: '
            + ', '.join(f'{v:.1f}' for v in os.getloadavg()) + f' on {os.cpu_count()} cores')
        if 'Traceback' in node.log() + fresh.log():
            raise RuntimeError(f'the estimator logged a traceback: {node.log_path}')
    return figures


def main(argv=None):
    parser = argparse.ArgumentParser(prog='real_arm', description=__doc__.splitlines()[1])
    parser.add_argument('--out', help='keep the calibration and logs in this directory')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        measure(args.out, args.seed)
    else:
        with tempfile.TemporaryDirectory() as folder:
            measure(folder, args.seed)
    return 0


if __name__ == '__main__':
    sys.exit(main())
