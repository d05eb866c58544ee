"""Authenticated strike goals (pp_racket.goal_auth): the encoding covers every field of the
message, a signed fresh goal passes, a forged, tampered (each field in turn), replayed,
stale, future, unsigned one or one of a wrong key is refused with its reason, over 10,000
generated goals and mutations the verifier accepts exactly the untouched fresh ones; the
guard's core, the key files and `pp auth`. The nodes: test_guard_node.py."""

import importlib
import os
import random
import stat
import time
from types import SimpleNamespace

import pytest

from pp_msgs.msg import StrikeGoal
from pp_racket import auth_cli
from pp_racket.goal_auth import (DOMAIN, GoalGuard, GoalSigner, GoalVerifier,
                                 goal_digest_input, key_id_of, load_key, MIN_KEY_BYTES,
                                 NESTED, REFUSALS, SIGNED_FIELDS, signed_leaves,
                                 write_key_file)

KEY = bytes(range(32))
OTHER = bytes(range(100, 132))
NOW = 1_700_000_000.5
MAX_AGE = 0.5


def _set(obj, path, value):
    *parents, leaf = path.split('.')
    for name in parents:
        obj = getattr(obj, name)
    setattr(obj, leaf, value)


def _get(obj, path):
    for name in path.split('.'):
        obj = getattr(obj, name)
    return obj


def example_goal(goal=None):
    """The worked example of docs/MESSAGES.md: a STATUS_OK goal, every field given."""
    g = StrikeGoal() if goal is None else goal
    values = {
        'header.stamp.sec': 1_700_000_000, 'header.stamp.nanosec': 500_000_000,
        'header.frame_id': 'table', 'trajectory_id': 7, 'goal_id': 42, 'planner': 'physics',
        'status': StrikeGoal.STATUS_OK, 'reason': '', 'strike_valid': True,
        'hit_time.sec': 1_700_000_000, 'hit_time.nanosec': 750_000_000,
        'deadline.sec': 1_700_000_000, 'deadline.nanosec': 650_000_000,
        'hit_point.x': 0.4, 'hit_point.y': 0.1, 'hit_point.z': 0.2,
        'ball_velocity.x': -5.0, 'ball_velocity.y': 0.5, 'ball_velocity.z': 1.0,
        'target_point.x': 2.1, 'target_point.y': 0.0, 'target_point.z': 0.0,
        'racket_pose.position.x': 0.38, 'racket_pose.position.y': 0.1,
        'racket_pose.position.z': 0.2, 'racket_pose.orientation.x': 0.0,
        'racket_pose.orientation.y': 0.0, 'racket_pose.orientation.z': 0.0,
        'racket_pose.orientation.w': 1.0, 'racket_velocity.x': 1.5,
        'racket_velocity.y': 0.0, 'racket_velocity.z': 0.5,
        'racket_angular_velocity.x': 0.0, 'racket_angular_velocity.y': 0.0,
        'racket_angular_velocity.z': 0.0, 'predicted_landing_valid': True,
        'predicted_landing_point.x': 2.05, 'predicted_landing_point.y': 0.02,
        'predicted_landing_point.z': 0.0, 'auth_counter': 1_700_000_000_500_000,
        'key_id': 'lab-2026'}
    for path, v in values.items():
        _set(g, path, v)
    return g


def plain_goal():
    """A goal as plain objects (no rclpy message), every field zero or empty."""
    def build(fields):
        ns = SimpleNamespace()
        for name, typ in fields:
            if typ in NESTED:
                setattr(ns, name, build(NESTED[typ]))
            else:
                setattr(ns, name, '' if typ == 'string' else
                        (False if typ == 'boolean' else (0.0 if typ == 'double' else 0)))
        return ns
    g = build(SIGNED_FIELDS)
    g.signature = b''
    return g


def random_goal(rng, stamp):
    """A goal of random content stamped `stamp` [s]."""
    g = StrikeGoal()
    for path, typ in signed_leaves():
        _set(g, path, _random_value(rng, typ, path))
    g.header.stamp.sec, g.header.stamp.nanosec = int(stamp), int((stamp % 1.0) * 1e9)
    return g


