"""Simulated trajectory data sets: `pp sim generate --n N --seed S --out FILE`.

Writes, deterministically from the seed:

* ``FILE`` (e.g. ``balls.csv``): the noisy observations in the project's trajectory CSV
  form (``traj_id,t,x,y,z``, see :mod:`pp_common.trajectory_io`), one row per camera
  frame at ``fps`` with a random frame phase per ball, from the first frame after the
  launch until the ball is past the robot (x < ``end_x``) or dead. The noise is
  anisotropic like triangulated camera data: ``noise_along`` [m] RMS along the velocity
  and ``noise_across`` [m] RMS across it.
* ``FILE`` with ``.truth.npz``: the dense true states at ``truth_rate`` [Hz]: arrays
  ``traj_id (M,)``, ``t (M,)``, ``p, v, w (M, 3)``.
* ``FILE`` with ``.meta.json``: the generator's settings and, per trajectory, the preset,
  its randomized coefficients, the initial state, the bounces (time, point), the terminal
  event, and the true crossing of the strike plane after the bounce (time, point, velocity).

``GeneratorConfig.truth = 'out-of-model'`` flies the launcher's serves with physics no
predictor shares instead (:mod:`pp_sim.out_of_model`), same layout, ``"truth":
"out-of-model"`` in the meta; the default ``'in-model'`` is this module's flight as always.
"""

import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Union

import numpy as np

from pp_physics.simulate import Trajectory
from pp_common.jsonio import plain, write_json
from pp_common.trajectory_io import ObservedTrajectory
from pp_sim.flight_samples import (add_dense_truth, anisotropic_noise, meta_path, sample_truth,
                                   strike_crossing, write_observations_and_truth)
from pp_sim.launcher import Launcher, LauncherConfig, Serve
from pp_sim.out_of_model import generate_out_of_model, OutOfModelConfig

_LOG = logging.getLogger(__name__)

#: the truth configurations of `pp sim generate --truth`
TRUTHS = ('in-model', 'out-of-model')


@dataclass(frozen=True)
class ObservationConfig:
    """How the simulated 3D observations are sampled and perturbed."""

    fps: float = 169.0              #: observation rate [Hz] (paper 000's cameras)
    #: RMS noise along the velocity [m]: the residual of the flight-model fits to real
    #: triangulated flights (``pp sim calibrate-real``: 2.2 mm along, 1.1 mm across)
    noise_along: float = 0.0022
    noise_across: float = 0.0011    #: RMS noise across the velocity [m] (as above)
    end_x: float = -0.2             #: stop observing once the ball is behind this x [m]
    start_x: float = 3.5            #: observe only once the ball is in front of this x [m]


@dataclass
class GeneratorConfig:
    """Settings of one generated data set."""

    n: int = 100
    seed: int = 0
    strike_x: float = 0.4           #: strike plane x [m] whose crossing goes in the meta
    truth_rate: float = 1000.0      #: dense truth sampling [Hz]
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    launcher: LauncherConfig = field(default_factory=LauncherConfig)
    truth: str = 'in-model'         #: one of TRUTHS
    #: settings of the out-of-model truth (None: its fixed defaults)
    out_of_model: Optional[OutOfModelConfig] = None

    def __post_init__(self):
        if self.truth not in TRUTHS:
            raise ValueError(f'truth: unknown {self.truth!r}; known: {", ".join(TRUTHS)}')


def observe(traj: Trajectory, cfg: ObservationConfig, rng: np.random.Generator):
    """Frame times and noisy observed positions of one flight."""
    period = 1.0 / cfg.fps
    t_end = traj.t[-1]
    times = np.arange(rng.uniform(0.0, period), t_end, period)
    p, v, _ = sample_truth(traj, times)
    keep = (p[:, 0] >= cfg.end_x) & (p[:, 0] <= cfg.start_x)
    # once the ball has passed end_x it is not seen again
    past = np.cumsum(p[:, 0] < cfg.end_x) > 0
    keep &= ~past
    times, p, v = times[keep], p[keep], v[keep]
    return times, p + anisotropic_noise(v, cfg.noise_along, cfg.noise_across, rng)


def trajectory_meta(tid: int, serve: Serve, strike_x: float) -> Dict[str, object]:
    """The per-trajectory truth summary written to the meta file."""
    traj = serve.trajectory
    info = serve.info()
    info['traj_id'] = tid
    info['bounces'] = [{'t': float(e.t), 'point': [float(x) for x in e.position],
                        'side': e.side} for e in traj.events if e.kind == 'bounce']
    end = traj.events[-1]
    info['end'] = {'kind': end.kind, 't': float(end.t), 'detail': getattr(end, 'detail', '')}
    info['strike'] = strike_crossing(traj, strike_x)
    return info


def generate(cfg: GeneratorConfig, out: Union[str, Path], progress=None) -> Dict[str, object]:
    """Generate `cfg.n` trajectories into `out` (+ .truth.npz, .meta.json); returns the meta."""
    if cfg.truth == 'out-of-model':
        return generate_out_of_model(cfg, out, progress)
    out = Path(out)
    launcher = Launcher(cfg.launcher, seed=cfg.seed)
    obs_rng = np.random.default_rng([cfg.seed, 1])
    observed: List[ObservedTrajectory] = []
    metas = []
    dense = {'traj_id': [], 't': [], 'p': [], 'v': [], 'w': []}
    for tid in range(cfg.n):
        serve = launcher.serve()
        traj = serve.trajectory
        t, p = observe(traj, cfg.observation, obs_rng)
        observed.append(ObservedTrajectory(tid, t, p))
        metas.append(trajectory_meta(tid, serve, cfg.strike_x))
        add_dense_truth(dense, tid, traj, cfg.truth_rate)
        if progress is not None:
            progress(tid + 1, cfg.n)
    write_observations_and_truth(out, observed, dense)
    meta = {
        'format': 'pp-sim-dataset/1',
        'n': cfg.n, 'seed': cfg.seed, 'strike_x': cfg.strike_x, 'truth_rate': cfg.truth_rate,
        'observation': asdict(cfg.observation),
        'launcher': plain(asdict(cfg.launcher)),
        'trajectories': metas,
    }
    write_json(meta_path(out), meta)
    return meta
