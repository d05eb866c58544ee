"""Pure core of the fusion node: per-camera detections in, 3D ball states out.

Pieces, each usable alone:

* :class:`~pp_vision.grouping.FrameGrouper` collects the detections of one instant from
  every camera by their stamps and emits the group once it is complete, or complete as it
  will be (a camera skipped that frame), in stamp order; bad stamps never stop it.
* :class:`~pp_vision.triangulation.Triangulator` turns a group into a 3D point.
* :class:`TrajectorySegmenter` gives each point the id of the ball's trajectory (a new id per
  served or returned-back ball).
* :class:`VelocityEstimator` differentiates a sliding second-order polynomial fit of position
  against time (paper 002 fits the initial trajectory with three second-order polynomials of
  time, its Eqs. 18-19), restarting at a bounce so no fit straddles it.
* :class:`FusionCore` wires them: ``add(camera, stamp, found, u, v)`` per detection message.
  Bad input (see :class:`FusionCore`) is counted by kind in ``FusionCore.faults``
  (pp_common.faults.FaultLog), never a stuck camera or a poisoned state.

Time is always passed in (detection stamps [s]); nothing here reads a clock.
"""

from dataclasses import dataclass
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_common.faults import FaultLog
from pp_physics.envelope import Envelope
from pp_physics.geometry import BOUNCE_Z_LIVE, NET_X
from pp_vision.camera import BALL_RADIUS
from pp_vision.grouping import finite, FrameGrouper, Group, GROUPER_FAULTS
from pp_vision.rig import Rig
from pp_vision.triangulation import FusedPoint, TriangulationConfig, Triangulator

#: [m/s] a bounce is only looked for when the fitted fall is faster than this (not for a ball
#: rolling or lying on the table, whose fitted vz is noise).
MIN_FALL_SPEED = 0.5


def _positive(value: Any, name: str) -> float:
    """``value`` as a finite float > 0, else ValueError naming ``name``."""
    v = finite(value, name)
    if not v > 0.0:
        raise ValueError(f'{name}: must be > 0, got {value!r}')
    return v


def _point(p: Any, name: str = 'p') -> np.ndarray:
    """``p`` as a finite (3,) float array, else ValueError naming ``name``."""
    try:
        arr = np.asarray(p, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name}: expected 3 numbers, got {p!r}') from exc
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f'{name}: expected 3 finite numbers, got {p!r}')
    return arr


# ====================================================================== velocity
class VelocityEstimator:
    """Velocity from a sliding polynomial fit of position against time.

    Paper 002 fits each coordinate of the initial trajectory with a second-order polynomial
    of time and differentiates it (its Eqs. 18-19). Here the last ``window`` points of the
    current flight are fitted and the derivative is taken at the newest point. A bounce
    breaks the polynomial model, so the fit restarts there: when, near the table (new
    ``z < bounce_z``), a descending ball (fitted ``vz < -MIN_FALL_SPEED``) either rises or, by the
    current fit, would have reached the table (centre below ``BALL_RADIUS``) by now; the fit
    then restarts from the new point alone, so it never straddles the bounce. A point further
    from the fit's prediction than ``break_residual + break_speed * dt`` (a stroke, a velocity
    change of more than ``break_speed`` over the ``dt`` since the last point) restarts it too;
    a stroke just before a frame can go unnoticed for that one frame, whose estimate then
    mixes both flights, and the fit restarts at the next one.
    """

    def __init__(self, window: int = 7, order: int = 2, bounce_z: float = BOUNCE_Z_LIVE,
                 break_residual: float = 0.03, break_speed: float = 1.0) -> None:
        """Fit polynomials of ``order`` over at most ``window`` points.

        ``bounce_z`` [m]: ball-centre height below which a bounce is looked for (default
        pp_physics.geometry.BOUNCE_Z_LIVE, the threshold of a bounce found as it happens);
        ``break_residual`` [m] and ``break_speed`` [m/s]: the prediction error that restarts
        the fit is ``break_residual + break_speed * dt`` (``inf`` never restarts).
        """
        if isinstance(order, bool) or not isinstance(order, int) or order < 1:
            raise ValueError(f'order: must be an integer >= 1, got {order!r}')
        if isinstance(window, bool) or not isinstance(window, int) or window < order + 2:
            raise ValueError(f'window: must be an integer >= order + 2 = {order + 2}, got '
                             f'{window!r}')
        self.window = window
        self.order = order
        self.bounce_z = _positive(bounce_z, 'bounce_z')
        for key, val in (('break_residual', break_residual), ('break_speed', break_speed)):
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not val > 0.0:
                raise ValueError(f'{key}: must be > 0 (inf allowed), got {val!r}')
        self.break_residual = float(break_residual)
        self.break_speed = float(break_speed)
        self._t: List[float] = []
        self._p: List[np.ndarray] = []
        #: Number of restarts at a detected bounce or stroke since construction.
        self.restarts = 0

    def reset(self) -> None:
        """Forget the current trajectory."""
        self._t.clear()
        self._p.clear()

    @property
    def n_points(self) -> int:
        """Points in the current fit."""
        return len(self._t)

    def _fit(self) -> Optional[np.ndarray]:
        """Polynomial coefficients (order+1, 3), highest power first, in ``t - t_newest``."""
        n = len(self._t)
        if n < 2:
            return None
        deg = min(self.order, n - 1)
        t = np.asarray(self._t) - self._t[-1]
        V = np.vander(t, deg + 1)
        coef, *_ = np.linalg.lstsq(V, np.asarray(self._p), rcond=None)
        return coef

    def _is_break(self, t: float, p: np.ndarray) -> bool:
        """Whether the new point starts a new flight (bounce or stroke)."""
        if not self._t:
            return False
        coef = self._fit()
        last = self._p[-1]
        if coef is None:
            # With one previous point there is no fitted velocity yet.
            return False
        dt = t - self._t[-1]
        deg = coef.shape[0] - 1
        pred = np.vander(np.array([dt]), deg + 1)[0] @ coef
        vz = coef[-2, 2]                     # derivative at the newest point
        if vz < -MIN_FALL_SPEED and p[2] < self.bounce_z \
                and (p[2] > last[2] or pred[2] < BALL_RADIUS):
            return True
        return bool(np.linalg.norm(p - pred) > self.break_residual + self.break_speed * dt)

    def update(self, t: float, p: Sequence[float]) -> Optional[np.ndarray]:
        """Add the point ``p`` [m] at ``t`` [s]; the velocity [m/s] at ``t`` or None.

        None until the current flight has ``order + 2`` points. Raises ValueError for a
        non-finite point or a time not after the previous one.
        """
        t = finite(t, 't')
        p = _point(p)
        if self._t and not t > self._t[-1]:
            raise ValueError(f't: {t} is not after the previous time {self._t[-1]}')
        if self._is_break(t, p):
            self.restarts += 1
            self.reset()
        self._t.append(t)
        self._p.append(p)
        if len(self._t) > self.window:
            del self._t[0]
            del self._p[0]
        if len(self._t) < self.order + 2:
            return None
        coef = self._fit()
        return coef[-2].copy()


