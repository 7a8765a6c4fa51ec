"""
What the published wrench was computed with besides the inputs, so that a recording replays.

A SessionState holds the calibration file's hash, the robot's fingerprint, the estimator's
options, the pipeline's settings, the payload and the zero offsets. The estimator node
publishes the whole state, latched, at start and after every change (~/zero, a payload, a
parameter), as a SessionRecord: the state and the stamp of the last gauge sample computed
before the change. A replay (`estimate --bag`) applies it right before the first sample
after that stamp, so a recording gives back /ee_wrench and /ee_wrench_filtered stamp by
stamp. On the wire it is text key/value pairs (a DiagnosticStatus's), each float as its
repr, which reads back to the same bits.
"""
from dataclasses import dataclass, field, fields, is_dataclass, replace
import math

from torque_calib_ros.core.contact.payload import Payload
from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.session.settings import EstimatorOptions, Settings

AFTER_KEY = 'after_stamp'
REASON_KEY = 'reason'
# The estimator node's ~/session topic: a DiagnosticArray whose one status, by this name,
# carries the record's pairs as its values.
SESSION_TOPIC_SUFFIX = '/session'
SESSION_STATUS = 'estimator session'


@dataclass
class SessionState:
    """Everything besides the inputs that sets the published wrench."""

    calibration_sha256: str = ''
    robot_fingerprint: str = ''
    options: EstimatorOptions = field(default_factory=EstimatorOptions)
    settings: Settings = field(default_factory=Settings)
    payload: Payload = field(default_factory=Payload)
    zero_offsets: tuple = ()   # gauge units, per usable sensor, from the calibration's biases


@dataclass
class SessionRecord:
    """A state, and the stamp of the last gauge sample computed before it (None: from start)."""

    after: float
    reason: str
    state: SessionState


def _text(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, tuple):
        return ' '.join(repr(float(v)) for v in value)
    return str(value)


def _flat(obj, prefix=''):
    for f in fields(obj):
        value = getattr(obj, f.name)
        if is_dataclass(value):
            yield from _flat(value, f'{prefix}{f.name}.')
        else:
            yield f'{prefix}{f.name}', _text(value)


def record_pairs(record):
    """-> [(key, text)] of a SessionRecord: its state's every field, the stamp, the reason."""
    after = 'none' if record.after is None else repr(float(record.after))
    return [(AFTER_KEY, after), (REASON_KEY, record.reason)] + list(_flat(record.state))


def _value(template, text, key):
    try:
        if isinstance(template, bool):
            if text not in ('true', 'false'):
                raise ValueError(text)
            return text == 'true'
        if isinstance(template, int):
            return int(text)
        if isinstance(template, float):
            return float(text)
        if isinstance(template, tuple):
            return tuple(float(v) for v in text.split())
    except ValueError:
        raise InputError(f'session record: {key} = {text!r} is not a '
                         f'{type(template).__name__}') from None
    return text


def _filled(template, values, prefix=''):
    changes = {}
    for f in fields(template):
        key, value = f'{prefix}{f.name}', getattr(template, f.name)
        if is_dataclass(value):
            changes[f.name] = _filled(value, values, key + '.')
        elif key in values:
            changes[f.name] = _value(value, values[key], key)
    return replace(template, **changes)


def record_of(pairs):
    """Read a SessionRecord back from its (key, text) pairs; one-line InputError if broken."""
    values = dict(pairs)
    if AFTER_KEY not in values:
        raise InputError(f'session record without {AFTER_KEY}: not a record of this package')
    after = values[AFTER_KEY]
    after = None if after == 'none' else _value(0.0, after, AFTER_KEY)
    if after is not None and not math.isfinite(after):
        raise InputError(f'session record: {AFTER_KEY} {after!r} is not finite')
    return SessionRecord(after, values.get(REASON_KEY, ''),
                         _filled(SessionState(), values))
