"""
Calibration samples from a ROS 2 bag (mcap or sqlite3), read with the pure-Python rosbags.

The joint states and gauges are replayed in stamp order through the calibrate node's own
still detection and averaging (core/calibration/capture.py AutoCapture), so a bag gives
the samples the node would have taken. Times are header stamps (the bag's receive time
for array gauges, which carry none). The load of each still period comes from load
segments or from the calibrate node's load_mass / load_com changes on /parameter_events;
a still period during which the load changed is dropped and counted.
"""
from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np

from torque_calib_ros.core.calibration.capture import AutoCapture, PairedCapture
from torque_calib_ros.core.errors import InputError, MessageError
from torque_calib_ros.core.estimation.inputs import (GAUGE_TYPES, GaugeReader, JOINT_STATE_TYPE,
                                                     JointStateReader)
from torque_calib_ros.core.estimation.pairing import PairingBuffer
from torque_calib_ros.core.files.samples import Samples
from torque_calib_ros.core.model.layout import load_yaml
from torque_calib_ros.core.session.changes import record_of, SESSION_STATUS, SESSION_TOPIC_SUFFIX

PARAMETER_EVENTS_TOPIC = '/parameter_events'
DIAGNOSTIC_ARRAY_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
PARAMETER_EVENT_TYPE = 'rcl_interfaces/msg/ParameterEvent'
NS = 1e-9


@dataclass
class BagSamples:
    samples: Samples
    still_periods: int                 # still periods long enough to be sampled
    straddling: int = 0                # dropped: the load changed during the period
    unknown: int = 0                   # dropped: before the first recorded load
    drops: dict = field(default_factory=dict)   # unusable messages by reason


def _stamp(header, log_time):
    sec, nanosec = int(header.stamp.sec), int(header.stamp.nanosec)
    return log_time * NS if sec == 0 and nanosec == 0 else sec + nanosec * NS


class LoadTimeline:
    """Known loads as (start, end, mass, com) intervals; None where unknown."""

    def __init__(self, intervals, source, strict):
        self.intervals = sorted(intervals, key=lambda i: i[0])
        self.source = source
        # Segments are the user's statement of every load: a still period outside them is
        # an error. Parameter events start when the node does: earlier periods are dropped.
        self.strict = strict

    def load_during(self, start, end):
        """(mass, com) held over [start, end]; 'straddles' if it changed; None if unknown."""
        inside = [i for i in self.intervals if i[0] <= end and i[1] >= start]
        if len(inside) == 1 and inside[0][0] <= start and inside[0][1] >= end:
            return inside[0][2:]
        if len(inside) > 1:
            return 'straddles'
        return None


def segments_timeline(path):
    """Read loads.yaml: segments: [{start, end, load_kg, load_com}], checked for overlap."""
    doc = load_yaml(path)
    if not isinstance(doc, dict) or not isinstance(doc.get('segments'), list) \
            or not doc['segments']:
        raise InputError(f'{path}: expected a mapping with a non-empty "segments" list')
    intervals = []
    for k, s in enumerate(doc['segments']):
        at = f'{path}: segments[{k}]'
        if not isinstance(s, dict):
            raise InputError(f'{at}: expected {{start, end, load_kg, load_com}}')
        try:
            start, end, mass = (float(s[key]) for key in ('start', 'end', 'load_kg'))
            com = tuple(float(c) for c in s.get('load_com', [0.0, 0.0, 0.0]))
        except KeyError as e:
            raise InputError(f'{at}: missing {e.args[0]}') from None
        except (TypeError, ValueError):
            raise InputError(f'{at}: start, end, load_kg and load_com must be numbers') from None
        values = (start, end, mass) + com
        if len(com) != 3 or not all(math.isfinite(v) for v in values):
            raise InputError(f'{at}: needs finite start, end, load_kg and load_com [x, y, z]')
        if end <= start or mass < 0:
            raise InputError(f'{at}: needs start < end and load_kg >= 0')
        intervals.append((start, end, mass, com))
    intervals.sort(key=lambda i: i[0])
    for a, b in zip(intervals, intervals[1:]):
        if b[0] < a[1]:
            raise InputError(f'{path}: load segments overlap: [{a[0]:.3f}, {a[1]:.3f}] s and '
                             f'[{b[0]:.3f}, {b[1]:.3f}] s')
    return LoadTimeline(intervals, str(path), strict=True)


def _parameter_value(value):
    return value.double_array_value if len(value.double_array_value) else value.double_value


