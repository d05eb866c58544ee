"""Fuzzed input for the subscriptions of the pp nodes (a fuzz test per node).

Plain Python over the rclpy message classes, no node: a :class:`Fuzzer` (one seed: a run
is reproducible, up to the padding bytes of the serializations raw CDR is mutated from,
which CDR leaves unspecified) yields, for the input topics of a node (:data:`TOPICS`),
``(kind, topic, payload)`` where payload is a message or bytes to publish as raw CDR. The
kinds:

  valid    a valid message of the node's normal stream (real work for it)
  field    a valid message with one field broken: NaN, Inf, huge, negative or zero floats,
           extreme integers, odd strings (empty, long, not a camera of the rig, not UTF-8
           safe), a fixed array with a bad entry, a sequence emptied, made long or given a
           bad element; for images a wrong encoding, size, step or data length
  stamp    stamp chaos: the far future (sec = 2**31-1), zero, the far past, nanosec >= 1e9,
           backwards, a duplicate of the previous stamp, a jump of days
  extreme  every float field of the message extreme at once
  raw      bytes as raw CDR: random, or a valid message's serialization truncated,
           extended or with bytes flipped (never empty: with Fast DDS one zero-length
           payload stops every reliable subscription of the topic for good, see
           pp_common.ros_checked)

The good input each node must still answer after the fuzz is made here too
(:func:`ball_image`, :func:`detections`, :func:`prediction`).
"""

import math
import random
from typing import Callable, Iterator, List, Optional, Sequence, Tuple

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image

from pp_common.stamps import to_time
from pp_msgs.msg import BallDetection, BallState, PredictedTrajectory

#: the input topics of each node fuzzed (relative names, the nodes' defaults), with the
#: share of the messages that goes to each
TOPICS = {
    'detector': (('image_raw', Image, 1.0),),
    'fusion': (('ball/detections', BallDetection, 1.0),),
    'predictor': (('ball/state', BallState, 1.0),),
    'planner': (('ball/prediction', PredictedTrajectory, 0.9),
                ('racket/target', PointStamped, 0.1)),
    'recorder': (('ball/state', BallState, 1.0),),
}
#: the share of each kind
KIND_SHARES = (('valid', 0.2), ('field', 0.4), ('stamp', 0.15), ('extreme', 0.1),
               ('raw', 0.15))
#: the fuzzed images: small, so that 10,000 go fast
IMAGE_SIZE = (64, 48)
#: what the default detector finds: its ball colour (DetectorConfig.ball_bgr) on grey-green
BALL_BGR = (0, 115, 250)
BACKGROUND_BGR = (40, 60, 50)
BALL_RADIUS_PX = 5
ENCODINGS = ('bgr8', 'rgb8', 'mono8', 'bayer_rggb8', 'bayer_bggr8', 'bayer_gbrg8',
             'bayer_grbg8')
BAD_ENCODINGS = ('', 'yuv422', 'BGR8', '16UC1', 'bayer_rggb16', 'rgba8', '32FC1', 'jpeg',
                 'bgr8 ', '\u00e9ncoding')
INT32_MAX = 2 ** 31 - 1
_INT_BOUNDS = {'octet': (0, 255), 'uint8': (0, 255), 'int8': (-128, 127),
               'uint16': (0, 2 ** 16 - 1), 'int16': (-2 ** 15, 2 ** 15 - 1),
               'uint32': (0, 2 ** 32 - 1), 'int32': (-2 ** 31, INT32_MAX),
               'uint64': (0, 2 ** 64 - 1), 'int64': (-2 ** 63, 2 ** 63 - 1)}
_FLOAT32_MAX = 3.4e38
_STRINGS = ('', ' ', 'x' * 4096, 'table ', 'map', 'cam_nosuch_optical', 'kamera_\u043a',
            '\ufffd\ufffd', 'a\nb', '../../etc', 'CAM_LEFT_OPTICAL')

Payload = object        #: a message or bytes (raw CDR)


def bad_float(rng: random.Random, float32: bool = False) -> float:
    """NaN, an infinity, a huge, tiny, negative or zero value."""
    big = _FLOAT32_MAX if float32 else 1e300
    return rng.choice([math.nan, math.inf, -math.inf, big, -big, -1.0, 0.0, -0.0,
                       5e-324 if not float32 else 1e-45, 1e9, -1e9, 1e-9])


