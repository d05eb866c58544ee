"""What the rally looks like as markers: the scene of the viz node, built from plain data.

The viz node (pp_viz.viz_node) hands this core what it receives (ball states,
predictions, strike goals, referee verdicts: positions as (x, y, z) in the world frame,
stamps and the node's time `now` in seconds) and publishes what `Visualizer.take(now)`
returns as a visualization_msgs/MarkerArray. Nothing here imports ROS.

Each array `take` returns is the whole scene (table and net included), so that a
subscriber that joins late, or a reader of a recorded bag, gets everything from one
message: it starts with a DELETEALL when a new ball (trajectory id) has started, then a
DELETE for each marker sent before that is no longer in the scene, then the scene. A
marker of a ball carries a lifetime (RViz and Foxglove drop it when nothing refreshes it)
and leaves the scene here when its lifetime has run out.

Namespaces (one marker each, id 0, unless said): `table` (0 the playing surface, 1 the
white lines), `net`, `ball`, `fused_path` (the last `trail_duration` of fused states),
`predicted_path`, `strike_point`, `racket` (a flat cylinder, its axis the face normal),
`target`, `predicted_landing`, `landing` and `verdict` (the referee's last verdict, text).
"""

import math
from collections import deque
from dataclasses import dataclass, field, fields
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from pp_physics.params import BallParams, TableParams
from pp_physics.racket_pose import matrix_from_quaternion, quaternion_from_matrix

Vec3 = Tuple[float, float, float]
Quat = Tuple[float, float, float, float]
Rgba = Tuple[float, float, float, float]

#: marker kinds (the node maps them to visualization_msgs/Marker types and actions)
SPHERE, CUBE, CYLINDER, LINE_STRIP, LINE_LIST, TEXT = (
    'sphere', 'cube', 'cylinder', 'line_strip', 'line_list', 'text')
DELETE, DELETE_ALL = 'delete', 'delete_all'

NS_TABLE, NS_NET, NS_BALL, NS_TRAIL = 'table', 'net', 'ball', 'fused_path'
NS_PREDICTION, NS_STRIKE, NS_RACKET = 'predicted_path', 'strike_point', 'racket'
NS_TARGET, NS_PREDICTED_LANDING = 'target', 'predicted_landing'
NS_LANDING, NS_VERDICT = 'landing', 'verdict'

#: the referee's outcomes by their names in pp_msgs/RefereeResult (OUTCOME_<NAME>)
OUTCOME_COLOURS: Dict[str, Rgba] = {
    'returned': (0.1, 0.8, 0.2, 1.0), 'missed': (0.6, 0.2, 0.8, 1.0),
    'net': (1.0, 0.55, 0.0, 1.0), 'out': (0.9, 0.1, 0.1, 1.0),
    'no_goal': (0.5, 0.5, 0.5, 1.0), 'serve_fault': (0.55, 0.35, 0.15, 1.0)}
UNKNOWN_OUTCOME_COLOUR: Rgba = (0.0, 0.0, 0.0, 1.0)

_TABLE_BLUE: Rgba = (0.05, 0.2, 0.5, 1.0)
_WHITE: Rgba = (1.0, 1.0, 1.0, 1.0)
_NET_GREY: Rgba = (0.85, 0.85, 0.85, 0.6)
_BALL_ORANGE: Rgba = (1.0, 0.5, 0.0, 1.0)
_TRAIL_ORANGE: Rgba = (1.0, 0.7, 0.3, 0.9)
_PREDICTED_CYAN: Rgba = (0.0, 0.8, 1.0, 0.9)
_STRIKE_MAGENTA: Rgba = (1.0, 0.0, 0.8, 1.0)
_RACKET_RED: Rgba = (0.8, 0.05, 0.05, 0.8)
_TARGET_YELLOW: Rgba = (1.0, 0.9, 0.0, 0.8)
#: [m] thickness of the table slab drawn below the surface, and lifts above it that keep
#: flat markers from flickering into the surface
_TABLE_THICKNESS = 0.03
_LIFT = 0.002
#: [m] marker sizes of points on the table: the target disc and the landing spheres
_TARGET_DIAMETER = 0.10
_POINT_DIAMETER = 0.03
#: Ry(+90 deg): takes a marker's z axis (a cylinder's axis) to the racket's x_r
_Z_TO_X = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class VizConfig:
    """Sizes and times of the markers (SI units); the node's parameters of the same names."""

    frame_id: str = 'table'
    rate: float = 30.0                  #: [Hz] most arrays per second (updates coalesce)
    trail_duration: float = 1.0         #: [s] of fused states in the recent path (stamps)
    lifetime: float = 1.0               #: [s] of a ball's markers without a refresh
    result_lifetime: float = 5.0        #: [s] of the referee's verdict markers
    ball_diameter: float = 2.0 * BallParams().radius    #: [m]
    racket_diameter: float = 0.15       #: [m]
    racket_thickness: float = 0.01      #: [m]
    line_width: float = 0.008           #: [m] of the paths
    max_points: int = 100               #: most points of a path (evenly thinned out)
    table: TableParams = field(default_factory=TableParams)

    def __post_init__(self) -> None:
        if not isinstance(self.frame_id, str) or not self.frame_id:
            raise ValueError(f'VizConfig.frame_id must be a non-empty string, '
                             f'got {self.frame_id!r}')
        for f in fields(self):
            if f.name in ('frame_id', 'table', 'max_points'):
                continue
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'VizConfig.{f.name} must be a finite number > 0, '
                                 f'got {value!r}')
        if not (isinstance(self.max_points, int) and self.max_points >= 2):
            raise ValueError(f'VizConfig.max_points must be an integer >= 2, '
                             f'got {self.max_points!r}')