# ====================================================================== segmentation
class TrajectorySegmenter:
    """Assigns a trajectory id to each fused point; a new id for each new ball in play.

    A new id starts at the first point, after more than ``gap`` [s] without points, when the
    point is more than ``jump`` [m] from where the last two points predict it, or when the
    ball, after moving toward +x (returned by the robot) beyond ``far_x``, comes back toward
    -x from the far side (the opponent's stroke or a new serve): the point is more than
    ``reverse_margin`` [m] short of the largest x of the +x run. The robot's stroke (-x to
    +x) keeps the id: an id is one incoming ball and its return.
    """

    def __init__(self, gap: float = 0.15, jump: float = 0.5, far_x: float = NET_X,
                 min_run: float = 0.1, reverse_margin: float = 0.03) -> None:
        """Segment with the thresholds above; ``min_run`` [m] of +x travel marks a return."""
        self.gap = _positive(gap, 'gap')
        self.jump = _positive(jump, 'jump')
        self.far_x = finite(far_x, 'far_x')
        self.min_run = _positive(min_run, 'min_run')
        self.reverse_margin = _positive(reverse_margin, 'reverse_margin')
        self.trajectory_id = -1
        self._t: List[float] = []
        self._p: List[np.ndarray] = []
        self._run_start = math.nan      # x where the current +x run began
        self._run_max = math.nan        # largest x of the current +x run

    def reset(self) -> None:
        """Forget the current trajectory; the next point starts a new id."""
        self._t.clear()
        self._p.clear()
        self._run_start = math.nan
        self._run_max = math.nan

    def _is_new(self, t: float, p: np.ndarray) -> bool:
        """Whether ``p`` at ``t`` starts a new trajectory."""
        if not self._t:
            return True
        dt = t - self._t[-1]
        if dt > self.gap:
            return True
        pred = self._p[-1]
        if len(self._t) >= 2:
            pred = pred + (self._p[-1] - self._p[-2]) * dt / (self._t[-1] - self._t[-2])
        if np.linalg.norm(p - pred) > self.jump:
            return True
        returned = self._run_max - self._run_start >= self.min_run
        return returned and self._run_max > self.far_x \
            and p[0] < self._run_max - self.reverse_margin

    def update(self, t: float, p: Sequence[float]) -> int:
        """Trajectory id (0, 1, ...) of the point ``p`` [m] at time ``t`` [s].

        Raises ValueError for a non-finite point or a time not after the previous one.
        """
        t = finite(t, 't')
        p = _point(p)
        if self._t and not t > self._t[-1]:
            raise ValueError(f't: {t} is not after the previous time {self._t[-1]}')
        if self._is_new(t, p):
            self.reset()
            self.trajectory_id += 1
        x = float(p[0])
        if not self._t or x < self._run_max - self.reverse_margin:
            # First point, or the ball is moving toward -x: a +x run would start here.
            self._run_start = self._run_max = x
        else:
            self._run_max = max(self._run_max, x)
        self._t.append(t)
        self._p.append(p)
        if len(self._t) > 2:
            del self._t[0]
            del self._p[0]
        return self.trajectory_id