def _int_value(rng: random.Random, type_str: str) -> int:
    lo, hi = _INT_BOUNDS[type_str]
    return rng.choice([lo, hi, 0, 1, hi // 2 + 1, rng.randint(lo, hi)])


def leaves(msg, prefix: Tuple[str, ...] = ()) -> Iterator[Tuple[Tuple[str, ...], str]]:
    """(path, type string) of every non-message field of ``msg``, nested ones too."""
    for name, type_str in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if hasattr(value, 'get_fields_and_field_types'):
            yield from leaves(value, prefix + (name,))
        else:
            yield prefix + (name,), type_str


def _parent(msg, path):
    for name in path[:-1]:
        msg = getattr(msg, name)
    return msg


def _message_class(type_str: str):
    pkg, _, cls = type_str.rpartition('/')
    module = __import__(f'{pkg.split("/")[0]}.msg', fromlist=[cls])
    return getattr(module, cls)


def broken_value(rng: random.Random, type_str: str, current):
    """A bad value of a field of type ``type_str`` (``current``: its value now)."""
    base = type_str.split('[')[0]
    if type_str.startswith('sequence<'):
        inner = type_str[len('sequence<'):-1]
        items = list(current)
        choice = rng.randrange(3)
        if choice == 0 or not items and inner not in _INT_BOUNDS and '/' not in inner:
            return []
        if choice == 1:
            if '/' in inner:
                return [_message_class(inner)() for _ in range(rng.choice([100, 500]))]
            return [broken_value(rng, inner, None) for _ in range(rng.choice([100, 500]))]
        if not items:
            return [broken_value(rng, inner, None)]
        k = rng.randrange(len(items))
        if '/' in inner:
            item = items[k]
            path, leaf_type = rng.choice(list(leaves(item)))
            setattr(_parent(item, path), path[-1],
                    broken_value(rng, leaf_type, getattr(_parent(item, path), path[-1])))
        else:
            items[k] = broken_value(rng, inner, items[k])
        return items
    if '[' in type_str:                                    # a fixed array
        items = list(current)
        items[rng.randrange(len(items))] = broken_value(rng, base, None)
        return items
    if base in ('double', 'float'):
        return bad_float(rng, float32=base == 'float')
    if base == 'boolean':
        return not current if current is not None else True
    if base in _INT_BOUNDS:
        return _int_value(rng, base)
    if base == 'string':
        return rng.choice(_STRINGS)
    raise ValueError(f'no broken value for a field of type {type_str}')


def break_field(rng: random.Random, msg, skip: Sequence[str] = ()) -> str:
    """Break one field of ``msg`` (not one whose path starts with a name in ``skip``);
    returns its dotted path."""
    fields = [(p, t) for p, t in leaves(msg) if p[0] not in skip]
    for _ in range(20):
        path, type_str = rng.choice(fields)
        parent = _parent(msg, path)
        try:
            setattr(parent, path[-1], broken_value(rng, type_str, getattr(parent, path[-1])))
            return '.'.join(path)
        except (AssertionError, TypeError, ValueError):
            continue            # a value the message class refuses: not sendable, try again
    return ''


def make_extreme(rng: random.Random, msg) -> None:
    """Every float field of ``msg`` (fixed arrays too) extreme at once."""
    for path, type_str in leaves(msg):
        base = type_str.split('[')[0]
        if base not in ('double', 'float') or type_str.startswith('sequence<'):
            continue
        parent = _parent(msg, path)
        f32 = base == 'float'
        if '[' in type_str:
            setattr(parent, path[-1], [bad_float(rng, f32) for _ in getattr(parent, path[-1])])
        else:
            setattr(parent, path[-1], bad_float(rng, f32))


def raw_bytes(rng: random.Random, valid: Optional[bytes]) -> bytes:
    """Random bytes, or ``valid`` (a serialized message) truncated, extended or with bytes
    flipped; at least one byte."""
    choice = rng.randrange(5) if valid else 0
    if choice == 0:
        return bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 256)))
    if choice == 1:
        return valid[:rng.randrange(1, len(valid))]
    if choice == 2:
        return valid + bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 64)))
    if choice == 3:
        return valid[:4] + bytes(rng.getrandbits(8) for _ in range(len(valid) - 4))
    out = bytearray(valid)
    for _ in range(rng.randint(1, 8)):
        out[rng.randrange(len(out))] = rng.getrandbits(8)
    return bytes(out)


def ball_image(u: float, v: float, encoding: str = 'bgr8', size=IMAGE_SIZE) -> Image:
    """A small frame with the default detector's ball centred at pixel (u, v)."""
    import cv2
    w, h = size
    img = np.full((h, w, 3), BACKGROUND_BGR, np.uint8)
    cv2.circle(img, (int(round(u * 16)), int(round(v * 16))), BALL_RADIUS_PX * 16, BALL_BGR,
               -1, lineType=cv2.LINE_AA, shift=4)
    from pp_vision.images import from_bgr
    img = from_bgr(img, encoding)
    msg = Image(height=h, width=w, encoding=encoding, step=img.shape[1] * (
        3 if img.ndim == 3 else 1))
    msg.data = img.tobytes()
    return msg


