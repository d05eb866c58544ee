"""Authenticated strike goals: who may command the robot (no rclpy).

A planner given a key signs every goal it publishes (:class:`GoalSigner`); a guard beside
the robot driver forwards only goals that verify, are fresh and are newer than the last it
accepted (:class:`GoalVerifier`, :class:`GoalGuard`). The goal is duck-typed as a
pp_msgs/StrikeGoal (attribute access only), so the rclpy message and a plain object work
alike. docs/NETWORK.md ("Who may command the robot") says what this protects against and
what it does not; docs/MESSAGES.md gives the encoding for a driver in another language.

**The signature** is HMAC-SHA256(key, :func:`goal_digest_input` (goal)): 32 bytes in
``signature``, over every other field of the goal, ``auth_counter`` and ``key_id``
included.

**The canonical encoding** (:func:`goal_digest_input`) never uses the CDR bytes, which
depend on the middleware's alignment: it is the string :data:`DOMAIN`, then every field of
:data:`SIGNED_FIELDS` in that order (the order of StrikeGoal.msg), nested messages field by
field in the order of their own definitions (:data:`NESTED`), each leaf as

* ``boolean``: one byte, 0 or 1;
* ``uint8`` / ``uint32`` / ``int32`` / ``uint64``: 1 / 4 / 4 / 8 bytes, big-endian (two's
  complement for ``int32``);
* ``double`` (float64): the 8 bytes of its IEEE 754 binary64 value, big-endian, as it is
  (no normalisation of -0.0 or NaN);
* ``string``: its UTF-8 bytes' length as a big-endian uint32, then those bytes.

**The counter** (``auth_counter``) makes every signed goal unique, so that a copy is seen
as a replay: a signer starts at its wall clock in microseconds since the epoch when it is
built (``start`` overrides) and adds one per goal. A planner restarted later starts above
every counter it sent before, as long as it sent fewer than a million goals per second on
average and the wall clock was not set back; a guard that was running refuses the goals of
a signer whose counter went back (``replayed``) until its counter passes the last one
accepted, and a restarted guard accepts the first fresh goal of each key. The verifier
keeps the last accepted counter per ``key_id``.

**Freshness**: ``header.stamp`` (the prediction's stamp; a planner's cancel carries its
clock) must be at most ``max_age_s`` before the verifier's clock and at most
``max_ahead_s`` after it (default: ``max_age_s``): on one clock, as a planner's stamps are.

**Key files** (:func:`load_key`, :func:`write_key_file`, ``pp auth keygen``): the key as
hexadecimal text on one line, at least :data:`MIN_KEY_BYTES` bytes; a file that group or
others may read or write is refused (chmod 600), as ssh refuses such a private key. The
key id is the first 8 hex digits of the key's SHA-256 unless given (:func:`key_id_of`).
"""

import hashlib
import hmac
import math
import os
import struct
import time
from operator import attrgetter
from pathlib import Path
from typing import Dict, Iterable, List, Mapping, NamedTuple, Optional, Tuple, Union

from pp_common.faults import FaultLog

#: the fields of pp_msgs/StrikeGoal the signature covers, with their ROS types, in the
#: order of StrikeGoal.msg: every field but ``signature`` (a test holds it against the
#: generated class, so that a field added to the message is noticed)
SIGNED_FIELDS: Tuple[Tuple[str, str], ...] = (
    ('header', 'std_msgs/Header'),
    ('trajectory_id', 'uint32'),
    ('goal_id', 'uint32'),
    ('planner', 'string'),
    ('status', 'uint8'),
    ('reason', 'string'),
    ('strike_valid', 'boolean'),
    ('hit_time', 'builtin_interfaces/Time'),
    ('deadline', 'builtin_interfaces/Time'),
    ('hit_point', 'geometry_msgs/Point'),
    ('ball_velocity', 'geometry_msgs/Vector3'),
    ('target_point', 'geometry_msgs/Point'),
    ('racket_pose', 'geometry_msgs/Pose'),
    ('racket_velocity', 'geometry_msgs/Vector3'),
    ('racket_angular_velocity', 'geometry_msgs/Vector3'),
    ('predicted_landing_valid', 'boolean'),
    ('predicted_landing_point', 'geometry_msgs/Point'),
    ('auth_counter', 'uint64'),
    ('key_id', 'string'),
)
#: the field that holds the signature (not encoded)
SIGNATURE_FIELD = 'signature'
#: the fields of the nested message types, in the order of their definitions
NESTED: Dict[str, Tuple[Tuple[str, str], ...]] = {
    'std_msgs/Header': (('stamp', 'builtin_interfaces/Time'), ('frame_id', 'string')),
    'builtin_interfaces/Time': (('sec', 'int32'), ('nanosec', 'uint32')),
    'geometry_msgs/Point': (('x', 'double'), ('y', 'double'), ('z', 'double')),
    'geometry_msgs/Vector3': (('x', 'double'), ('y', 'double'), ('z', 'double')),
    'geometry_msgs/Quaternion': (('x', 'double'), ('y', 'double'), ('z', 'double'),
                                 ('w', 'double')),
    'geometry_msgs/Pose': (('position', 'geometry_msgs/Point'),
                           ('orientation', 'geometry_msgs/Quaternion')),
}
#: struct codes of the fixed-width leaves (big-endian: the encoding's '>')
_CODES = {'boolean': '?', 'uint8': 'B', 'int32': 'i', 'uint32': 'I', 'uint64': 'Q',
          'double': 'd'}