def parameter_events_timeline(events, node, end_time):
    """Follow the calibrate node's load_mass / load_com over time in ParameterEvent messages."""
    changes, mass, com = [], None, None
    for t, event in events:
        if event.node != node:
            continue
        changed = False
        for p in list(event.new_parameters) + list(event.changed_parameters):
            if p.name == 'load_mass':
                mass, changed = float(p.value.double_value), True
            elif p.name == 'load_com' and len(p.value.double_array_value) == 3:
                com, changed = tuple(float(c) for c in p.value.double_array_value), True
        if changed and mass is not None:
            changes.append((t, mass, com or (0.0, 0.0, 0.0)))
    if not changes:
        raise InputError(f'{PARAMETER_EVENTS_TOPIC} has no load_mass from node {node} '
                         '(give --loads loads.yaml instead)')
    ends = [c[0] for c in changes[1:]] + [max(end_time, changes[-1][0]) + 1.0]
    return LoadTimeline([(c[0], e, c[1], c[2]) for c, e in zip(changes, ends)],
                        f'{PARAMETER_EVENTS_TOPIC} of {node}', strict=False)


def _open(path):
    # rosbags is imported here: only `fit --bag` needs it.
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag2 import ReaderError
    from rosbags.typesys import get_typestore, Stores
    if not Path(path).exists():
        raise InputError(f'cannot read bag {path}: no such file or directory')
    try:
        reader = AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except (AnyReaderError, ReaderError, OSError) as e:
        raise InputError(f'cannot read bag {path}: {e}') from None
    return reader


def _connection(reader, path, topic, wanted_type, option):
    found = [c for c in reader.connections if c.topic == topic]
    if not found:
        topics = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
        raise InputError(f'bag {path} has no topic {topic} (its topics: {topics}); '
                         f'see {option}')
    if found[0].msgtype != wanted_type:
        raise InputError(f'bag {path}: {topic} is {found[0].msgtype}, expected {wanted_type}'
                         f' ({option})')
    return found


def read_messages(path, joint_names, sensor_names, joint_topic, gauge_topic, gauge_type,
                  parameter_events=False):
    """
    Read the joint states and gauge samples of a bag in the order it recorded them.

    -> (messages [(kind, stamp, arrival, values, velocities)], parameter events
    [(t, msg)], drops by reason). kind: 'joint_state' or 'gauge'; stamp: the header's
    (None for an array gauge, which has none; a joint state without one: its arrival);
    arrival: the bag's receive time [s].
    """
    if gauge_type not in GAUGE_TYPES:
        raise InputError(f'--gauge-type must be one of {", ".join(GAUGE_TYPES)}')
    reader = _open(path)
    try:
        joint_conns = _connection(reader, path, joint_topic, JOINT_STATE_TYPE,
                                  '--joint-states-topic')
        gauge_conns = _connection(reader, path, gauge_topic, GAUGE_TYPES[gauge_type],
                                  '--gauges-topic / --gauge-type')
        event_conns = [c for c in reader.connections if c.topic == PARAMETER_EVENTS_TOPIC
                       and c.msgtype == PARAMETER_EVENT_TYPE] if parameter_events else []
        joints_reader = JointStateReader(joint_names)
        gauge_reader = GaugeReader(sensor_names, gauge_type)
        messages, events, drops = [], [], {}
        for conn, log_time, raw in reader.messages(
                connections=joint_conns + gauge_conns + event_conns):
            msg = reader.deserialize(raw, conn.msgtype)
            try:
                if conn in event_conns:
                    events.append((msg.stamp.sec + msg.stamp.nanosec * NS, msg))
                elif conn in joint_conns:
                    state = joints_reader.read(msg)
                    if state is not None:   # None: it only updated some joints
                        messages.append(('joint_state', _stamp(msg.header, log_time),
                                         log_time * NS) + state)
                else:
                    readings, stamp = gauge_reader.read(msg)
                    messages.append(('gauge', stamp, log_time * NS, readings, None))
            except MessageError as e:
                drops[e.kind] = drops.get(e.kind, 0) + 1
    finally:
        reader.close()
    kinds = {m[0] for m in messages}
    if kinds != {'joint_state', 'gauge'}:
        topic = gauge_topic if 'joint_state' in kinds else joint_topic
        reasons = ', '.join(f'{n} {k}' for k, n in drops.items()) or 'none recorded'
        raise InputError(f'bag {path}: no usable messages on {topic} (dropped: {reasons})')
    return messages, events, drops


def read_streams(path, joint_names, sensor_names, joint_topic, gauge_topic, gauge_type):
    """(joint states [(t, positions, velocities)], gauges [(t, readings)], events, drops)."""
    messages, events, drops = read_messages(path, joint_names, sensor_names, joint_topic,
                                            gauge_topic, gauge_type, parameter_events=True)
    joints = [(m[1], m[3], m[4]) for m in messages if m[0] == 'joint_state']
    # An array gauge has no stamp: its receive time is the best there is.
    gauges = [(m[2] if m[1] is None else m[1], m[3]) for m in messages if m[0] == 'gauge']
    return joints, gauges, events, drops