@dataclass(frozen=True)
class MarkerSpec:
    """One marker as plain data: what visualization_msgs/Marker holds, in SI units.

    `stamp` is the stamp of the input the marker shows [s] (0 for the static table: the
    newest transform); `lifetime` [s], 0 = forever; `orientation` (x, y, z, w).
    """

    ns: str
    id: int
    kind: str
    stamp: float = 0.0
    position: Vec3 = (0.0, 0.0, 0.0)
    orientation: Quat = (0.0, 0.0, 0.0, 1.0)
    scale: Vec3 = (1.0, 1.0, 1.0)
    color: Rgba = _WHITE
    lifetime: float = 0.0
    points: Tuple[Vec3, ...] = ()
    text: str = ''

    @property
    def key(self) -> Tuple[str, int]:
        """(ns, id): what RViz names a marker by."""
        return (self.ns, self.id)


def _vec3(value, name: str) -> Vec3:
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f'{name} must be 3 finite numbers, got {value!r}')
    return (float(v[0]), float(v[1]), float(v[2]))


def _points(values, name: str) -> np.ndarray:
    """The finite rows of an (N, 3) array; ValueError naming `name` for another shape."""
    p = np.asarray(values, dtype=float)
    if p.size == 0:
        return np.zeros((0, 3))
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f'{name} must have shape (N, 3), got {p.shape}')
    return p[np.all(np.isfinite(p), axis=1)]


def thin_out(points: np.ndarray, max_points: int) -> Tuple[Vec3, ...]:
    """At most `max_points` of `points` (N, 3), evenly spaced by index, first and last
    kept, as a tuple of (x, y, z)."""
    p = np.asarray(points, dtype=float)
    if len(p) > max_points:
        p = p[np.round(np.linspace(0, len(p) - 1, max_points)).astype(int)]
    return tuple(map(tuple, p.tolist()))


def cylinder_orientation(racket_quaternion) -> Quat:
    """Orientation of a CYLINDER marker (axis = its z) whose axis is the racket's face
    normal x_r, for the racket frame's quaternion (x, y, z, w); ValueError unless unit."""
    rot = matrix_from_quaternion(racket_quaternion) @ _Z_TO_X
    q = quaternion_from_matrix(rot)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def table_markers(table: TableParams = TableParams()) -> List[MarkerSpec]:
    """The static scene: the playing surface (a slab whose top is z = 0), its white lines
    (side, end and centre lines) and the net (its overhang included), lifetime forever."""
    length, half = table.length, table.half_width
    surface = MarkerSpec(NS_TABLE, 0, CUBE, position=(length / 2, 0.0, -_TABLE_THICKNESS / 2),
                         scale=(length, table.width, _TABLE_THICKNESS), color=_TABLE_BLUE)
    z = _LIFT
    corners = [(0.0, -half, z), (length, -half, z), (length, half, z), (0.0, half, z)]
    segments = []
    for a, b in zip(corners, corners[1:] + corners[:1]):
        segments += [a, b]
    segments += [(0.0, 0.0, z), (length, 0.0, z)]
    lines = MarkerSpec(NS_TABLE, 1, LINE_LIST, scale=(0.02, 0.0, 0.0), color=_WHITE,
                       points=tuple(segments))
    net_half = table.net_half_length
    net = MarkerSpec(NS_NET, 0, CUBE, position=(table.net_x, 0.0, table.net_height / 2),
                     scale=(0.005, 2.0 * net_half, table.net_height), color=_NET_GREY)
    return [surface, lines, net]


