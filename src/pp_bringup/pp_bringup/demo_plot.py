"""The demo's plot: top and side views of every ball of a session, written as a PNG.

`plot_session(balls, path_png)` draws, for each ball, the true flight (line), the fused
states (dots) and the prediction (dashed), the landing target (cross) and the landing
point (dot, coloured by the referee's outcome), over the table outline and the net, with
a legend and the outcome counts in the title. matplotlib is imported when a plot is made
(its Agg canvas, no pyplot and no display), so the rest of pp does not need it.

A ball is a plain dict; every key is optional:

  truth             (N, 4) rows (t, x, y, z): the simulated truth [s, m]
  fused             (M, 4) rows (t, x, y, z): the fused ball states
  predicted_path    (K, 3) rows (x, y, z): the path of the ball's last prediction
  predicted_strike  rows (t, x, y, z): the predicted strike points over time
  target            (x, y) or None: the landing target the strike goal asked for
  landing           (x, y) or None: where the return landed
  outcome           str: the referee's verdict (`returned`, `net`, `out`, ...); missing,
                    None, '' or '-': no verdict
"""

from collections import Counter
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Union

import numpy as np

from pp_physics.params import TableParams

#: colour of each referee outcome (pp_msgs/RefereeResult's OUTCOME_* by name)
OUTCOME_COLOURS: Dict[str, str] = {
    'returned': 'tab:green', 'missed': 'tab:purple', 'net': 'tab:orange', 'out': 'tab:red',
    'no_goal': 'tab:gray', 'serve_fault': 'tab:brown'}
UNKNOWN_COLOUR = 'black'
_TRUTH, _FUSED, _PREDICTED, _STRIKE = 'tab:blue', 'black', 'tab:olive', 'magenta'
_TABLE, _NET = '#1f3a93', '#555555'
#: a line per ball would hide the figure past this many balls: thinner and fainter then
_MANY_BALLS = 10


def _rows(value, width: int, what: str) -> np.ndarray:
    """`value` as an (N, width) float array (empty when None); ValueError naming `what`."""
    if value is None:
        return np.zeros((0, width))
    a = np.asarray(value, dtype=float)
    if a.size == 0:
        return np.zeros((0, width))
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f'{what} must have shape (N, {width}), got {a.shape}')
    return a


def _xy(value, what: str) -> Optional[np.ndarray]:
    if value is None:
        return None
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.size < 2:
        raise ValueError(f'{what} must be (x, y), got {value!r}')
    return a[:2] if np.all(np.isfinite(a[:2])) else None


def _draw_table(top, side, table: TableParams) -> None:
    length, half = table.length, table.half_width
    top.fill([0, length, length, 0], [-half, -half, half, half], color=_TABLE, alpha=0.12,
             zorder=0)
    top.plot([0, length, length, 0, 0], [-half, -half, half, half, -half], color=_TABLE,
             lw=1.2, zorder=1)
    top.plot([0, length], [0, 0], color=_TABLE, lw=0.6, ls=':', zorder=1)
    net_half = table.net_half_length
    top.plot([table.net_x] * 2, [-net_half, net_half], color=_NET, lw=2.0, zorder=1,
             label='net')
    side.plot([0, length], [0, 0], color=_TABLE, lw=3.0, zorder=1, label='table surface')
    side.plot([table.net_x] * 2, [0, table.net_height], color=_NET, lw=2.0, zorder=1)


def _outcome(ball: dict) -> str:
    """The ball's outcome, `no verdict` when it has none (missing, None, '' or '-')."""
    outcome = ball.get('outcome')
    return 'no verdict' if outcome in (None, '', '-') else str(outcome)


def outcome_title(balls: Sequence[dict]) -> str:
    """The plot's title: the number of balls and of each outcome (the referee's order)."""
    counts = Counter(_outcome(b) for b in balls)
    if not balls:
        return 'pp demo: no balls'
    order = [k for k in OUTCOME_COLOURS if k in counts] + sorted(
        k for k in counts if k not in OUTCOME_COLOURS)
    parts = ', '.join(f'{counts[k]} {k}' for k in order)
    return f'pp demo: {len(balls)} balls: {parts}'


def _draw_ball(top, side, ball: dict, index: int, style: dict, first: bool) -> None:
    """One ball on both views; `first` labels its artists for the legend."""
    def label(text):
        return text if first else None

    truth = _rows(ball.get('truth'), 4, f'ball {index}: truth')
    fused = _rows(ball.get('fused'), 4, f'ball {index}: fused')
    path = _rows(ball.get('predicted_path'), 3, f'ball {index}: predicted_path')
    strike = _rows(ball.get('predicted_strike'), 4, f'ball {index}: predicted_strike')
    for ax, j in ((top, 2), (side, 3)):
        if len(truth):
            ax.plot(truth[:, 1], truth[:, j], color=_TRUTH, lw=style['lw'],
                    alpha=style['alpha'], label=label('true'), zorder=2)
        if len(fused):
            ax.plot(fused[:, 1], fused[:, j], '.', color=_FUSED, ms=style['ms'],
                    alpha=0.5 * style['alpha'], label=label('fused'), zorder=3)
        if len(path):
            ax.plot(path[:, 0], path[:, j - 1], '--', color=_PREDICTED, lw=1.5 * style['lw'],
                    alpha=style['alpha'], label=label('predicted'), zorder=2)
        if len(strike):
            ax.plot(strike[:, 1], strike[:, j], 'x', color=_STRIKE, ms=style['ms'] + 1,
                    alpha=style['alpha'], label=label('predicted strike'), zorder=4)