def _random_value(rng, typ, path):
    if typ == 'double':
        return rng.uniform(-10.0, 10.0)
    if typ == 'boolean':
        return rng.random() < 0.5
    if typ == 'string':
        return rng.choice(['', 'table', 'physics', 'cascade', 'joint 3 limit: 0.4 rad/s',
                           'é ü'])
    if typ == 'uint8':
        return rng.randint(1, 6)
    if typ == 'int32':
        return rng.randint(0, 2 ** 31 - 1)
    if typ == 'uint64':
        return rng.randint(1, 2 ** 63)
    return rng.randint(0, 2 ** 32 - 1)


def changed(value, typ):
    """A value of type `typ` other than `value`."""
    if typ == 'double':
        return value + 1e-6 if value else 1e-300
    if typ == 'boolean':
        return not value
    if typ == 'string':
        return value + 'x'
    if typ == 'uint8':
        return value ^ 1
    return value + 1 if value < 2 ** 31 - 2 else value - 1


def stamp_at(g, t):
    g.header.stamp.sec, g.header.stamp.nanosec = int(t), int(round((t % 1.0) * 1e9))


def signed(goal=None, t=NOW, signer=None):
    g = example_goal() if goal is None else goal
    stamp_at(g, t)
    return (signer or GoalSigner(KEY)).sign(g)


# ------------------------------------------------------------------ the encoding
def test_the_encoding_covers_every_field_of_the_generated_message():
    fields = StrikeGoal.get_fields_and_field_types()
    assert fields.pop('signature') == 'sequence<uint8>'
    assert list(fields.items()) == list(SIGNED_FIELDS), (
        'StrikeGoal changed: add the field to pp_racket.goal_auth.SIGNED_FIELDS (and '
        'docs/MESSAGES.md), in the order of the .msg')
    for typ, layout in NESTED.items():
        package, name = typ.split('/')
        cls = getattr(importlib.import_module(f'{package}.msg'), name)
        assert list(cls.get_fields_and_field_types().items()) == list(layout), typ


def test_the_encoding_is_fixed_width_big_endian_with_length_prefixed_strings():
    data = goal_digest_input(plain_goal())
    prefix = len(DOMAIN).to_bytes(4, 'big') + DOMAIN.encode()
    assert data.startswith(prefix)
    leaves = signed_leaves()
    width = {'double': 8, 'uint64': 8, 'uint32': 4, 'int32': 4, 'uint8': 1, 'boolean': 1,
             'string': 4}
    assert len(data) == len(prefix) + sum(width[t] for _, t in leaves)
    g = plain_goal()
    g.trajectory_id, g.header.frame_id = 0x01020304, 'tä'
    data = goal_digest_input(g)
    at = len(prefix) + 8                        # after header.stamp (sec, nanosec)
    assert data[at:at + 4 + 3] == b'\x00\x00\x00\x03t\xc3\xa4'      # UTF-8, length first
    assert data[at + 7:at + 11] == b'\x01\x02\x03\x04'             # trajectory_id


def test_a_message_and_a_plain_object_encode_alike_and_the_signature_is_not_encoded():
    msg, plain = StrikeGoal(), plain_goal()
    plain.racket_pose.orientation.w = 1.0           # geometry_msgs' default quaternion
    assert goal_digest_input(msg) == goal_digest_input(plain)
    example = example_goal()
    assert goal_digest_input(example) == goal_digest_input(example_goal(plain_goal()))
    before = goal_digest_input(example)
    example.signature = b'\x01' * 32
    assert goal_digest_input(example) == before


def test_the_worked_example_of_the_docs():
    g = GoalSigner(KEY, key_id='lab-2026', start=1_700_000_000_500_000).sign(example_goal())
    data = goal_digest_input(g)
    assert len(data) == 309
    assert data[:12].hex() == '0000001a70705f6d7367732f'        # len 26, 'pp_msgs/'
    assert data[-12:].hex() == '000000086c61622d32303236'       # len 8, 'lab-2026'
    assert bytes(g.signature).hex() == (
        '4c188a4b1b098495ba23bdac4d7cdd2005de513ba0e0f4c5933ddd7cd19b8556')


