"""The project's trajectory file format: read and write observed ball trajectories.

One CSV file, one row per observed sample, with the header line::

    traj_id,t,x,y,z

``traj_id`` is an integer identifying the ball's flight, ``t`` the time of the sample [s]
(any origin; the simulator uses the launch of the ball), ``x, y, z`` the ball centre [m] in
the ``table`` frame (origin at the centre of the robot's end line on the playing surface,
+x toward the opponent, +y to the robot's left, +z up). Rows of one trajectory are in time
order; trajectories may follow each other in any order but are not interleaved. Extra
columns after these five are allowed and kept (as floats) in ``Trajectory.extra``; lines
starting with ``#`` are comments.

This is the form in which real recorded trajectories enter every offline tool of the
project (the predictor evaluation reads it), so it carries nothing simulator-specific; the
simulator writes its richer truth beside it (see ``pp_sim.dataset``).
"""

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, List, Union

import numpy as np

COLUMNS = ('traj_id', 't', 'x', 'y', 'z')


@dataclass
class ObservedTrajectory:
    """Observed samples of one ball flight: times (N,) [s] and positions (N, 3) [m]."""

    traj_id: int
    t: np.ndarray
    p: np.ndarray
    extra: Dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)


def write_trajectories(path: Union[str, Path], trajectories: Iterable[ObservedTrajectory],
                       precision: int = 6) -> None:
    """Write trajectories to `path` in the project's CSV form (times and metres)."""
    trajectories = list(trajectories)
    extra_cols: List[str] = []
    for tr in trajectories:
        for k in tr.extra:
            if k not in extra_cols:
                extra_cols.append(k)
    fmt = f'{{:.{precision}f}}'
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(list(COLUMNS) + extra_cols)
        for tr in trajectories:
            for i in range(len(tr)):
                row = [str(int(tr.traj_id)), f'{tr.t[i]:.7f}'] + [fmt.format(c) for c in tr.p[i]]
                row += [fmt.format(tr.extra[k][i]) if k in tr.extra else '' for k in extra_cols]
                w.writerow(row)


def read_trajectories(path: Union[str, Path]) -> List[ObservedTrajectory]:
    """Read a trajectory CSV; raises ValueError naming the file, line and field on bad input."""
    path = Path(path)
    rows: Dict[int, List[List[float]]] = {}
    order: List[int] = []
    with open(path, newline='') as f:
        lines = (ln for ln in f if ln.strip() and not ln.lstrip().startswith('#'))
        reader = csv.reader(lines)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f'{path}: empty file, expected the header {",".join(COLUMNS)}')
        if tuple(header[:5]) != COLUMNS:
            raise ValueError(f'{path}: header must start with {",".join(COLUMNS)}, '
                             f'got {",".join(header[:5])}')
        extra_cols = header[5:]
        last_id = None
        for lineno, row in enumerate(reader, start=2):
            if len(row) < 5:
                raise ValueError(f'{path}: line {lineno}: expected at least 5 fields, '
                                 f'got {len(row)}')
            try:
                tid = int(row[0])
            except ValueError as exc:
                raise ValueError(f'{path}: line {lineno}: traj_id {row[0]!r} is not an '
                                 'integer') from exc
            vals = []
            for name, text in zip(header[1:], row[1:]):
                try:
                    v = float(text) if text.strip() else math.nan
                except ValueError as exc:
                    raise ValueError(f'{path}: line {lineno}: {name} {text!r} is not a '
                                     'number') from exc
                if name in COLUMNS and not math.isfinite(v):
                    raise ValueError(f'{path}: line {lineno}: {name} is not finite')
                vals.append(v)
            vals += [math.nan] * (len(header) - 1 - len(vals))
            if tid != last_id:
                if tid in rows:
                    raise ValueError(f'{path}: line {lineno}: rows of trajectory {tid} are '
                                     'not contiguous')
                rows[tid] = []
                order.append(tid)
                last_id = tid
            elif vals[0] < rows[tid][-1][0]:
                raise ValueError(f'{path}: line {lineno}: t goes backwards in trajectory '
                                 f'{tid}')
            rows[tid].append(vals)
    out = []
    for tid in order:
        a = np.asarray(rows[tid], dtype=float)
        extra = {name: a[:, 4 + i] for i, name in enumerate(extra_cols)}
        out.append(ObservedTrajectory(tid, a[:, 0].copy(), a[:, 1:4].copy(), extra))
    return out
