"""`pp bench msgs`: what rclpy's own serializer costs per pp_msgs message type.

For every message of pp_msgs (the installed definitions, whatever their contract version)
a realistic message is filled, then ``serialize_message`` and ``deserialize_message`` are
timed together, one round trip at a time, ``reps`` times after ``warmup`` untimed ones;
the figures are the median and the 99th percentile of serialize, deserialize and their
sum [us], and the serialized size [bytes]. That is what every publish and every take of a
typed subscription costs the node in Python (a raw subscription skips the deserialize).

Filling: the fields are found from the generated classes (``SLOT_TYPES``), so the bench
measures any definition without knowing it: a sequence of messages
(``geometry_msgs/Point[]``) gets ``samples`` elements; a ``float64[]`` gets ``samples``
values when its name says it is one number per sample (times, weights, scores, ...), 9 per
sample for a covariance and otherwise 3 per sample (a flat x0 y0 z0 x1 ... array); a fixed
array is filled to its size, a string with text of a realistic length, every flag set
(every optional field given), every number non-zero and seeded. A 120-sample trajectory
is what the predictor publishes for a flight of 0.6 s at its 5 ms step.
"""

import array
import importlib
import math
import random
import statistics
import struct
import time
from typing import Callable, Dict, List, Optional, Sequence

#: the message types measured (pp_msgs/msg/NAME)
MESSAGES = ('BallDetection', 'BallState', 'PredictedTrajectory', 'StrikeGoal',
            'RefereeResult')
#: words in a float sequence's name that make it one value per sample
PER_SAMPLE_WORDS = ('time', 'stamp', 'weight', 'score', 'radius', 'prob', 'sigma', 'error',
                    'latenc')
_FLOATS = ('float', 'double', 'long double')
_INT_RANGES = {'int8': (-100, 100), 'uint8': (1, 5), 'char': (1, 120), 'octet': (1, 255),
               'int16': (-30000, 30000), 'uint16': (1, 60000), 'int32': (-2 ** 30, 2 ** 30),
               'uint32': (1, 2 ** 31), 'int64': (-2 ** 60, 2 ** 60), 'uint64': (1, 2 ** 62)}
_TEXT = {'frame_id': 'table', 'predictor': 'physics/ekf', 'planner': 'cascade',
         'detail': 'returned: landed on the opponent half 0.12 m from the target',
         'reason': 'joint 3 velocity limit exceeded by 0.42 rad/s'}
_TEXT_LISTS = {'cameras': ['cam_left_optical', 'cam_right_optical', 'cam_top_optical']}


class Filler:
    """Realistic, seeded values for every field of a message (see the module doc)."""

    def __init__(self, samples: int = 120, seed: int = 1):
        self.samples = int(samples)
        self.rng = random.Random(seed)
        #: message type -> {sequence field: 'type x length'}, for the report
        self.layout: Dict[str, Dict[str, str]] = {}

    def _basic(self, typename: str, name: str):
        rng = self.rng
        if typename == 'boolean':
            return True
        if typename in _FLOATS:
            v = rng.uniform(-3.0, 3.0) or 0.5
            if typename == 'float':      # a float32 that survives the round trip exactly
                v = struct.unpack('f', struct.pack('f', v))[0]
            return v
        if name == 'sec':
            return 1_700_000_000 + rng.randrange(100_000)
        if name == 'nanosec':
            return rng.randrange(1_000_000_000)
        lo, hi = _INT_RANGES[typename]
        return rng.randint(lo, hi)

    def _float_count(self, name: str) -> int:
        lname = name.lower()
        if 'cov' in lname:
            return 9 * self.samples
        if any(w in lname for w in PER_SAMPLE_WORDS):
            return self.samples
        return 3 * self.samples

    def value(self, slot, name: str):
        """A value for a field of rosidl type ``slot`` named ``name``."""
        from rosidl_parser.definition import (AbstractNestedType, AbstractSequence,
                                              AbstractGenericString, Array, BasicType,
                                              NamespacedType)
        if isinstance(slot, AbstractNestedType):
            inner = slot.value_type
            if isinstance(inner, AbstractGenericString):
                return list(_TEXT_LISTS.get(name, [f'{name}_{i}' for i in range(3)]))
            if isinstance(slot, Array):
                size = slot.size
            elif isinstance(inner, BasicType) and inner.typename in _FLOATS:
                size = self._float_count(name)
            else:
                size = self.samples
            if isinstance(slot, AbstractSequence) and getattr(slot, 'maximum_size', None):
                size = min(size, slot.maximum_size)
            if isinstance(inner, BasicType):
                values = [self._basic(inner.typename, name) for _ in range(size)]
                if inner.typename in _FLOATS and isinstance(slot, AbstractSequence):
                    return array.array('f' if inner.typename == 'float' else 'd', values)
                return values
            return [self.value(inner, name) for _ in range(size)]
        if isinstance(slot, BasicType):
            return self._basic(slot.typename, name)
        if isinstance(slot, AbstractGenericString):
            return _TEXT.get(name, f'{name}_value')
        if isinstance(slot, NamespacedType):
            cls = getattr(importlib.import_module('.'.join(slot.namespaces)), slot.name)
            return self.message(cls)
        raise ValueError(f'cannot fill field {name}: {slot!r}')

    def message(self, cls):
        """An instance of message class ``cls`` with every field filled."""
        from rosidl_parser.definition import AbstractNestedType
        msg = cls()
        layout = {}
        for (name, type_str), slot in zip(cls.get_fields_and_field_types().items(),
                                          cls.SLOT_TYPES):
            value = self.value(slot, name)
            setattr(msg, name, value)
            if isinstance(slot, AbstractNestedType):
                layout[name] = f'{type_str} x {len(value)}'
        if cls.__name__ == 'Quaternion':                      # a unit quaternion
            norm = math.sqrt(msg.x ** 2 + msg.y ** 2 + msg.z ** 2 + msg.w ** 2)
            msg.x, msg.y, msg.z, msg.w = (c / norm for c in (msg.x, msg.y, msg.z, msg.w))
        self.layout.setdefault(f'{cls.__module__.split(".")[0]}/{cls.__name__}', layout)
        return msg