def test_a_value_the_encoding_cannot_hold_is_named():
    g = plain_goal()
    g.goal_id = -1
    with pytest.raises(ValueError, match='goal field'):
        goal_digest_input(g)
    g = plain_goal()
    g.planner = None
    with pytest.raises(ValueError, match='planner'):
        goal_digest_input(g)


# ------------------------------------------------------------------ sign and verify
def test_a_signed_fresh_goal_passes_and_its_counter_is_recorded():
    g = signed()
    assert g.key_id == key_id_of(KEY) and len(g.signature) == 32
    v = GoalVerifier(KEY, MAX_AGE)
    assert v.verify(g, NOW + 0.1) == (True, 'ok')
    assert v.last_accepted == {key_id_of(KEY): g.auth_counter}


def test_the_counter_starts_at_the_wall_clock_in_microseconds_and_increases():
    before = time.time_ns() // 1000
    s = GoalSigner(KEY)
    after = time.time_ns() // 1000
    assert before <= s.next_counter <= after
    counters = [s.sign(StrikeGoal()).auth_counter for _ in range(5)]
    assert counters == list(range(counters[0], counters[0] + 5))
    assert GoalSigner(KEY, start=17).sign(StrikeGoal()).auth_counter == 17
    with pytest.raises(ValueError, match='start'):
        GoalSigner(KEY, start=0)


@pytest.mark.parametrize('path,typ', [lf for lf in signed_leaves() if lf[0] != 'key_id'])
def test_a_goal_with_any_one_field_changed_is_refused(path, typ):
    g = signed()
    _set(g, path, changed(_get(g, path), typ))
    assert GoalVerifier(KEY, MAX_AGE).verify(g, NOW) == (False, 'bad signature')


def test_a_changed_key_id_is_an_unknown_key_or_a_bad_signature():
    g = signed()
    g.key_id = 'other'
    ok, reason = GoalVerifier(KEY, MAX_AGE).verify(g, NOW)
    assert not ok and reason.startswith("unknown key_id 'other'")
    v = GoalVerifier.with_keys({'other': OTHER, key_id_of(KEY): KEY}, MAX_AGE)
    assert v.verify(g, NOW) == (False, 'bad signature')


def test_a_forged_goal_is_refused():
    g = example_goal()
    stamp_at(g, NOW)
    g.key_id = key_id_of(KEY)
    for sig in (bytes(32), os.urandom(32), os.urandom(31), os.urandom(64)):
        g.signature = sig
        assert GoalVerifier(KEY, MAX_AGE).verify(g, NOW) == (False, 'bad signature')


def test_a_goal_signed_with_another_key_is_refused():
    kid = key_id_of(KEY)
    impostor = signed(signer=GoalSigner(OTHER, key_id=kid))
    assert GoalVerifier(KEY, MAX_AGE).verify(impostor, NOW) == (False, 'bad signature')
    stranger = signed(signer=GoalSigner(OTHER))
    assert GoalVerifier(KEY, MAX_AGE).verify(stranger, NOW) == (
        False, f'unknown key_id {key_id_of(OTHER)!r} (known: {kid})')


def test_an_unsigned_goal_is_refused():
    g = example_goal()
    stamp_at(g, NOW)
    assert GoalVerifier(KEY, MAX_AGE).verify(g, NOW) == (False, 'unsigned')
    assert GoalVerifier(KEY, MAX_AGE).verify(StrikeGoal(), NOW) == (False, 'unsigned')


def test_a_replayed_goal_is_refused():
    s, v = GoalSigner(KEY), GoalVerifier(KEY, MAX_AGE)
    g1 = signed(signer=s)
    g2 = signed(signer=s)
    assert v.verify(g2, NOW)[0]
    assert v.verify(g2, NOW) == (False, f'replayed: counter {g2.auth_counter} <= last '
                                        f'accepted {g2.auth_counter}')
    assert v.verify(g1, NOW) == (False, f'replayed: counter {g1.auth_counter} <= last '
                                        f'accepted {g2.auth_counter}')
    # a signer whose counter went back (a wall clock set back) is refused so too
    old = signed(signer=GoalSigner(KEY, start=5))
    assert v.verify(old, NOW)[1].startswith('replayed: counter 5 <=')


