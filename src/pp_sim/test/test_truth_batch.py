"""When the sim node's truth batches go out (pp_sim.truth_batch.TruthBatcher), and what a
batch must hold (TruthBatch): plain Python, no rclpy."""

import numpy as np
import pytest

from pp_sim.truth_batch import TruthBatch, TruthBatcher
from pp_sim.world import TruthSample, World, WorldConfig


def sample(t, traj_id=0):
    return TruthSample(t, traj_id, np.array([t, 0.1, 0.2]), np.array([-5.0, 0.0, 1.0]),
                       np.zeros(3))


def times(batches):
    return [[round(s.t * 1000) for s in b] for b in batches]


@pytest.mark.parametrize('size', [1, 3, 10])
def test_a_batch_goes_out_when_full_and_the_rest_waits(size):
    b = TruthBatcher(size)
    out = b.add(sample(i * 0.001) for i in range(25))
    assert times(out) == [list(range(k, k + size)) for k in range(0, 25 - 25 % size, size)]
    assert b.pending == 25 % size


def test_a_clock_sends_the_samples_it_passes_first():
    b = TruthBatcher(10)
    assert b.add(sample(i * 0.001) for i in range(1, 5)) == []
    assert b.before_clock(0.0005) == []          # a clock before every pending sample
    assert b.pending == 4
    assert times(b.before_clock(0.0025)) == [[1, 2]]  # the samples at or before it
    assert times(b.before_clock(0.004)) == [[3, 4]]
    assert b.pending == 0 and b.before_clock(1.0) == []


def test_flush_sends_what_is_left_once():
    b = TruthBatcher(4)
    b.add(sample(i * 0.001) for i in range(6))
    assert times(b.flush()) == [[4, 5]]
    assert b.flush() == [] and b.pending == 0


def test_samples_back_in_time_are_refused():
    b = TruthBatcher(10)
    b.add([sample(0.002)])
    with pytest.raises(ValueError, match='went back'):
        b.add([sample(0.001)])


@pytest.mark.parametrize('size', [0, -1, 2.5, True])
def test_the_size_is_a_positive_integer(size):
    with pytest.raises(ValueError, match='size'):
        TruthBatcher(size)


def test_a_tick_sends_every_sample_once_in_order_before_its_clock():
    """The sim node's tick: over two balls every sample goes out once, in order, none
    after the clock that passes it, and no batch is larger than the size."""
    world = World(WorldConfig(first_serve=0.1, pause=0.05, n_balls=2), seed=2)
    b = TruthBatcher(10)
    sent, samples, t = [], [], 0.0
    while not world.done:
        t += 0.0023                                  # ticks not on the sample grid
        new, verdicts = world.advance(t)
        samples += new
        batches = b.tick(new, world.t, ball_ended=bool(verdicts))
        assert b.pending == 0                        # nothing waits past its clock
        assert all(1 <= len(x) <= 10 for x in batches)
        sent += [s for x in batches for s in x]
    assert len(samples) > 200 and [s.t for s in sent] == [s.t for s in samples]
    assert {s.traj_id for s in sent} == {0, 1}


def test_a_batch_checks_its_arrays():
    ok = TruthBatch(t=[1.0, 1.001], traj_id=[0, 0], p=np.zeros((2, 3)), v=np.zeros((2, 3)))
    assert len(ok) == 2
    with pytest.raises(ValueError, match='at least one'):
        TruthBatch(t=[], traj_id=[], p=np.zeros((0, 3)), v=np.zeros((0, 3)))
    with pytest.raises(ValueError, match='positions'):
        TruthBatch(t=[1.0, 1.001], traj_id=[0, 0], p=np.zeros((1, 3)), v=np.zeros((2, 3)))
    with pytest.raises(ValueError, match='trajectory_id'):
        TruthBatch(t=[1.0, 1.001], traj_id=[0], p=np.zeros((2, 3)), v=np.zeros((2, 3)))
    with pytest.raises(ValueError, match='velocities is not finite'):
        TruthBatch(t=[1.0], traj_id=[0], p=np.zeros((1, 3)), v=[[0.0, np.inf, 0.0]])
    with pytest.raises(ValueError, match='sample_times is not finite'):
        TruthBatch(t=[np.nan], traj_id=[0], p=np.zeros((1, 3)), v=np.zeros((1, 3)))
    with pytest.raises(ValueError, match='back in time'):
        TruthBatch(t=[1.001, 1.0], traj_id=[0, 0], p=np.zeros((2, 3)), v=np.zeros((2, 3)))


def test_without_a_clock_a_tick_holds_samples_until_full_a_ball_s_end_or_a_hold():
    b = TruthBatcher(10)
    assert b.tick([sample(0.001), sample(0.002)], None) == [] and b.pending == 2
    assert times(b.tick([sample(0.003)], None, held=True)) == [[1, 2, 3]]
    assert b.tick([sample(0.004)], None) == []
    assert times(b.tick([sample(0.005)], None, ball_ended=True)) == [[4, 5]]
    out = b.tick([sample(0.001 * i) for i in range(6, 18)], None)
    assert times(out) == [list(range(6, 16))] and b.pending == 2
    # with a clock, the full batch goes first, then the rest the clock passes
    assert times(b.tick([sample(0.018 + 0.001 * i) for i in range(9)], 0.026)) == [
        list(range(16, 26)), [26]]