# ====================================================================== fusion core
@dataclass(frozen=True, eq=False)
class FusedState:
    """One fused ball state.

    Attributes:
        stamp: [s] mean stamp of the detections.
        trajectory_id: id from :class:`TrajectorySegmenter`.
        position: (3,) table frame [m].
        covariance: (3, 3) position covariance [m^2].
        velocity: (3,) [m/s] or None while the current flight has too few points.
        cameras: cameras the position was computed from.
        reprojection_error: RMS reprojection error [px].
        rejected: cameras whose detection the reprojection gate dropped.
    """

    stamp: float
    trajectory_id: int
    position: np.ndarray
    covariance: np.ndarray
    velocity: Optional[np.ndarray]
    cameras: Tuple[str, ...]
    reprojection_error: float
    rejected: Tuple[str, ...] = ()


#: the kinds of bad input the fusion core counts (FusionCore.faults): a message the node
#: could not read, the grouper's kinds (pp_vision.grouping), a non-boolean ``found``, a ball
#: centre outside its image, a fused point outside the envelope (not published), a fused
#: velocity above its speed limit (published without velocity), numpy floating-point warnings
FUSION_FAULTS = ('malformed',) + GROUPER_FAULTS + (
    'bad_found', 'out_of_image', 'out_of_envelope', 'too_fast', 'numeric')

#: a detected ball centre may lie this fraction of the image size outside the image (a ball
#: cut by the image border) before it is refused
IMAGE_MARGIN = 0.1