def still_samples(joints, gauges, still_velocity, still_time, average_window, max_sync_error,
                  rule):
    """
    Replay through the node's capture: [(still start, still end, StillMean)], periods found.

    In stamp order through PairedCapture (core/calibration/capture.py), as the calibrate
    node takes them: each gauge sample paired with the joint state of its instant
    (interpolated between the two around it) or dropped. rule: the robot's SegmentRule; a
    pose jump ends a still period, as in the node.
    """
    stream = [(t, 0, k) for k, (t, _, _) in enumerate(joints)]
    stream += [(t, 1, k) for k, (t, _) in enumerate(gauges)]
    stream.sort()
    paired = PairedCapture(AutoCapture(still_velocity, still_time, average_window, rule),
                           PairingBuffer(max_sync_error))
    capture = paired.capture
    taken, since = [], None
    for t, kind, k in stream:
        try:
            if kind == 0:
                held = paired.joint_state(t, t, joints[k][1], joints[k][2])
                if held is not None:
                    paired.gauge(*held, may_hold=False)
            else:
                paired.gauge(gauges[k][1], t, t)
        except MessageError:
            pass   # not paired: the node drops it too
        if capture.still.still_since != since:
            if taken and taken[-1][0] == since:
                taken[-1][1] = t   # the period of the last sample ended here
            since = capture.still.still_since
        sample = capture.poll(t)
        if sample is not None:
            taken.append([since, math.inf, sample])
    return [(s, min(e, stream[-1][0]), sample) for s, e, sample in taken]


def bag_samples(periods, timeline):
    """Give each still period its load; drop and count those the load changed in."""
    rows, straddling, unknown = [], 0, 0
    for start, end, sample in periods:
        load = timeline.load_during(start, end)
        if load == 'straddles':
            straddling += 1
            continue
        if load is None and not timeline.strict:
            unknown += 1
            continue
        if load is None:
            raise InputError(f'still period at {start:.3f}..{end:.3f} s is not covered by '
                             f'any load from {timeline.source}')
        rows.append((sample, load))
    if not rows:
        raise InputError('no still period with a known, constant load in the bag')
    samples = Samples(np.array([s.stamp for s, _ in rows]),
                      np.array([load[0] for _, load in rows], dtype=float),
                      np.array([load[1] for _, load in rows], dtype=float),
                      np.array([s.positions for s, _ in rows]),
                      np.array([s.readings for s, _ in rows]))
    return samples, straddling, unknown


def read_bag_samples(path, joint_names, sensor_names, joint_topic, gauge_topic, gauge_type,
                     loads_path, calibrate_node, still_velocity, still_time, average_window,
                     max_sync_error, rule):
    """Go the whole way from a bag file to calibration samples (rule: the SegmentRule)."""
    joints, gauges, events, drops = read_streams(path, joint_names, sensor_names, joint_topic,
                                                 gauge_topic, gauge_type)
    if loads_path:
        timeline = segments_timeline(loads_path)
    elif events:
        timeline = parameter_events_timeline(events, calibrate_node, joints[-1][0])
    else:
        raise InputError(f'bag {path} has no {PARAMETER_EVENTS_TOPIC} to take the loads from: '
                         'give --loads loads.yaml')
    periods = still_samples(joints, gauges, still_velocity, still_time, average_window,
                            max_sync_error, rule)
    samples, straddling, unknown = bag_samples(periods, timeline)
    return BagSamples(samples, len(periods), straddling, unknown, drops)


def session_records(path, topic=None):
    """
    Read the estimator node's ~/session records of a bag, in the order it published them.

    topic: the session topic; None: the one DiagnosticArray topic ending in /session. -> []
    when the bag has none (recorded without the node, or by an older one).
    """
    reader = _open(path)
    try:
        conns = [c for c in reader.connections if c.msgtype == DIAGNOSTIC_ARRAY_TYPE
                 and (c.topic == topic if topic else c.topic.endswith(SESSION_TOPIC_SUFFIX))]
        topics = sorted({c.topic for c in conns})
        if not topics:   # (rosbags reads every connection when given none)
            return []
        if len(topics) > 1:
            raise InputError(f'bag {path} has the sessions of {len(topics)} estimators '
                             f'({", ".join(topics)}): give --session-topic')
        records = []
        for conn, _, raw in reader.messages(connections=conns):
            for status in reader.deserialize(raw, conn.msgtype).status:
                if status.name == SESSION_STATUS:
                    records.append(record_of([(v.key, v.value) for v in status.values]))
    finally:
        reader.close()
    return records
