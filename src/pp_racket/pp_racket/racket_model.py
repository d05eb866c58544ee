"""Online identification of the racket contact from observed strikes (no rclpy).

:class:`RacketModelEstimator` identifies the coefficients of the planners' impact model
(paper 003's Eq. 2 with a restitution that may depend on the normal impact speed:
pp_physics.params.RacketParams) from strikes whose incoming and outgoing ball velocities
were observed, and keeps the estimate current as the rubber wears.

The model, with u0 = v_in - V the ball's velocity relative to the racket, n the face
normal toward the ball, q = -u0 . n > 0 the normal impact speed, the slip
s = u0_t - r (w_in x n) of the contact point and d = v_out - V::

    d . n       = k_e q + k_e_slope (q - U) q            (U = RESTITUTION_REFERENCE_SPEED)
    d_t - u0_t  = -k_v s

is linear in theta = (k_e, k_e_slope, k_v): three scalar equations per strike (the normal
one, and the tangential change along the slip and across it; the last carries no
coefficient but tests the strike's consistency). k_w is not observable (the cameras see no
spin): it follows k_v by the rigid-ball tie, k_w = k_w0 k_v / k_v0 of the nominal racket.

The method is a Kalman filter on theta (recursive least squares with a random walk):

* the prior is the nominal racket of the PlannerConfig with ``prior_sd``; before each
  strike the covariance grows by ``process_sd`` (a rubber that wears stays identifiable);
* each strike's noise is the outgoing velocity's (``velocity_out_sd``, the fit's), the
  incoming velocity's (``velocity_in_sd``, the prediction's) and the spin's
  (``spin_sd``; ``unknown_spin_sd`` when the spin is None, taken as zero) carried through
  the equations, plus one rubber's scatter from hit to hit (``hit_scatter``: of k_e and
  k_v; the simulated world's per-ball spread);
* a strike is refused, with the reason in :attr:`RacketModelEstimator.last_reason`: a
  malformed input; too glancing an impact (q under ``min_normal_speed``); a ball that does
  not leave the face (a miss, or a return flight that is not this strike's); a
  restitution over 1 beyond the noise (no racket returns a ball faster than it came);
  an innovation whose squared Mahalanobis distance is over ``gate`` (chi-square, 3 degrees
  of freedom: an edge hit, a net ball, a dropped-frame fit);
* a strike that passes moves the estimate at most ``max_step_sd`` standard deviations
  (Mahalanobis, in the covariance before it): a larger step is taken in that fraction, with
  that fraction of its information, so that no single strike, an outlier the gate let
  through included, moves the estimate by more than its standard deviation.

The estimate round-trips through a JSON file (:meth:`RacketModelEstimator.save`,
:meth:`RacketModelEstimator.load`), so that a racket's identity survives restarts.
"""

import json
import math
import os
import tempfile
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Dict, Optional, Tuple, Union

import numpy as np

from pp_physics.params import MAX_RESTITUTION_SLOPE, RacketParams, \
    RESTITUTION_REFERENCE_SPEED
from pp_racket.base import PlannerConfig, vec3

#: the identified coefficients, in the order of the state
COEFFICIENTS = ('k_e', 'k_e_slope', 'k_v')
#: their bounds (RacketParams accepts them)
BOUNDS = ((0.0, 1.0), (-MAX_RESTITUTION_SLOPE, MAX_RESTITUTION_SLOPE), (0.0, 1.0))
FILE_FORMAT = 'pp-racket-model/1'
#: the reasons a strike is refused (their counters in summary()['refused_by_reason'])
REFUSALS = ('malformed', 'glancing', 'no rebound', 'over unit restitution', 'inconsistent')

PathLike = Union[str, Path]