class FusionCore:
    """Detections of every camera in, fused ball states out (the fusion node's core).

    Bad input never stops it: a detection with an unknown camera, a non-finite or
    out-of-order stamp or a non-boolean ``found`` is refused (BadInput, a ValueError naming
    the field); a ball centre that is not finite or lies outside its image (beyond
    ``IMAGE_MARGIN``) is taken as not found; bad stamps (far future or past, a camera's
    clock stepping back) are handled by the grouper (pp_vision.grouping) without blocking
    any camera; a fused point outside ``envelope`` is dropped and a fused velocity above its
    speed limit is left out. Each is counted in ``faults`` by kind (``FUSION_FAULTS``) with
    a message saying what was wrong.
    """

    def __init__(self, rig: Rig, triangulation: Optional[TriangulationConfig] = None,
                 tolerance: Optional[float] = None, velocity_window: int = 7,
                 velocity_order: int = 2, segment_gap: float = 0.15, segment_jump: float = 0.5,
                 max_delay: float = 0.1, max_jump: float = 5.0,
                 envelope: Optional[Envelope] = None) -> None:
        """Fuse the detections of the cameras of ``rig``.

        Args:
            rig: the calibrated cameras (names as the detections give them).
            triangulation: how each instant is triangulated (default TriangulationConfig()).
            tolerance: [s] stamps of one instant agree within this (0: equal stamps, as with
                hardware-triggered cameras); None: 0.4 frame periods of the fastest camera.
            velocity_window, velocity_order: the sliding velocity fit (paper 002: order 2).
            segment_gap: [s] time without points that starts a new trajectory id.
            segment_jump: [m] position jump that starts a new trajectory id.
            max_delay: [s, stamp time] an instant is fused at the latest once the rig clock
                is this much past it (a stalled camera).
            max_jump: [s] a detection further than this from the rig clock is not fused
                (far future or past; > max_delay).
            envelope: where a fused ball may be and how fast (default Envelope()).
        """
        self.rig = rig
        self.triangulator = Triangulator(rig, triangulation)
        if tolerance is None:
            tolerance = 0.4 / max(c.fps for c in rig.cameras.values())
        self.faults = FaultLog(FUSION_FAULTS)
        self.grouper = FrameGrouper(rig.names, tolerance, max_delay, max_jump, self.faults)
        self.velocity = VelocityEstimator(velocity_window, velocity_order)
        self.segmenter = TrajectorySegmenter(segment_gap, segment_jump)
        self.envelope = envelope if envelope is not None else Envelope()
        #: Counters for the node to report: groups, fused, not_fused (>= 2 detections but no
        #: consistent point), rejected (detections dropped by the gate), late (detections
        #: arriving after their instant was fused).
        self.stats: Dict[str, int] = {'groups': 0, 'fused': 0, 'not_fused': 0, 'rejected': 0,
                                      'late': 0}

    def set_camera(self, camera) -> None:
        """Triangulate with ``camera`` (a CameraModel of a camera of the rig, by name) from
        now on: new intrinsics, distortion or resolution (a CameraInfo that changed)."""
        self.rig = self.rig.with_camera(camera)
        self.triangulator = Triangulator(self.rig, self.triangulator.config)

    def add(self, camera: str, stamp: float, found: bool, u: float = math.nan,
            v: float = math.nan) -> List[FusedState]:
        """One camera's detection result at ``stamp`` [s]: ball ``found`` at raw (u, v) [px].

        Cameras should report every frame, found or not, so groups complete without waiting.
        Returns the states of the instants completed by this message (often none or one).
        Raises BadInput (a ValueError) naming the field for an unknown camera, a non-finite
        or out-of-order stamp or a non-boolean ``found``; a found ball whose pixels are not
        finite or lie outside the image is counted and taken as not found (the camera did
        report the frame, so its instant need not wait for it).
        """
        f = self.faults
        cam = self.rig.cameras.get(camera)
        if cam is None:
            raise f.refuse('unknown_camera', f'camera: unknown camera {camera!r} (rig has '
                           f'{self.rig.names})')
        try:
            stamp = finite(stamp, 'stamp')
        except ValueError as exc:
            raise f.refuse('non_finite', str(exc)) from exc
        if not isinstance(found, (bool, np.bool_)):
            raise f.refuse('bad_found', f'found: expected a bool, got {found!r}')
        det = None
        if found:
            try:
                det = (finite(u, 'u'), finite(v, 'v'))
            except ValueError as exc:
                f.add('non_finite', f'{exc} from {camera}; taken as not found')
            if det is not None and not self._in_image(cam, *det):
                f.add('out_of_image', f'u, v: ({det[0]:.6g}, {det[1]:.6g}) px from '
                      f'{camera} lies outside its {cam.width}x{cam.height} image; taken '
                      f'as not found')
                det = None
        resets = self.grouper.resets
        groups = self.grouper.add(camera, stamp, det)
        self.stats['late'] = self.grouper.dropped
        if self.grouper.resets != resets:
            # the rig clock went back: the trajectory starts afresh
            self.segmenter.reset()
            self.velocity.reset()
        with f.numeric('triangulation'):
            return self._process(groups)

    @staticmethod
    def _in_image(cam, u: float, v: float) -> bool:
        """Whether (u, v) [px] lies in ``cam``'s image, within ``IMAGE_MARGIN``."""
        mu, mv = IMAGE_MARGIN * cam.width, IMAGE_MARGIN * cam.height
        return (-0.5 - mu <= u <= cam.width - 0.5 + mu
                and -0.5 - mv <= v <= cam.height - 0.5 + mv)

    def flush(self) -> List[FusedState]:
        """Fuse every pending group (e.g. at shutdown or end of a recording)."""
        with self.faults.numeric('triangulation'):
            return self._process(self.grouper.flush())

    def _process(self, groups: List[Group]) -> List[FusedState]:
        """Triangulate, segment and differentiate the emitted groups."""
        out = []
        for g in groups:
            self.stats['groups'] += 1
            obs = {n: d for n, d in g.observations.items() if d is not None}
            point: Optional[FusedPoint] = None
            if len(obs) >= self.triangulator.config.min_cameras:
                point = self.triangulator.triangulate(obs)
            if point is None:
                if len(obs) >= 2:
                    self.stats['not_fused'] += 1
                continue
            self.stats['fused'] += 1
            self.stats['rejected'] += len(point.rejected)
            problem = self.envelope.position_problem(point.position)
            if problem is not None:
                self.faults.add('out_of_envelope', f'fused point at {g.stamp:.9g} s from '
                                f'{list(point.cameras)}: {problem}; not published')
                continue
            previous = self.segmenter.trajectory_id
            tid = self.segmenter.update(g.stamp, point.position)
            if tid != previous:
                self.velocity.reset()
            vel = self.velocity.update(g.stamp, point.position)
            if vel is not None:
                problem = self.envelope.speed_problem(vel)
                if problem is not None:
                    self.faults.add('too_fast', f'fused velocity at {g.stamp:.9g} s: '
                                    f'{problem}; published without velocity')
                    vel = None
            out.append(FusedState(stamp=g.stamp, trajectory_id=tid, position=point.position,
                                  covariance=point.covariance, velocity=vel,
                                  cameras=point.cameras,
                                  reprojection_error=point.reprojection_error,
                                  rejected=point.rejected))
        return out