def percentile(values: Sequence[float], q: float) -> float:
    """The nearest-rank ``q`` quantile (0 < q <= 1) of ``values``."""
    s = sorted(values)
    return s[min(len(s) - 1, max(0, int(math.ceil(q * len(s))) - 1))]


def _stats(values: List[float]) -> Dict[str, float]:
    return {'median': statistics.median(values), 'p99': percentile(values, 0.99)}


def measure(cls, filler: Filler, reps: int, warmup: int,
            clock: Callable[[], int] = time.perf_counter_ns) -> Dict[str, object]:
    """The serialize, deserialize and round-trip times [us] of one filled ``cls``; the
    round trip is checked to give the message back."""
    from rclpy.serialization import deserialize_message, serialize_message
    msg = filler.message(cls)
    data = serialize_message(msg)
    if deserialize_message(data, cls) != msg:
        raise AssertionError(f'{cls.__name__}: the round trip changed the message')
    for _ in range(warmup):
        deserialize_message(serialize_message(msg), cls)
    ser, de, total = [], [], []
    for _ in range(reps):
        t0 = clock()
        raw = serialize_message(msg)
        t1 = clock()
        deserialize_message(raw, cls)
        t2 = clock()
        ser.append((t1 - t0) * 1e-3)
        de.append((t2 - t1) * 1e-3)
        total.append((t2 - t0) * 1e-3)
    name = f'{cls.__module__.split(".")[0]}/{cls.__name__}'
    return {'type': f'pp_msgs/msg/{cls.__name__}', 'size_bytes': len(data),
            'serialize_us': _stats(ser), 'deserialize_us': _stats(de),
            'total_us': {**_stats(total), 'mean': statistics.fmean(total),
                         'min': min(total)},
            'sequence_lengths': filler.layout.get(name, {})}


def bench_msgs(reps: int = 2000, warmup: int = 200, samples: int = 120, seed: int = 1,
               names: Optional[Sequence[str]] = None) -> Dict[str, object]:
    """The figures of :func:`measure` for every message of ``names`` (default
    :data:`MESSAGES`), each filled by its own :class:`Filler` of ``seed``."""
    import sys
    mod = importlib.import_module('pp_msgs.msg')
    out = []
    for name in names or MESSAGES:
        out.append(measure(getattr(mod, name), Filler(samples, seed), reps, warmup))
    return {'reps': int(reps), 'warmup': int(warmup), 'samples': int(samples),
            'seed': int(seed), 'pp_msgs_version': _pp_msgs_version(),
            'python': sys.version.split()[0], 'messages': out}


def _pp_msgs_version() -> Optional[str]:
    """The installed pp_msgs package version (its package.xml), or None."""
    import re
    from pathlib import Path
    try:
        from ament_index_python.packages import get_package_share_directory
        xml = Path(get_package_share_directory('pp_msgs')) / 'package.xml'
        m = re.search(r'<version>([^<]+)</version>', xml.read_text(encoding='utf-8'))
        return m.group(1) if m else None
    except Exception:            # no ament index, no share folder: the version is unknown
        return None


def format_msgs(res: Dict[str, object]) -> str:
    """The table of a :func:`bench_msgs` result, in markdown."""
    lines = [f'rclpy serialize_message + deserialize_message (pp_msgs '
             f'{res.get("pp_msgs_version") or "?"}), {res["reps"]} round trips after '
             f'{res["warmup"]} untimed, {res["samples"]}-sample trajectory; times [us]', '',
             '| message | bytes | serialize p50 | serialize p99 | deserialize p50 | '
             'deserialize p99 | total p50 | total p99 |',
             '|---|---|---|---|---|---|---|---|']
    for r in res['messages']:
        s, d, t = r['serialize_us'], r['deserialize_us'], r['total_us']
        lines.append(f'| {r["type"].split("/")[-1]} | {r["size_bytes"]} | '
                     f'{s["median"]:.1f} | {s["p99"]:.1f} | {d["median"]:.1f} | '
                     f'{d["p99"]:.1f} | {t["median"]:.1f} | {t["p99"]:.1f} |')
    lines.append('')
    for r in res['messages']:
        if r['sequence_lengths']:
            lines.append(f'{r["type"].split("/")[-1]}: ' + ', '.join(
                f'{k} {v}' for k, v in r['sequence_lengths'].items()))
    return '\n'.join(lines)
