"""What the two truths of a data set share (pp_sim.dataset's in-model flights and
pp_sim.out_of_model's): a simulated flight sampled (its true state at given times, the
anisotropic noise of triangulated observations, the true crossing of the strike plane) and
the data set's files (the observations CSV, the dense truth ``.truth.npz`` and the
``.meta.json`` beside it). Plain numpy, no rclpy.
"""

import json
from pathlib import Path
from typing import Dict, List, Optional, Union

import numpy as np

from pp_physics.geometry import strike_plane_crossing
from pp_physics.simulate import Trajectory
from pp_common.trajectory_io import ObservedTrajectory, write_trajectories


def sample_truth(traj: Trajectory, times: np.ndarray):
    """True position, velocity and spin at `times` by interpolation of the dense flight.

    Velocity and spin jump at contacts; samples at a contact take the state after it.
    """
    t = traj.t
    idx = np.clip(np.searchsorted(t, times, side='right') - 1, 0, len(t) - 2)
    t0, t1 = t[idx], t[idx + 1]
    span = np.where(t1 > t0, t1 - t0, 1.0)
    a = np.clip((times - t0) / span, 0.0, 1.0)[:, None]
    p = traj.p[idx] * (1 - a) + traj.p[idx + 1] * a
    v = traj.v[idx] * (1 - a) + traj.v[idx + 1] * a
    w = traj.w[idx] * (1 - a) + traj.w[idx + 1] * a
    return p, v, w


def anisotropic_noise(v: np.ndarray, noise_along: float, noise_across: float,
                      rng: np.random.Generator) -> np.ndarray:
    """Position noise (K, 3) [m] like triangulated data: RMS ``noise_along`` along each
    velocity of ``v`` (K, 3), ``noise_across`` on each of the two axes across it."""
    along = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)
    ref = np.where(np.abs(along[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(along, ref)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(along, e1)
    n = len(v)
    return (along * rng.normal(0.0, noise_along, (n, 1))
            + e1 * rng.normal(0.0, noise_across, (n, 1))
            + e2 * rng.normal(0.0, noise_across, (n, 1)))


def strike_crossing(traj: Trajectory, strike_x: float) -> Optional[Dict[str, object]]:
    """The true crossing of the strike plane after the last robot-side bounce, or None."""
    bounces = [e for e in traj.events if e.kind == 'bounce' and e.side == 'robot']
    if not bounces:
        return None
    after = traj.t >= bounces[-1].t
    c = strike_plane_crossing(traj.t[after], traj.p[after], traj.v[after], strike_x)
    if c is None:
        return None
    return {'t': float(c.t), 'point': [float(x) for x in c.point],
            'velocity': [float(x) for x in c.velocity]}


def add_dense_truth(dense: Dict[str, List[np.ndarray]], tid: int, traj: Trajectory,
                    rate: float) -> None:
    """Append flight ``tid``'s truth sampled at ``rate`` [Hz] to the arrays of
    ``truth.npz`` (``traj_id``, ``t``, ``p``, ``v``, ``w``)."""
    tt = np.arange(0.0, traj.t[-1], 1.0 / rate)
    tp, tv, tw = sample_truth(traj, tt)
    for k, a in zip(('traj_id', 't', 'p', 'v', 'w'), (np.full(len(tt), tid), tt, tp, tv, tw)):
        dense.setdefault(k, []).append(a)


def write_observations_and_truth(out: Path, observed: List[ObservedTrajectory],
                                 dense: Dict[str, List[np.ndarray]]) -> None:
    """The data set's CSV and its ``truth.npz`` beside it (the folder made if needed)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    write_trajectories(out, observed)
    np.savez_compressed(truth_path(out), **{k: np.concatenate(v) for k, v in dense.items()})


def truth_path(out: Union[str, Path]) -> Path:
    """The dense-truth side file of a data set CSV."""
    out = Path(out)
    return out.with_name(out.stem + '.truth.npz')


def meta_path(out: Union[str, Path]) -> Path:
    """The metadata side file of a data set CSV."""
    out = Path(out)
    return out.with_name(out.stem + '.meta.json')


def load_meta(out: Union[str, Path]) -> Dict[str, object]:
    """Read the metadata of a generated data set."""
    return json.loads(meta_path(out).read_text())