def detections(rig, stamp: float, p) -> List[BallDetection]:
    """The BallDetection of each camera of ``rig`` seeing a ball at ``p`` (3,) at ``stamp``."""
    out = []
    for cam in rig.cameras.values():
        msg = BallDetection(found=bool(cam.in_view(np.asarray(p)[None])[0]))
        msg.header.stamp = to_time(stamp)
        msg.header.frame_id = cam.frame_id
        if msg.found:
            msg.u, msg.v = map(float, cam.project(np.asarray(p)[None])[0])
        out.append(msg)
    return out


def flight(t) -> np.ndarray:
    """A drag-free incoming ball at times ``t`` (N,) [s] from its start, (N, 3) [m]."""
    t = np.asarray(t, dtype=float)[:, None]
    return (np.array([2.6, 0.2, 0.3]) + np.array([-5.0, -0.3, 0.8]) * t
            + 0.5 * np.array([0.0, 0.0, -9.81]) * t * t)


def prediction(now: float, tid: int, hit=(0.35, 0.0, 0.3), ahead: float = 0.5,
               velocity=(-5.0, 0.0, -0.5)) -> PredictedTrajectory:
    """A prediction stamped ``now`` [s] of a strike ``ahead`` s later at ``hit``."""
    msg = PredictedTrajectory(trajectory_id=tid, predictor='fuzz', observations_used=10,
                              strike_valid=True, strike_plane_x=float(hit[0]))
    msg.header.stamp = to_time(now)
    msg.header.frame_id = 'table'
    msg.strike_time = to_time(now + ahead)
    msg.strike_point.x, msg.strike_point.y, msg.strike_point.z = map(float, hit)
    v = msg.strike_velocity
    v.x, v.y, v.z = map(float, velocity)
    return msg