def _draw_landings(top, side, balls: Sequence[dict]) -> None:
    """Targets as crosses and landing points coloured by outcome (one legend entry each)."""
    seen = set()
    target_labelled = False
    for i, ball in enumerate(balls):
        outcome = _outcome(ball)
        colour = OUTCOME_COLOURS.get(outcome, UNKNOWN_COLOUR)
        target = _xy(ball.get('target'), f'ball {i}: target')
        landing = _xy(ball.get('landing'), f'ball {i}: landing')
        if target is not None:
            top.plot(target[0], target[1], 'x', color='black', ms=8, mew=1.5, zorder=5,
                     label=None if target_labelled else 'target')
            target_labelled = True
        if landing is not None:
            top.plot(landing[0], landing[1], 'o', color=colour, ms=6, mec='black', mew=0.5,
                     zorder=6, label=None if outcome in seen else f'landing: {outcome}')
            side.plot(landing[0], 0.0, 'o', color=colour, ms=5, mec='black', mew=0.5,
                      zorder=6)
            seen.add(outcome)
            if target is not None:
                top.plot([target[0], landing[0]], [target[1], landing[1]], color=colour,
                         lw=0.6, alpha=0.6, zorder=4)


def plot_session(balls: List[dict], path_png: Union[str, Path],
                 table: TableParams = TableParams(), title: Optional[str] = None) -> Path:
    """Write the session's plot to `path_png` (its folder is made) and return the path.

    `balls` as in the module docstring; 0 balls draw the table alone. ValueError names a
    ball and key of the wrong shape.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    many = len(balls) > _MANY_BALLS
    style = {'lw': 0.7 if many else 1.2, 'alpha': 0.5 if many else 0.9,
             'ms': 1.5 if many else 3.0}
    fig = Figure(figsize=(11.0, 9.5), dpi=100)
    FigureCanvasAgg(fig)
    top, side = fig.subplots(2, 1, gridspec_kw={'height_ratios': [1.3, 1.0]})
    _draw_table(top, side, table)
    for i, ball in enumerate(balls):
        _draw_ball(top, side, ball, i, style, first=(i == 0))
    _draw_landings(top, side, balls)
    top.set(xlabel='x [m] (toward the opponent)', ylabel='y [m]', title='top view')
    side.set_ylim(-0.1, max(0.8, _highest(balls) + 0.1))
    side.set(xlabel='x [m]', ylabel='z [m] (above the playing surface)', title='side view')
    for ax in (top, side):
        ax.grid(True, lw=0.3, alpha=0.5)
    handles, labels = [], []
    for ax in (top, side):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc='center right', fontsize=8, framealpha=0.9)
    fig.suptitle(title or outcome_title(balls))
    fig.subplots_adjust(left=0.07, right=0.82, top=0.92, bottom=0.07, hspace=0.3)
    _equal_top_view(fig, top, side, table)
    out = Path(path_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format='png')
    return out


def _equal_top_view(fig, top, side, table: TableParams) -> None:
    """Limits of the top view at equal scale in x and y for its box, the table and a
    margin in view; the side view gets the same x limits, so that the two line up."""
    margin = 0.4
    width_in, height_in = fig.get_size_inches()
    pos = top.get_position()
    box = (pos.height * height_in) / (pos.width * width_in)
    x0, x1 = -2.0 * margin, table.length + margin
    y_half = max(table.half_width + margin, 0.5 * (x1 - x0) * box)
    x_mid, x_half = 0.5 * (x0 + x1), y_half / box
    for ax in (top, side):
        ax.set_xlim(x_mid - x_half, x_mid + x_half)
    top.set_ylim(-y_half, y_half)


def _highest(balls: Sequence[dict]) -> float:
    """The highest z of any truth, fused state or predicted point [m] (0 if none)."""
    zs = [0.0]
    for b in balls:
        for key, col in (('truth', 3), ('fused', 3), ('predicted_path', 2)):
            value = b.get(key)
            if value is not None and np.size(value):
                a = np.asarray(value, dtype=float)
                if a.ndim == 2 and a.shape[1] > col:
                    zs.append(float(np.nanmax(a[:, col])))
    return max(zs)