#: the first item of the encoding (as a string: length, then bytes): a signature of this
#: encoding is no signature of anything else
DOMAIN = 'pp_msgs/StrikeGoal auth v1'
#: fewest bytes of a key (HMAC-SHA256's block of security: 256 bits)
MIN_KEY_BYTES = 32
#: bytes of a signature (SHA-256)
SIGNATURE_BYTES = 32
#: hex digits of a key id derived from the key
KEY_ID_DIGITS = 8
#: the kinds of refusal, in the order they are checked
REFUSALS = ('unsigned', 'unknown key_id', 'malformed', 'bad signature', 'stale',
            'from the future', 'replayed')


def signed_leaves() -> List[Tuple[str, str]]:
    """(dotted path, leaf type) of every value the encoding holds, in its order."""
    out: List[Tuple[str, str]] = []

    def walk(prefix: str, fields) -> None:
        for name, typ in fields:
            if typ in NESTED:
                walk(f'{prefix}{name}.', NESTED[typ])
            else:
                out.append((prefix + name, typ))
    walk('', SIGNED_FIELDS)
    return out


def _string(text: str, path: str) -> bytes:
    if not isinstance(text, str):
        raise ValueError(f'{path}: a string, not {type(text).__name__}')
    data = text.encode('utf-8')
    return struct.pack('>I', len(data)) + data


def _compile():
    """The encoding as steps: (Struct, getter, paths) for each run of fixed-width leaves,
    (None, getter, path) for a string."""
    steps = []
    run: List[Tuple[str, str]] = []

    def flush():
        if run:
            steps.append((struct.Struct('>' + ''.join(_CODES[t] for _, t in run)),
                          attrgetter(*(p for p, _ in run)), tuple(p for p, _ in run)))
            run.clear()
    for path, typ in signed_leaves():
        if typ == 'string':
            flush()
            steps.append((None, attrgetter(path), path))
        else:
            run.append((path, typ))
    flush()
    return tuple(steps)


_STEPS = _compile()
_PREFIX = _string(DOMAIN, 'DOMAIN')


def goal_digest_input(goal) -> bytes:
    """The canonical bytes of every field of `goal` but its signature (the module doc).
    ValueError names a field whose value the encoding cannot hold (a plain object with a
    number out of its type's range, a string that is no str, a field missing)."""
    parts = [_PREFIX]
    for st, get, paths in _STEPS:
        try:
            if st is None:
                parts.append(_string(get(goal), paths))
            else:
                values = get(goal)
                parts.append(st.pack(*values) if len(paths) > 1 else st.pack(values))
        except (struct.error, AttributeError, TypeError) as exc:
            where = paths if isinstance(paths, str) else ', '.join(paths)
            raise ValueError(f'goal field {where}: {exc}') from exc
    return b''.join(parts)


def check_key(key: bytes) -> bytes:
    """`key` as bytes; ValueError unless it is bytes of at least MIN_KEY_BYTES."""
    if not isinstance(key, (bytes, bytearray)):
        raise ValueError(f'key: bytes, not {type(key).__name__}')
    if len(key) < MIN_KEY_BYTES:
        raise ValueError(f'key: {len(key)} bytes, at least {MIN_KEY_BYTES} needed')
    return bytes(key)


def key_id_of(key: bytes) -> str:
    """The default key id of `key`: the first 8 hex digits of its SHA-256 (a name that
    tells keys apart and gives nothing of the key away)."""
    return hashlib.sha256(bytes(key)).hexdigest()[:KEY_ID_DIGITS]


def _signature(key: bytes, goal) -> bytes:
    return hmac.digest(key, goal_digest_input(goal), 'sha256')