@dataclass(frozen=True)
class EstimatorOptions:
    """The estimator's settings (see the module doc); units SI."""

    #: prior standard deviations of (k_e, k_e_slope [s/m], k_v) around the nominal racket:
    #: a rubber within +-15 % of k_e, +-0.02 s/m of slope and +-60 % of k_v is 2.5 SD
    prior_sd: Tuple[float, float, float] = (0.06, 0.008, 0.10)
    #: random walk of the coefficients per strike (wear): 0.3 % of k_e in 1000 strikes
    process_sd: Tuple[float, float, float] = (0.0005, 0.0001, 0.001)
    #: [m/s] outgoing velocity's standard deviation per axis when the caller gives none
    velocity_out_sd: float = 0.08
    #: [m/s] incoming velocity's standard deviation per axis when the caller gives none
    velocity_in_sd: float = 0.05
    #: [rad/s] the incoming spin's standard deviation per axis when it is given
    spin_sd: float = 30.0
    #: [rad/s] ... when it is not (None is taken as no spin)
    unknown_spin_sd: float = 80.0
    #: standard deviation of one rubber's k_e and k_v from hit to hit (the simulated world's
    #: per-ball spread, pp_physics.randomize: U(+-3 %) of 0.78, U(+-10 %) of 0.40)
    hit_scatter: Tuple[float, float] = (0.0135, 0.023)
    #: [m/s] least normal impact speed of a strike that tells the restitution
    min_normal_speed: float = 0.5
    #: squared Mahalanobis distance of a refused innovation (chi-square, 3 dof, p = 0.001)
    gate: float = 16.27
    #: the largest step of one strike, in standard deviations of the estimate before it
    max_step_sd: float = 1.0

    def __post_init__(self) -> None:
        for name in ('prior_sd', 'process_sd', 'hit_scatter'):
            value = getattr(self, name)
            n = 2 if name == 'hit_scatter' else 3
            try:
                ok = len(value) == n and all(math.isfinite(float(v)) and float(v) >= 0.0
                                             for v in value)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(f'{name} must be {n} finite numbers >= 0, got {value!r}')
            object.__setattr__(self, name, tuple(float(v) for v in value))
        if not all(v > 0.0 for v in self.prior_sd):
            raise ValueError(f'prior_sd must be > 0, got {self.prior_sd!r}')
        for name in ('velocity_out_sd', 'velocity_in_sd', 'spin_sd', 'unknown_spin_sd',
                     'min_normal_speed', 'gate', 'max_step_sd'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
        if not (self.gate > 0.0 and self.max_step_sd > 0.0 and self.velocity_out_sd > 0.0):
            raise ValueError('gate, max_step_sd and velocity_out_sd must be > 0')


def _sd(name: str, value: Optional[float], default: float) -> float:
    if value is None:
        return default
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
        raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
    return float(value)


class RacketModelEstimator:
    """The racket contact identified from observed strikes (see the module doc).

    Args:
        config: the planners' configuration; its racket is the prior mean and the one
            :meth:`planner_config` replaces (default PlannerConfig()).
        **options: the fields of :class:`EstimatorOptions`.
    """

    def __init__(self, config: Optional[PlannerConfig] = None, **options) -> None:
        unknown = sorted(set(options) - {f.name for f in fields(EstimatorOptions)})
        if unknown:
            raise ValueError(f'unknown estimator options {unknown}; known: '
                             f'{[f.name for f in fields(EstimatorOptions)]}')
        self.config = config if config is not None else PlannerConfig()
        self.options = EstimatorOptions(**options)
        nominal = self.config.racket
        self._prior = np.array([nominal.k_e, nominal.k_e_slope, nominal.k_v])
        self._radius = float(self.config.ball.radius)
        self._process = np.diag(np.square(self.options.process_sd))
        self.reset()

    # -- state -----------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to the prior: the nominal racket, no strikes seen."""
        self.theta = self._prior.copy()
        self.covariance = np.diag(np.square(self.options.prior_sd))
        self.used = 0
        self.refused = {k: 0 for k in REFUSALS}
        self.last_reason = ''

    @property
    def sd(self) -> np.ndarray:
        """Standard deviations of (k_e, k_e_slope, k_v)."""
        return np.sqrt(np.diag(self.covariance))

    def racket(self) -> RacketParams:
        """The identified racket: the config's with k_e, k_e_slope, k_v (k_w tied to k_v)."""
        nominal = self.config.racket
        k_e, slope, k_v = (float(v) for v in self.theta)
        k_w = nominal.k_w * k_v / nominal.k_v if nominal.k_v > 0.0 else nominal.k_w
        return replace(nominal, k_e=k_e, k_e_slope=slope, k_v=k_v, k_w=k_w)

    def planner_config(self) -> PlannerConfig:
        """The given config with the identified racket."""
        return replace(self.config, racket=self.racket())

    def summary(self) -> Dict[str, object]:
        """Coefficients, their standard deviations, observations used and refused."""
        r = self.racket()
        sd = self.sd
        k_w_sd = (float(sd[2]) * self.config.racket.k_w / self.config.racket.k_v
                  if self.config.racket.k_v > 0.0 else 0.0)
        return {
            'coefficients': {'k_e': r.k_e, 'k_e_slope': r.k_e_slope, 'k_v': r.k_v,
                             'k_w': r.k_w},
            'sd': {'k_e': float(sd[0]), 'k_e_slope': float(sd[1]), 'k_v': float(sd[2]),
                   'k_w': k_w_sd},
            'nominal': {k: float(getattr(self.config.racket, k)) for k in
                        ('k_e', 'k_e_slope', 'k_v', 'k_w')},
            'reference_speed': RESTITUTION_REFERENCE_SPEED,
            'observations_used': self.used,
            'observations_refused': int(sum(self.refused.values())),
            'refused_by_reason': dict(self.refused),
            'last_reason': self.last_reason,
        }

    # -- the update ------------------------------------------------------------------------

    def _refuse(self, kind: str, reason: str) -> bool:
        self.refused[kind] += 1
        self.last_reason = f'{kind}: {reason}'
        return False

    def observe(self, ball_velocity_in, ball_spin_in, normal, racket_velocity,
                ball_velocity_out, *, velocity_out_sd: Optional[float] = None,
                velocity_in_sd: Optional[float] = None,
                spin_sd: Optional[float] = None) -> bool:
        """Take one strike: 3-vectors in the table frame [m/s, rad/s]; ``ball_spin_in``
        may be None. The keyword standard deviations [m/s, rad/s per axis] default to the
        options'. Returns whether the strike was used; :attr:`last_reason` says why not."""
        opt = self.options
        try:
            v0 = vec3('ball_velocity_in', ball_velocity_in).tolist()
            n = vec3('normal', normal).tolist()
            vr = vec3('racket_velocity', racket_velocity).tolist()
            v1 = vec3('ball_velocity_out', ball_velocity_out).tolist()
            if ball_spin_in is None:
                w0 = [0.0, 0.0, 0.0]
                s_w = _sd('spin_sd', spin_sd, opt.unknown_spin_sd)
            else:
                w0 = vec3('ball_spin_in', ball_spin_in).tolist()
                s_w = _sd('spin_sd', spin_sd, opt.spin_sd)
            s_out = _sd('velocity_out_sd', velocity_out_sd, opt.velocity_out_sd)
            s_in = _sd('velocity_in_sd', velocity_in_sd, opt.velocity_in_sd)
            norm = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
            if not norm > 0.0:
                raise ValueError('normal must be non-zero')
        except ValueError as exc:
            return self._refuse('malformed', str(exc))
        # plain floats from here (the update's cost: EstimatorOptions, module doc)
        nx, ny, nz = n[0] / norm, n[1] / norm, n[2] / norm
        ux, uy, uz = v0[0] - vr[0], v0[1] - vr[1], v0[2] - vr[2]
        un = ux * nx + uy * ny + uz * nz
        if un > 0.0:                    # the other face meets the ball
            nx, ny, nz, un = -nx, -ny, -nz, -un
        q = -un
        if q < opt.min_normal_speed:
            return self._refuse('glancing', f'normal impact speed {q:.2f} m/s under '
                                f'{opt.min_normal_speed:.2f} m/s')
        dx, dy, dz = v1[0] - vr[0], v1[1] - vr[1], v1[2] - vr[2]
        yn = dx * nx + dy * ny + dz * nz
        theta = self.theta
        s_n2 = s_out * s_out + (theta[0] * s_in) ** 2
        if yn <= 0.0:
            return self._refuse('no rebound', f'the ball does not leave the face (outgoing '
                                f'normal speed {yn:.2f} m/s): a miss, or another ball')
        if yn / q > 1.0 + 3.0 * math.sqrt(s_n2) / q:
            return self._refuse('over unit restitution', f'restitution {yn / q:.2f} over 1: '
                                'no racket returns this ball')
        r = self._radius
        tx, ty, tz = ux - un * nx, uy - un * ny, uz - un * nz          # u0_t
        wx, wy, wz = w0[0], w0[1], w0[2]
        sx = tx - r * (wy * nz - wz * ny)                               # the slip
        sy = ty - r * (wz * nx - wx * nz)
        sz = tz - r * (wx * ny - wy * nx)
        cx, cy, cz = dx - yn * nx - tx, dy - yn * ny - ty, dz - yn * nz - tz
        slip = math.sqrt(sx * sx + sy * sy + sz * sz)
        if slip > 1e-9:
            ex, ey, ez = sx / slip, sy / slip, sz / slip
        else:                            # no slip: any axis in the face
            ex, ey, ez = (ny, -nx, 0.0) if abs(nz) < 0.9 else (0.0, nz, -ny)
            e = math.sqrt(ex * ex + ey * ey + ez * ez)
            ex, ey, ez = ex / e, ey / e, ez / e
        fx, fy, fz = ny * ez - nz * ey, nz * ex - nx * ez, nx * ey - ny * ex   # n x e
        y1 = cx * ex + cy * ey + cz * ez
        y2 = cx * fx + cy * fy + cz * fz
        k_v = theta[2]
        sc_e, sc_v = opt.hit_scatter
        s_t2 = s_out * s_out + ((1.0 - k_v) * s_in) ** 2 + (k_v * r * s_w) ** 2
        n0, n1, n2 = s_n2 + (q * sc_e) ** 2, s_t2 + (slip * sc_v) ** 2, s_t2
        # the random walk of wear, then the Kalman update of the strike: the rows of H are
        # h0 = (q, c, 0), h1 = (0, 0, -slip) and h2 = 0 (the cross-slip row tests only)
        c = (q - RESTITUTION_REFERENCE_SPEED) * q
        pm = (self.covariance + self._process).tolist()
        a = [q * pm[i][0] + c * pm[i][1] for i in range(3)]           # P h0
        b = [-slip * pm[i][2] for i in range(3)]                      # P h1
        s00 = q * a[0] + c * a[1] + n0
        s01 = -slip * a[2]
        s11 = -slip * b[2] + n1
        det = s00 * s11 - s01 * s01
        v0_ = yn - (q * theta[0] + c * theta[1])
        v1_ = y1 + slip * theta[2]
        z0 = (s11 * v0_ - s01 * v1_) / det                           # S^-1 (innovation)
        z1 = (s00 * v1_ - s01 * v0_) / det
        d2 = v0_ * z0 + v1_ * z1 + y2 * y2 / n2
        if not d2 <= opt.gate:
            return self._refuse('inconsistent', f'innovation d2 {d2:.1f} over the gate '
                                f'{opt.gate:.1f} (an edge hit, a net ball or a bad fit of '
                                'the return)')
        step = [a[i] * z0 + b[i] * z1 for i in range(3)]              # P H' S^-1 innovation
        # its size in SD of the estimate: step' P^-1 step = z' H P H' z
        size2 = (z0 * (q * a[0] + c * a[1]) * z0 + 2.0 * z0 * (-slip * a[2]) * z1
                 + z1 * (-slip * b[2]) * z1)
        size = math.sqrt(max(0.0, size2))
        frac = min(1.0, opt.max_step_sd / size) if size > 0.0 else 1.0
        i00, i01, i11 = s11 / det, -s01 / det, s00 / det             # S^-1 (2x2)
        new = []
        for i, (lo, hi) in enumerate(BOUNDS):
            new.append(min(hi, max(lo, float(theta[i]) + frac * step[i])))
        cov = [[pm[i][j] - frac * (a[i] * (i00 * a[j] + i01 * b[j])
                                   + b[i] * (i01 * a[j] + i11 * b[j]))
                for j in range(3)] for i in range(3)]
        self.theta = np.array(new)
        cov = np.array(cov)
        self.covariance = 0.5 * (cov + cov.T)
        self.used += 1
        self.last_reason = '' if frac == 1.0 else (f'used, its step bounded to '
                                                   f'{opt.max_step_sd:g} SD')
        return True

    # -- the file --------------------------------------------------------------------------

    def to_dict(self) -> Dict[str, object]:
        """The estimate as the file holds it."""
        coefficients = dict(zip(COEFFICIENTS, self.theta.tolist()))
        return {'format': FILE_FORMAT, 'coefficients': coefficients,
                'covariance': self.covariance.tolist(), 'used': self.used,
                'refused': dict(self.refused), 'nominal': asdict(self.config.racket),
                'saved': time.strftime('%Y-%m-%dT%H:%M:%S%z')}

    def save(self, path: PathLike) -> Path:
        """Write the estimate to `path` (JSON, written to a temporary file then renamed)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + '.', suffix='.tmp')
        try:
            with os.fdopen(fd, 'w') as fh:
                json.dump(self.to_dict(), fh, indent=1)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    def restore(self, data: Dict[str, object], source: str = 'the estimate') -> None:
        """Take the estimate of :meth:`to_dict`; ValueError names what is wrong (the
        estimator is left as it was)."""
        if not isinstance(data, dict) or data.get('format') != FILE_FORMAT:
            raise ValueError(f'{source}: not a {FILE_FORMAT} file')
        try:
            coeffs = data['coefficients']
            theta = np.array([float(coeffs[k]) for k in COEFFICIENTS])
            cov = np.array(data['covariance'], dtype=float)
            used = int(data.get('used', 0))
            refused = {k: int(data.get('refused', {}).get(k, 0)) for k in REFUSALS}
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f'{source}: malformed estimate ({exc!r})') from None
        if cov.shape != (3, 3) or not (np.all(np.isfinite(cov)) and np.all(np.isfinite(theta))):
            raise ValueError(f'{source}: coefficients or covariance not finite, or not 3x3')
        if not np.all(np.linalg.eigvalsh(0.5 * (cov + cov.T)) > 0.0):
            raise ValueError(f'{source}: the covariance is not positive definite')
        for value, name, (lo, hi) in zip(theta, COEFFICIENTS, BOUNDS):
            if not lo <= value <= hi:
                raise ValueError(f'{source}: {name} {value} outside [{lo}, {hi}]')
        self.theta, self.covariance = theta, 0.5 * (cov + cov.T)
        self.used, self.refused = used, refused
        self.last_reason = ''

    def load(self, path: PathLike) -> None:
        """Read an estimate written by :meth:`save`; ValueError (one line, naming the file)
        for a missing, unreadable or malformed one."""
        try:
            with open(path, encoding='utf-8') as fh:
                data = json.load(fh)
        except OSError as exc:
            raise ValueError(f'{path}: cannot read ({exc.strerror or exc})') from None
        except ValueError as exc:
            raise ValueError(f'{path}: not JSON ({exc})') from None
        self.restore(data, str(path))