def test_a_stale_or_future_goal_is_refused():
    v = GoalVerifier(KEY, MAX_AGE)
    assert v.verify(signed(t=NOW - 1.2), NOW) == (False, 'stale: 1.20 s old (max 0.50 s)')
    assert v.verify(signed(t=NOW + 0.8), NOW) == (
        False, 'from the future: 0.80 s ahead (max 0.50 s)')
    tight = GoalVerifier(KEY, MAX_AGE, max_ahead_s=0.05)
    assert tight.verify(signed(t=NOW + 0.1), NOW)[1].startswith('from the future')
    assert tight.verify(signed(t=NOW + 0.04), NOW) == (True, 'ok')
    assert v.last_accepted == {}       # nothing refused was recorded


def test_several_keys_for_a_rotation():
    v = GoalVerifier(KEY, MAX_AGE, more_keys=[OTHER])
    assert set(v.key_ids) == {key_id_of(KEY), key_id_of(OTHER)}
    assert v.verify(signed(signer=GoalSigner(KEY)), NOW)[0]
    assert v.verify(signed(signer=GoalSigner(OTHER)), NOW)[0]
    named = GoalVerifier.with_keys({'2026a': KEY, '2026b': OTHER}, MAX_AGE)
    assert named.verify(signed(signer=GoalSigner(OTHER, key_id='2026b')), NOW)[0]
    with pytest.raises(ValueError, match='given twice'):
        GoalVerifier(KEY, MAX_AGE, more_keys=[KEY])
    with pytest.raises(ValueError, match='at least one key'):
        GoalVerifier.with_keys({}, MAX_AGE)
    with pytest.raises(ValueError, match='at least 32'):
        GoalSigner(b'short')
    with pytest.raises(ValueError, match='max_age_s'):
        GoalVerifier(KEY, float('nan'))


MUTATIONS = ('none', 'tamper', 'forge', 'truncate', 'unsigned', 'stale', 'future',
             'wrong_key', 'unknown_key', 'replay', 'old_counter')


def test_property_the_verifier_accepts_exactly_the_untouched_fresh_goals():
    """10,000 generated goals, each under a random mutation (or none), seeded."""
    rng = random.Random(2026)
    signer, verifier = GoalSigner(KEY), GoalVerifier(KEY, MAX_AGE)
    impostor = GoalSigner(OTHER, key_id=signer.key_id)
    stranger, rewinder = GoalSigner(OTHER), GoalSigner(KEY, start=1)
    leaves = signed_leaves()
    first = random_goal(rng, 2_000_000_000.0)
    assert verifier.verify(signer.sign(first), 2_000_000_000.0) == (True, 'ok')
    kinds, accepted, n = set(), 0, 10_000
    for i in range(n):
        now = 2_000_000_000.0 + 0.01 * i
        mutation = rng.choice(MUTATIONS)
        stamp = now - rng.uniform(0.0, 0.45)
        if mutation == 'stale':
            stamp = now - MAX_AGE - rng.uniform(0.01, 1e4)
        elif mutation == 'future':
            stamp = now + MAX_AGE + rng.uniform(0.01, 1e4)
        g = random_goal(rng, stamp)
        {'wrong_key': impostor, 'unknown_key': stranger,
         'old_counter': rewinder}.get(mutation, signer).sign(g)
        if mutation == 'replay':
            assert verifier.verify(g, now) == (True, 'ok')
            accepted += 1
        elif mutation == 'tamper':
            path, typ = rng.choice(leaves)
            _set(g, path, changed(_get(g, path), typ))
        elif mutation == 'forge':
            g.signature = bytes(rng.randrange(256) for _ in range(32))
        elif mutation == 'truncate':
            g.signature = bytes(g.signature)[:rng.randrange(1, 32)]
        elif mutation == 'unsigned':
            g.signature = b''
        ok, reason = verifier.verify(g, now)
        assert ok == (mutation == 'none'), (i, mutation, reason)
        accepted += ok
        kinds.add(reason.split(':')[0].split(" '")[0])
    assert accepted > n // len(MUTATIONS)
    assert kinds == {'ok', 'bad signature', 'unsigned', 'stale', 'from the future',
                     'unknown key_id', 'replayed'}