class GoalSigner:
    """Signs goals with one key: counter, key id and HMAC-SHA256 (the module doc)."""

    def __init__(self, key: bytes, key_id: str = '', start: Optional[int] = None) -> None:
        """`key` (at least MIN_KEY_BYTES); `key_id` (default :func:`key_id_of` the key);
        `start`: the first counter (default: the wall clock in microseconds now, so that
        a restarted signer goes on above its last counter). ValueError for a bad one."""
        self._key = check_key(key)
        if not isinstance(key_id, str):
            raise ValueError(f'key_id: a string, not {type(key_id).__name__}')
        self.key_id = key_id or key_id_of(self._key)
        first = time.time_ns() // 1000 if start is None else int(start)
        if not 0 < first < 2 ** 64:
            raise ValueError(f'start: a counter in 1 .. 2^64 - 1, got {first}')
        self._next = first

    @property
    def next_counter(self) -> int:
        """The counter the next goal gets."""
        return self._next

    def sign(self, goal):
        """Set `goal`'s auth_counter (the next one), key_id and signature; return it."""
        goal.auth_counter = self._next
        goal.key_id = self.key_id
        goal.signature = _signature(self._key, goal)
        self._next += 1
        return goal


class Refusal(NamedTuple):
    """Why a goal was refused: its kind (one of REFUSALS) and the reason in full."""

    kind: str
    reason: str


def _stamp_s(goal) -> float:
    s = goal.header.stamp
    return float(s.sec) + float(s.nanosec) * 1e-9


KeySet = Union[Mapping[str, bytes], Iterable[bytes]]


class GoalVerifier:
    """Checks goals against one key or several (rotation), their freshness and counter."""

    def __init__(self, key: Optional[bytes], max_age_s: float, *, key_id: str = '',
                 more_keys: KeySet = (), max_ahead_s: Optional[float] = None) -> None:
        """`key` (key id `key_id`, default :func:`key_id_of`) and `more_keys` (a mapping
        key id -> key, or keys under their default ids) are accepted; a goal's stamp may
        be `max_age_s` [s] old and `max_ahead_s` [s] ahead of the clock (default
        `max_age_s`). ValueError for a bad key, bound or two keys of one id."""
        self._keys: Dict[str, bytes] = {}
        if key is not None:
            self._add(key_id, key)
        items = more_keys.items() if isinstance(more_keys, Mapping) else (
            ('', k) for k in more_keys)
        for kid, k in items:
            self._add(kid, k)
        if not self._keys:
            raise ValueError('keys: at least one key is needed')
        ahead = max_age_s if max_ahead_s is None else max_ahead_s
        for name, v in (('max_age_s', max_age_s), ('max_ahead_s', ahead)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f'{name}: a finite number >= 0 [s], got {v!r}')
        self.max_age_s, self.max_ahead_s = float(max_age_s), float(ahead)
        #: key id -> the counter of the last goal accepted with it
        self.last_accepted: Dict[str, int] = {}

    @classmethod
    def with_keys(cls, keys: KeySet, max_age_s: float,
                  max_ahead_s: Optional[float] = None) -> 'GoalVerifier':
        """A verifier of several keys (a mapping key id -> key, or keys under their
        default ids): the keys of a rotation, old and new, at once."""
        return cls(None, max_age_s, more_keys=keys, max_ahead_s=max_ahead_s)

    def _add(self, key_id: str, key: bytes) -> None:
        key = check_key(key)
        kid = key_id or key_id_of(key)
        if kid in self._keys:
            raise ValueError(f'key_id {kid!r}: given twice')
        self._keys[kid] = key

    @property
    def key_ids(self) -> Tuple[str, ...]:
        """The ids of the keys accepted."""
        return tuple(self._keys)

    def refusal(self, goal, now_s: float) -> Optional[Refusal]:
        """Why `goal` is to be refused at `now_s` [s, the verifier's clock], or None: it is
        signed with a known key, untouched, fresh and newer than the last accepted. The
        checks in the order of REFUSALS; nothing is recorded."""
        if not math.isfinite(now_s):
            raise ValueError(f'now_s: a finite time [s], got {now_s!r}')
        sig = bytes(goal.signature)
        if not sig:
            return Refusal('unsigned', 'unsigned')
        key = self._keys.get(goal.key_id)
        if key is None:
            return Refusal('unknown key_id', f'unknown key_id {goal.key_id!r} (known: '
                                             f'{", ".join(self._keys)})')
        try:
            expected = _signature(key, goal)
        except ValueError as exc:
            return Refusal('malformed', f'malformed: {exc}')
        if not hmac.compare_digest(expected, sig):
            return Refusal('bad signature', 'bad signature')
        age = now_s - _stamp_s(goal)
        if age > self.max_age_s:
            return Refusal('stale', f'stale: {age:.2f} s old (max {self.max_age_s:.2f} s)')
        if -age > self.max_ahead_s:
            return Refusal('from the future', f'from the future: {-age:.2f} s ahead '
                                              f'(max {self.max_ahead_s:.2f} s)')
        last = self.last_accepted.get(goal.key_id)
        if last is not None and goal.auth_counter <= last:
            return Refusal('replayed', f'replayed: counter {goal.auth_counter} <= last '
                                       f'accepted {last}')
        return None

    def check(self, goal, now_s: float) -> Optional[Refusal]:
        """:meth:`refusal`, and a goal accepted (None) recorded as the last accepted."""
        refused = self.refusal(goal, now_s)
        if refused is None:
            self.last_accepted[goal.key_id] = int(goal.auth_counter)
        return refused

    def verify(self, goal, now_s: float) -> Tuple[bool, str]:
        """(True, 'ok') for a goal accepted (recorded as the last accepted of its key),
        else (False, the reason: see :meth:`refusal`)."""
        refused = self.check(goal, now_s)
        return (True, 'ok') if refused is None else (False, refused.reason)