@dataclass
class _Shown:
    """A marker of the scene: how to build it (when an array is taken, so that the inputs
    between two arrays cost little), its lifetime [s] and when (`now`) it was refreshed."""

    make: Callable[[], MarkerSpec]
    lifetime: float
    updated: float


class Visualizer:
    """The scene of the rally: feed it inputs, `take(now)` the arrays to publish.

    Inputs of a ball other than the current one start a new ball (a DELETEALL, the ball's
    markers cleared), unless the id is that of a ball that ended less than `lifetime`
    ago: such late messages are dropped (an id seen again later, after a restart of
    fusion say, is a new ball). Goals start no ball; a verdict is shown for any ball.
    """

    def __init__(self, config: VizConfig = VizConfig()) -> None:
        self.config = config
        self._static = table_markers(config.table)
        self._shown: Dict[Tuple[str, int], _Shown] = {}
        self._trail: deque = deque()
        self.trajectory_id: Optional[int] = None
        self._finished: Dict[int, float] = {}      # ended ball -> `now` it ended
        self._delete_all = False
        self._dirty = True               # the first take publishes the table
        self._sent: set = set()
        self.dropped = 0                 # inputs of balls that had ended

    # -- inputs ----------------------------------------------------------------------------

    def _ball(self, now: float, trajectory_id: int, starts: bool) -> bool:
        """Whether an input of ball `trajectory_id` belongs to the current ball (after
        starting it if `starts` allows); counts the dropped ones."""
        tid = int(trajectory_id)
        if tid == self.trajectory_id:
            return True
        late = now - self._finished.get(tid, -math.inf) < self.config.lifetime
        if not starts or late:
            self.dropped += 1
            return False
        if self.trajectory_id is not None:
            self._finished = {k: t for k, t in self._finished.items()
                              if now - t < self.config.lifetime}
            self._finished[self.trajectory_id] = float(now)
            self._delete_all = True
        self.trajectory_id = tid
        self._trail.clear()
        results = (NS_LANDING, NS_VERDICT)
        self._shown = {k: v for k, v in self._shown.items() if k[0] in results}
        return True

    def _show(self, now: float, spec: MarkerSpec) -> None:
        self._shown[spec.key] = _Shown(lambda: spec, spec.lifetime, float(now))
        self._dirty = True

    def _show_path(self, now: float, ns: str, stamp: float, points: Callable[[], np.ndarray],
                   color: Rgba) -> None:
        """A LINE_STRIP of `points()` (called when the array is taken), thinned out."""
        c = self.config

        def make() -> MarkerSpec:
            return MarkerSpec(ns, 0, LINE_STRIP, stamp=float(stamp),
                              scale=(c.line_width, 0.0, 0.0), color=color,
                              lifetime=c.lifetime, points=thin_out(points(), c.max_points))
        self._shown[(ns, 0)] = _Shown(make, c.lifetime, float(now))
        self._dirty = True

    def _hide(self, *namespaces: str) -> None:
        for key in [k for k in self._shown if k[0] in namespaces]:
            del self._shown[key]
            self._dirty = True

    def _sphere(self, ns: str, stamp: float, position, diameter: float, color: Rgba,
                lifetime: Optional[float] = None) -> MarkerSpec:
        return MarkerSpec(ns, 0, SPHERE, stamp=float(stamp), position=_vec3(position, ns),
                          scale=(diameter,) * 3, color=color,
                          lifetime=self.config.lifetime if lifetime is None else lifetime)

    def on_state(self, now: float, trajectory_id: int, stamp: float, position) -> None:
        """A fused ball state: the ball sphere and the recent fused path."""
        p = _vec3(position, 'position')
        if not self._ball(now, trajectory_id, starts=True):
            return
        c = self.config
        self._show(now, self._sphere(NS_BALL, stamp, p, c.ball_diameter, _BALL_ORANGE))
        self._trail.append((float(stamp), p))
        while self._trail and self._trail[0][0] < float(stamp) - c.trail_duration:
            self._trail.popleft()
        if len(self._trail) >= 2:
            trail = self._trail
            self._show_path(now, NS_TRAIL, stamp, lambda: np.array([q for _, q in trail]),
                            _TRAIL_ORANGE)

    def on_prediction(self, now: float, trajectory_id: int, stamp: float, points,
                      strike_point=None) -> None:
        """A prediction: its sampled path and its strike point (None: no strike)."""
        path = _points(points, 'points')
        strike = None if strike_point is None else _vec3(strike_point, 'strike_point')
        if not self._ball(now, trajectory_id, starts=True):
            return
        if len(path) >= 2:
            self._show_path(now, NS_PREDICTION, stamp, lambda: path, _PREDICTED_CYAN)
        else:
            self._hide(NS_PREDICTION)
        if strike is None:
            self._hide(NS_STRIKE)
        else:
            self._show(now, self._sphere(NS_STRIKE, stamp, strike, self.config.ball_diameter,
                                         _STRIKE_MAGENTA))

    def on_goal(self, now: float, trajectory_id: int, stamp: float, ok: bool,
                racket_position=None, racket_orientation=None, target=None,
                predicted_landing=None) -> None:
        """A strike goal: the racket (only for an executable goal, `ok`), the landing
        target and where the planner expects the return to land. A goal that is not ok
        withdraws the racket and the predicted landing of the ball's earlier goals."""
        if not self._ball(now, trajectory_id, starts=False):
            return
        c = self.config
        if target is not None:
            t = _vec3(target, 'target')
            self._show(now, MarkerSpec(
                NS_TARGET, 0, CYLINDER, stamp=float(stamp), position=(t[0], t[1], _LIFT),
                scale=(_TARGET_DIAMETER, _TARGET_DIAMETER, _LIFT), color=_TARGET_YELLOW,
                lifetime=c.lifetime))
        if not ok:
            self._hide(NS_RACKET, NS_PREDICTED_LANDING)
            return
        orientation = cylinder_orientation(racket_orientation)
        self._show(now, MarkerSpec(
            NS_RACKET, 0, CYLINDER, stamp=float(stamp),
            position=_vec3(racket_position, 'racket_position'), orientation=orientation,
            scale=(c.racket_diameter, c.racket_diameter, c.racket_thickness),
            color=_RACKET_RED, lifetime=c.lifetime))
        if predicted_landing is not None:
            self._show(now, self._sphere(NS_PREDICTED_LANDING, stamp, predicted_landing,
                                         _POINT_DIAMETER, _PREDICTED_CYAN))

    def on_result(self, now: float, trajectory_id: int, stamp: float, outcome: str,
                  landing=None, landing_error: Optional[float] = None) -> None:
        """The referee's verdict on a ball: where it landed (None: it did not) and a text
        line, kept for `result_lifetime`."""
        c = self.config
        colour = OUTCOME_COLOURS.get(outcome, UNKNOWN_OUTCOME_COLOUR)
        text = f'ball {int(trajectory_id)}: {outcome}'
        if landing is None:
            self._hide(NS_LANDING)
        else:
            self._show(now, self._sphere(NS_LANDING, stamp, landing, _POINT_DIAMETER, colour,
                                         c.result_lifetime))
            if landing_error is not None and math.isfinite(landing_error):
                text += f', {1000.0 * landing_error:.0f} mm from the target'
        above = (c.table.length * 0.75, 0.0, 0.5)
        self._show(now, MarkerSpec(NS_VERDICT, 0, TEXT, stamp=float(stamp), position=above,
                                   scale=(0.0, 0.0, 0.08), color=colour,
                                   lifetime=c.result_lifetime, text=text))

    # -- output ----------------------------------------------------------------------------

    def scene(self, now: float) -> List[MarkerSpec]:
        """The markers live at `now`: the table, then those whose lifetime has not run out
        (each marker's lifetime counts from its last refresh)."""
        live = [(key, s.make) for key, s in self._shown.items()
                if s.lifetime == 0.0 or now - s.updated < s.lifetime]
        return self._static + [make() for _, make in sorted(live, key=lambda k: k[0])]

    def take(self, now: float) -> Optional[List[MarkerSpec]]:
        """The array to publish at `now`, or None when nothing changed since the last one
        (no input, no marker expired): DELETEALL if a new ball started, DELETE for each
        marker that left the scene, then the whole scene."""
        scene = self.scene(now)
        keys = {m.key for m in scene}
        if not (self._dirty or self._delete_all or keys != self._sent):
            return None
        out: List[MarkerSpec] = []
        if self._delete_all:
            out.append(MarkerSpec('', 0, DELETE_ALL))
        else:
            out += [MarkerSpec(ns, i, DELETE) for ns, i in sorted(self._sent - keys)]
        self._delete_all = self._dirty = False
        self._sent = keys
        self._shown = {k: v for k, v in self._shown.items() if k in keys}
        return out + scene
