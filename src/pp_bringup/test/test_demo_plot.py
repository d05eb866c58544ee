"""The demo's plot (pp_bringup.demo_plot) writes a real PNG for 0, a few and 30+ balls."""

import numpy as np
import pytest

from pp_bringup.demo_plot import outcome_title, plot_session

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
OUTCOMES = ['returned', 'net', 'out', 'missed', 'returned', 'no_goal', 'serve_fault']


def flight(i: int) -> np.ndarray:
    """(N, 4) rows (t, x, y, z): a ball from the opponent's end that bounces on the
    robot's half (a parabola on each side of the bounce, enough for a picture)."""
    t = np.linspace(0.0, 0.6, 120)
    x = 3.0 - 5.0 * t
    y = 0.3 * np.sin(i) - 0.2 * t
    tb = 0.35
    z = np.where(t < tb, 0.3 + 0.6 * t - 4.9 * t ** 2 - (0.3 + 0.6 * tb - 4.9 * tb ** 2) * t / tb,
                 2.5 * (t - tb) - 4.9 * (t - tb) ** 2) + 0.02
    return np.column_stack([t, x, y, z])


def session(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    balls = []
    for i in range(n):
        truth = flight(i)
        fused = truth[::6] + 0.004 * rng.standard_normal((len(truth[::6]), 4)) * [0, 1, 1, 1]
        balls.append({
            'truth': truth, 'fused': fused,
            'predicted_path': truth[60:, 1:] + 0.01,
            'predicted_strike': [(0.5, 0.4, truth[-1, 2], 0.2 + 0.01 * k) for k in range(4)],
            'target': (2.1, 0.2 * np.cos(i)),
            'landing': None if i % 4 == 3 else (2.0 + 0.1 * rng.standard_normal(), 0.1),
            'outcome': OUTCOMES[i % len(OUTCOMES)]})
    return balls


def read_png(path):
    from matplotlib.image import imread
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    return imread(path)


@pytest.mark.parametrize('n', [0, 3, 32])
def test_plot_session_writes_a_png(tmp_path, n):
    out = plot_session(session(n), tmp_path / 'plots' / f'demo_{n}.png')
    assert out == tmp_path / 'plots' / f'demo_{n}.png' and out.is_file()
    image = read_png(out)
    assert image.shape[0] == 950 and image.shape[1] == 1100 and image.shape[2] in (3, 4)
    assert image[..., :3].std() > 0.05                     # not a blank canvas


def test_balls_are_drawn_on_top_of_the_table(tmp_path):
    empty = read_png(plot_session([], tmp_path / 'empty.png'))
    some = read_png(plot_session(session(3), tmp_path / 'some.png'))
    changed = np.abs(empty[..., :3] - some[..., :3]).max(axis=2) > 0.1
    assert changed.mean() > 0.01                            # more than 1 % of the pixels


def test_optional_keys_and_outcome_title(tmp_path):
    balls = [{'outcome': 'returned'},
             {'truth': flight(0), 'target': None, 'landing': (2.0, 0.1)},
             {'fused': np.zeros((0, 4)), 'predicted_path': [], 'outcome': 'net',
              'target': (2.1, float('nan'))}]
    out = plot_session(balls, tmp_path / 'partial.png')
    assert read_png(out).shape[0] == 950
    assert outcome_title(balls) == 'pp demo: 3 balls: 1 returned, 1 net, 1 no verdict'
    assert outcome_title(session(7)) == ('pp demo: 7 balls: 2 returned, 1 missed, 1 net, '
                                         '1 out, 1 no_goal, 1 serve_fault')
    assert outcome_title([]) == 'pp demo: no balls'
    assert outcome_title([{'outcome': '-'}, {}]) == 'pp demo: 2 balls: 2 no verdict'


@pytest.mark.parametrize('key, value', [('truth', np.zeros((5, 3))),
                                        ('predicted_path', np.zeros((5, 4))),
                                        ('target', (2.0,))])
def test_bad_shapes_are_refused_naming_ball_and_key(tmp_path, key, value):
    with pytest.raises(ValueError, match=f'ball 0: {key}'):
        plot_session([{key: value}], tmp_path / 'bad.png')
    assert not (tmp_path / 'bad.png').exists()