class Fuzzer:
    """Seeded fuzzed input for a node: :meth:`messages`."""

    def __init__(self, seed: int = 0, rig=None, kinds=KIND_SHARES):
        """``rig``: the fusion node's camera rig (its frame ids and image sizes);
        ``kinds``: (kind, share) pairs."""
        self.rng = random.Random(seed)
        self.kinds = tuple(kinds)
        self.rig = rig
        self.t = 1000.0                     # [s] the stream's clock
        self.last = to_time(self.t)
        self.tid = 0

    def messages(self, node: str, n: int, now: Callable[[], float] = None
                 ) -> Iterator[Tuple[str, str, Payload]]:
        """``n`` fuzzed (kind, topic, payload) for ``node`` (a key of :data:`TOPICS`);
        ``now()`` [s]: the node's clock, for the planner's predictions."""
        topics = TOPICS[node]
        kinds, shares = zip(*self.kinds)
        for _ in range(n):
            topic, cls, _ = self.rng.choices(topics, [s for _, _, s in topics])[0]
            kind = self.rng.choices(kinds, shares)[0]
            yield kind, topic, self.payload(cls, kind, now)

    def payload(self, cls, kind: str, now: Callable[[], float] = None) -> Payload:
        """One message of type ``cls`` of ``kind``, or bytes for ``raw``."""
        rng = self.rng
        msg = self.valid(cls, now)
        if kind == 'raw':
            return raw_bytes(rng, serialize_message(msg) if rng.random() < 0.8 else None)
        if kind == 'field':
            if cls is Image and rng.random() < 0.5:
                self._break_image(msg)
            else:
                break_field(rng, msg, skip=('data',))
        elif kind == 'stamp':
            msg.header.stamp = self.chaos_stamp()
            if cls is PredictedTrajectory and rng.random() < 0.5:
                msg.strike_time = self.chaos_stamp()
        elif kind == 'extreme':
            make_extreme(rng, msg)
        self.last = msg.header.stamp
        return msg

    def chaos_stamp(self):
        """A stamp from chaos: far future, zero, far past, a bad nanosec, backwards, a
        duplicate, days ahead."""
        rng, last = self.rng, self.last
        t = type(last)
        kind = rng.randrange(7)
        if kind == 0:
            return t(sec=INT32_MAX, nanosec=rng.randrange(10 ** 9))
        if kind == 1:
            return t(sec=0, nanosec=0)
        if kind == 2:
            return t(sec=rng.choice([-2 ** 31, -1, -rng.randrange(1, INT32_MAX)]),
                     nanosec=rng.randrange(10 ** 9))
        if kind == 3:
            return t(sec=last.sec, nanosec=rng.choice([10 ** 9, 2 ** 32 - 1]))
        if kind == 4:
            return to_time(max(0.0, self.t - rng.choice([1e-3, 0.05, 1.0, 100.0])))
        if kind == 5:
            return t(sec=last.sec, nanosec=last.nanosec)
        return to_time(self.t + rng.choice([86400.0, 1e6]))

    def valid(self, cls, now: Callable[[], float] = None):
        """A valid message of the stream of type ``cls``."""
        rng = self.rng
        self.t += rng.uniform(0.0, 0.01)
        if rng.random() < 0.02:
            self.tid += 1
        if cls is Image:
            w, h = IMAGE_SIZE
            msg = ball_image(rng.uniform(0, w), rng.uniform(0, h),
                             'bgr8' if rng.random() < 0.5 else rng.choice(ENCODINGS))
            msg.header.frame_id = 'cam_left_optical'
        elif cls is BallDetection:
            msg = self._detection()
        elif cls is BallState:
            msg = BallState(trajectory_id=self.tid % 5)
            p = flight([self.t % 0.5])[0] + [rng.gauss(0, 0.01) for _ in range(3)]
            msg.position.x, msg.position.y, msg.position.z = map(float, p)
            msg.header.frame_id = 'table'
            if rng.random() < 0.3:
                msg.position_covariance = [1e-6, 0, 0, 0, 1e-6, 0, 0, 0, 1e-6]
                msg.cameras = ['cam_left', 'cam_right']
        elif cls is PredictedTrajectory:
            t0 = now() if now is not None else self.t
            msg = prediction(t0 - rng.uniform(0.0, 0.05), self.tid % 5,
                             hit=(rng.uniform(-0.2, 0.8), rng.uniform(-0.9, 0.9),
                                  rng.uniform(0.0, 0.8)),
                             ahead=rng.uniform(0.0, 1.0))
            if rng.random() < 0.3:
                msg.sample_times = [0.4, 0.45, 0.5]
                msg.velocities = [c for z in (0.0, -0.5, -1.0) for c in (-5.0, 0.0, z)]
        elif cls is PointStamped:
            msg = PointStamped()
            msg.header.frame_id = 'table'
            if rng.random() < 0.5:
                msg.point.x, msg.point.y = rng.uniform(1.5, 2.7), rng.uniform(-0.7, 0.7)
            else:
                msg.point.x = math.nan              # clears the override
        else:
            raise ValueError(f'no valid messages of {cls.__name__}')
        if cls is not PredictedTrajectory:
            msg.header.stamp = to_time(self.t)
        return msg

    def _detection(self) -> BallDetection:
        rng = self.rng
        msg = BallDetection(found=rng.random() < 0.7, frame_index=rng.randrange(10 ** 6))
        msg.header.frame_id = 'cam_left_optical'
        if self.rig is not None:
            cam = rng.choice(list(self.rig.cameras.values()))
            msg.header.frame_id = cam.frame_id
            p = flight([self.t % 0.5])[0]
            if rng.random() < 0.5 and cam.in_view(p[None])[0]:
                msg.u, msg.v = map(float, cam.project(p[None])[0])
            else:
                msg.u, msg.v = rng.uniform(0, 1280), rng.uniform(0, 1024)
        msg.radius, msg.score = rng.uniform(2.0, 10.0), rng.uniform(0.0, 1.0)
        return msg

    def _break_image(self, msg: Image) -> None:
        """A wrong encoding, size, step or data length."""
        rng = self.rng
        kind = rng.randrange(7)
        if kind == 6:                       # noise: every pixel at random
            msg.data = bytes(rng.getrandbits(8) for _ in range(64)) * (len(msg.data) // 64)
        elif kind == 0:
            msg.encoding = rng.choice(BAD_ENCODINGS)
        elif kind == 1:
            msg.width = _int_value(rng, 'uint32')
        elif kind == 2:
            msg.height = rng.choice([0, 1, 3, 47, 49, 2 ** 32 - 1])
        elif kind == 3:
            msg.step = rng.choice([0, 1, msg.step - 1, msg.step + 1, 2 ** 32 - 1])
        elif kind == 4:
            data = bytes(msg.data)
            msg.data = data[:rng.randrange(len(data))] if rng.random() < 0.7 else (
                data + b'\x00' * rng.randint(1, 1000))
        else:                               # a consistent but odd shape
            w, h = rng.choice([(1, 1), (2, 2), (1, 5000), (5000, 1), (3, 3), (65, 49)])
            msg.width, msg.height, msg.step = w, h, w * (3 if msg.encoding in (
                'bgr8', 'rgb8') else 1)
            msg.data = bytes(rng.getrandbits(8) for _ in range(min(msg.step * h, 64))) * (
                msg.step * h // 64) + b'\x00' * (msg.step * h % 64)
