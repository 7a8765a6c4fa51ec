"""
The demo's figures: force errors by phase of each estimator node and of the offline rows.

The offline rows are the recorded joint states and gauges replayed in this process through
the estimator node's pipeline, as estimate --bag replays a bag (tools/replay.py), for
each (model, dynamics) of OFFLINE, with the fault monitor reporting only.
"""
import numpy as np

from torque_calib_ros.core.estimation.estimation import WrenchEstimator
from torque_calib_ros.core.model.joint_motion import CAUSAL_BANDWIDTH
from torque_calib_ros.core.model.robot import Robot
from torque_calib_ros.tools.demo.logs import fault_warnings
from torque_calib_ros.tools.demo.settings import DemoError, MS, NODES, NS, OFFLINE
from torque_calib_ros.tools.replay import pipeline_of, replay_messages
from torque_calib_ros.tools.validation import phase_errors


def offline_wrenches(recorder, robot, calibration):
    """Replay the recording per (model, dynamics): {row: {stamp [ns]: wrench}}, published."""
    keys = {key / NS: key for key in recorder.gauges}
    wrenches = {}
    for model, dynamics in OFFLINE:
        estimator = WrenchEstimator(robot, calibration, model=model, dynamics=dynamics)
        stream = pipeline_of(estimator, calibration, robot, CAUSAL_BANDWIDTH,
                             exclude_faulty=False)
        table = replay_messages(stream, recorder.events).table()
        published = table[np.isfinite(table[:, 1:7]).all(axis=1)]
        wrenches[(model, dynamics)] = {keys[row[0]]: row[1:7] for row in published
                                       if row[0] in keys}
    return wrenches


def common_ticks(recorder, *wrenches):
    """List the validation ticks of an evaluated phase that every column heard and estimated."""
    ticks = set(recorder.positions) & set(recorder.gauges) & set(recorder.truth)
    for by_stamp in (w for column in wrenches for w in column.values()):
        ticks &= set(by_stamp)
    evaluated = set(recorder.phases.evaluated())
    return sorted(t for t in ticks if recorder.phases.of(t) in evaluated)


def force_errors(recorder, ticks, wrenches):
    """Force errors against the truth at `ticks`, of each {name: {stamp: wrench}}."""
    return {name: [np.asarray(by_stamp[t][:3]) - np.asarray(recorder.truth[t][:3])
                   for t in ticks] for name, by_stamp in wrenches.items()}


def rate_statistics(recorder, model, ee_frame):
    """Output rate, frame ids and latency of one estimator node over the validation."""
    outputs = recorder.outputs[model]
    latency = [received - t / NS for t, _, _, received in outputs]
    stamps = sorted(recorder.truth)
    duration = (stamps[-1] - stamps[0]) / NS if len(stamps) > 1 else float('nan')
    return {'count': len(outputs), 'rate': len(outputs) / duration,
            'wrong_frames': sorted({frame for _, _, frame, _ in outputs if frame != ee_frame}),
            'gauge_rate': len(recorder.gauges) / duration,
            'latency_p50': float(np.percentile(latency, 50)) * MS if latency else float('nan'),
            'latency_p99': float(np.percentile(latency, 99)) * MS if latency else float('nan')}


def results(urdf_file, calibration, recorder, estimator_logs):
    """Return the demo's figures: force errors by phase, offline and over DDS, rates, faults."""
    robot = Robot.from_file(urdf_file, gravity=calibration.gravity)
    rates = {name: rate_statistics(recorder, name, calibration.ee_frame) for name in NODES}
    for name, stats in rates.items():
        if stats['wrong_frames']:
            raise DemoError(f'{name} estimator published frame_id '
                            f'{stats["wrong_frames"]}, expected {calibration.ee_frame}')
    online = {model: {t: w for t, w, _, _ in out} for model, out in recorder.outputs.items()}
    offline = offline_wrenches(recorder, robot, calibration)
    ticks = common_ticks(recorder, online, offline)
    if not ticks:
        raise DemoError('no validation tick was heard from every estimator node')
    truth = [recorder.truth[t][:3] for t in ticks]

    def by_phase(wrenches):
        return {name: phase_errors(recorder.phases, ticks, e, truth)
                for name, e in force_errors(recorder, ticks, wrenches).items()}
    return {'offline': by_phase(offline), 'online': by_phase(online),
            'phases': recorder.phases.evaluated(), 'ticks': len(ticks),
            'heard': len(recorder.truth), 'rates': rates, 'calibration': calibration,
            'recorder': recorder,
            'faults': {name: fault_warnings(path) for name, path in estimator_logs.items()}}