# ------------------------------------------------------------------ the guard's core
def test_the_guard_forwards_what_verifies_and_counts_refusals_by_kind():
    guard = GoalGuard(GoalVerifier(KEY, MAX_AGE))
    s = GoalSigner(KEY)
    good = signed(signer=s)
    assert guard.admit(good, NOW) and not guard.admit(good, NOW)
    assert not guard.admit(signed(t=NOW - 3.0, signer=s), NOW)
    assert not guard.admit(example_goal(), NOW)
    assert guard.forwarded == 1
    assert {k: n for k, n in guard.faults.counts.items() if n} == {
        'replayed': 1, 'stale': 1, 'unsigned': 1}
    assert set(guard.faults.counts) == set(REFUSALS)
    lines = guard.faults.due(0.0)
    assert any(line.startswith(f'goal 42 of ball 7 (key_id {s.key_id!r}) refused: stale: '
                               '3.00 s old (max 0.50 s) (stale: 1 so far)') for line in lines)
    open_guard = GoalGuard(None)
    assert not open_guard.authenticated and open_guard.admit(example_goal(), NOW)
    assert open_guard.forwarded == 1 and open_guard.faults.total == 0


# ------------------------------------------------------------------ key files and pp auth
def key_file(tmp_path, key=KEY, name='goal.key'):
    """A key file of `key` in `tmp_path` (mode 0600)."""
    path = tmp_path / name
    write_key_file(path, key)
    return path


def test_a_key_file_is_written_0600_and_read_back(tmp_path):
    path = tmp_path / 'k'
    key = write_key_file(path)
    assert len(key) == MIN_KEY_BYTES and stat.S_IMODE(path.stat().st_mode) == 0o600
    assert load_key(path) == key
    with pytest.raises(FileExistsError):
        write_key_file(path)
    path.chmod(0o640)
    assert write_key_file(path, KEY, overwrite=True) == KEY
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and load_key(path) == KEY


@pytest.mark.parametrize('content,mode,message', [
    (None, 0o600, 'no such file'),
    ('', 0o600, 'is empty'),
    ('  \n', 0o600, 'is empty'),
    ('00' * 16, 0o600, 'a key of 16 bytes is too short'),
    ('not a key', 0o600, 'not a hexadecimal key'),
    (KEY.hex(), 0o644, r'may be read or written by group or others \(mode 0644\): chmod 600'),
    (KEY.hex(), 0o620, 'mode 0620'),
])
def test_a_bad_key_file_is_one_line_naming_it(tmp_path, content, mode, message):
    path = tmp_path / 'bad.key'
    if content is not None:
        path.write_text(content)
        path.chmod(mode)
    with pytest.raises(ValueError, match=message) as err:
        load_key(path)
    assert str(path) in str(err.value) and '\n' not in str(err.value)


def test_pp_auth_keygen_and_id(tmp_path, capsys):
    out = tmp_path / 'goal.key'
    assert auth_cli.main(['keygen', '--out', str(out)]) == 0
    kid = key_id_of(load_key(out))
    assert f'key_id {kid}' in capsys.readouterr().out
    assert auth_cli.main(['keygen', '--out', str(out)]) == 2
    assert capsys.readouterr().err == (f'pp auth keygen: {out} exists (--force overwrites '
                                       'it)\n')
    assert auth_cli.main(['keygen', '--out', str(out), '--force']) == 0
    capsys.readouterr()
    assert auth_cli.main(['id', str(out)]) == 0
    assert capsys.readouterr().out == key_id_of(load_key(out)) + '\n'
    assert auth_cli.main(['id', str(tmp_path / 'none')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('pp auth id: key file') and err.count('\n') == 1
    assert auth_cli.main(['keygen', '--out', str(tmp_path / 'no' / 'k')]) == 2
    assert 'No such file or directory' in capsys.readouterr().err
