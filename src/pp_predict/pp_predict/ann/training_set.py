"""The ANN training set: each recorded flight's first K observations and its fitted targets.

From each trajectory's own observed samples (paper 000, Figure 14): the bounce is the
evaluation's (:func:`pp_predict.evaluate.usable_reference`: the lowest local minimum of z
on the robot's half, with the first K observations before it); the pre-bounce samples
(start to bounce) and the post-bounce samples (bounce to end) are fitted by least squares
with x, y linear and z quadratic in the time since the first observation (or quadratic
x, y: ``degrees_pre`` / ``degrees_post``), giving the coefficient sets
(:mod:`pp_predict.ann.poly`) that network 1 and network 2 learn; the single network learns
the strike-plane crossing of the samples (time, y, z) and the post-bounce fit's velocity
there. No torch here.
"""

from dataclasses import dataclass, field
from typing import Dict, Sequence, Tuple

import numpy as np

from pp_common.trajectory_io import ObservedTrajectory
from pp_predict.ann.model import input_features
from pp_predict.ann.poly import check_degrees, DEGREES, poly_velocity_descending
from pp_predict.evaluate import usable_reference


@dataclass
class TrainingSet:
    """Inputs and targets, one row per usable trajectory."""

    inputs: np.ndarray          #: (n, 4 K) first K observations [x, y, z, t - t0] each
    pre: np.ndarray             #: (n, m1) fitted pre-bounce coefficients (m1 = 7 in the paper)
    post: np.ndarray            #: (n, m2) fitted post-bounce coefficients
    strike: np.ndarray          #: (n, 6) strike crossing [t - t0, y, z, vx, vy, vz]
    traj_ids: np.ndarray        #: (n,)
    pre_weight: np.ndarray      #: (n, m1, m1) U with |U dc|^2 = mean square position error
    post_weight: np.ndarray     #: (n, m2, m2) of a coefficient error dc over the segment
    skipped: Dict[str, int] = field(default_factory=dict)
    degrees_pre: Tuple[int, ...] = DEGREES
    degrees_post: Tuple[int, ...] = DEGREES

    def __len__(self) -> int:
        return len(self.traj_ids)

    def net_inputs(self, with_time: bool) -> np.ndarray:
        """The first net's inputs, with the time stamps (4 K columns) or without (3 K)."""
        if with_time:
            return self.inputs
        n = self.inputs.shape[1] // 4
        return self.inputs.reshape(len(self), n, 4)[:, :, :3].reshape(len(self), 3 * n)


def fit_segment(t: np.ndarray, p: np.ndarray,
                degrees: Sequence[int] = DEGREES) -> np.ndarray:
    """Least-squares polynomial coefficients of one flight segment, highest power first per
    axis: [a1, b1, a2, b2, a3, b3, c3] for x, y linear and z quadratic in `t` (paper 000,
    Equations 13-21)."""
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float)
    if len(t) < 3 or p.shape != (len(t), 3):
        raise ValueError(f'segment: need t (n,) and p (n, 3) with n >= 3, got {t.shape}, '
                         f'{p.shape}')
    return np.concatenate([np.linalg.lstsq(np.vander(t, d + 1), p[:, axis], rcond=None)[0]
                           for axis, d in enumerate(degrees)])


def segment_weight(t: np.ndarray, degrees: Sequence[int] = DEGREES) -> np.ndarray:
    """(m, m) upper-triangular U such that |U dc|^2 is the mean over the times `t` of the
    squared position change that the coefficient change dc (m,) makes."""
    t = np.asarray(t, dtype=float)
    blocks = [np.vander(t, d + 1) for d in degrees]
    m = sum(b.shape[1] for b in blocks)
    gram = np.zeros((m, m))
    k = 0
    for b in blocks:
        n = b.shape[1]
        gram[k:k + n, k:k + n] = b.T @ b / len(t)
        k += n
    return np.linalg.cholesky(gram + 1e-12 * np.eye(m)).T


def build_training_set(trajectories: Sequence[ObservedTrajectory], observations: int = 10,
                       strike_x: float = 0.4, min_segment: int = 5,
                       degrees_pre: Sequence[int] = DEGREES,
                       degrees_post: Sequence[int] = DEGREES) -> TrainingSet:
    """Inputs and targets of every usable trajectory; the others are counted in `skipped`."""
    degrees_pre, degrees_post = check_degrees(degrees_pre), check_degrees(degrees_post)
    rows_x, rows_pre, rows_post, rows_s, ids, w_pre, w_post = [], [], [], [], [], [], []
    skipped = {'no_reference': 0, 'too_few_observations': 0, 'short_segment': 0}
    for traj in trajectories:
        ref, why = usable_reference(traj, strike_x, observations)
        if ref is None:
            skipped[why] += 1
            continue
        b = ref.bounce_index
        if b + 1 < min_segment or len(traj) - b < min_segment:
            skipped['short_segment'] += 1
            continue
        t = traj.t - traj.t[0]
        pre = fit_segment(t[:b + 1], traj.p[:b + 1], degrees_pre)
        post = fit_segment(t[b:], traj.p[b:], degrees_post)
        ts = ref.strike_t - traj.t[0]
        v = poly_velocity_descending(post, ts, degrees_post)
        rows_x.append(input_features(traj.t, traj.p, observations, True))
        rows_pre.append(pre)
        rows_post.append(post)
        rows_s.append(np.concatenate([[ts, ref.strike_point[1], ref.strike_point[2]], v]))
        ids.append(traj.traj_id)
        w_pre.append(segment_weight(t[:b + 1], degrees_pre))
        w_post.append(segment_weight(t[b:], degrees_post))
    if not ids:
        raise ValueError(f'trajectories: none usable for training ({skipped})')
    return TrainingSet(np.asarray(rows_x), np.asarray(rows_pre), np.asarray(rows_post),
                       np.asarray(rows_s), np.asarray(ids), np.asarray(w_pre),
                       np.asarray(w_post), skipped, degrees_pre, degrees_post)