class GoalGuard:
    """The guard node's core: which goals go on to the driver, the refusals counted.

    With a verifier, a goal goes on only if :meth:`GoalVerifier.check` accepts it; a
    refusal is counted in ``faults`` (pp_common.faults.FaultLog) under its kind with a
    line naming the goal and the reason. Without one (no key configured) every goal goes
    on, unauthenticated.
    """

    def __init__(self, verifier: Optional[GoalVerifier], period: float = 1.0) -> None:
        self.verifier = verifier
        self.faults = FaultLog(REFUSALS, period)
        self.forwarded = 0

    @property
    def authenticated(self) -> bool:
        return self.verifier is not None

    def admit(self, goal, now_s: float) -> bool:
        """Whether `goal` goes on to the driver at `now_s` [s]; a refusal is counted."""
        if self.verifier is not None:
            refused = self.verifier.check(goal, now_s)
            if refused is not None:
                self.faults.add(refused.kind, f'goal {goal.goal_id} of ball '
                                f'{goal.trajectory_id} (key_id {goal.key_id!r}) refused: '
                                f'{refused.reason}')
                return False
        self.forwarded += 1
        return True


def _permission_problem(path: Path) -> Optional[str]:
    mode = path.stat().st_mode & 0o777
    if os.name == 'posix' and mode & 0o077:
        return (f'key file {path} may be read or written by group or others (mode '
                f'{mode:04o}): chmod 600 {path}')
    return None


def load_key(path) -> bytes:
    """The key in the key file `path` (hex text, the module doc). ValueError in one line
    for a missing or unreadable file, one group or others may read or write, an empty
    one, one that is no hex or a key shorter than MIN_KEY_BYTES."""
    p = Path(path).expanduser()
    try:
        if not p.is_file():
            raise ValueError(f'key file {p}: no such file' if not p.exists() else
                             f'key file {p}: not a file')
        problem = _permission_problem(p)
        if problem:
            raise ValueError(problem)
        text = p.read_text(encoding='ascii').strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f'key file {p}: cannot be read: {exc}') from exc
    if not text:
        raise ValueError(f'key file {p} is empty (make one with `pp auth keygen --out {p}`)')
    try:
        key = bytes.fromhex(text)
    except ValueError as exc:
        raise ValueError(f'key file {p}: not a hexadecimal key (make one with '
                         f'`pp auth keygen --out {p}`)') from exc
    if len(key) < MIN_KEY_BYTES:
        raise ValueError(f'key file {p}: a key of {len(key)} bytes is too short (at least '
                         f'{MIN_KEY_BYTES})')
    return key


def write_key_file(path, key: Optional[bytes] = None, overwrite: bool = False) -> bytes:
    """Write `key` (default: MIN_KEY_BYTES new random bytes, os.urandom) to the new file
    `path` as hex text, mode 0600; return the key. An existing file is refused
    (FileExistsError) unless `overwrite`; ValueError for a short key."""
    key = check_key(os.urandom(MIN_KEY_BYTES) if key is None else key)
    p = Path(path).expanduser()
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL)
    fd = os.open(p, flags, 0o600)
    try:
        os.fchmod(fd, 0o600)              # an overwritten file had its own mode
        os.write(fd, (key.hex() + '\n').encode('ascii'))
    finally:
        os.close(fd)
    return key
