"""The static scene behind the ball, as data: room, table, net, robot, player and distractors.

Everything the simulated cameras see besides the ball is described here and drawn by
:mod:`pp_sim.raycast`: the room shell (floor, walls, ceiling), flat-coloured primitives
(boxes, spheres, capsules) for the table, its frame, legs and net posts, low barriers and,
with ``clutter``, a robot, a player, a coach and objects chosen to tempt a ball detector
(orange and red things that are not round, round things of the wrong colour), the net
(a translucent plane with an opaque tape), and the look of the whole (:class:`SceneConfig`).

Everything is in the ``table`` frame (origin at the centre of the robot's end line on the
playing surface, +x toward the opponent, +y robot's left, +z up; floor at z = -0.76 m).
Colours are BGR, 0-255. The table and net dimensions are the game's, from
:mod:`pp_physics.geometry`; the rest is scenery.
"""

from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np

from pp_physics.geometry import NET_HALF_LENGTH, NET_HEIGHT, NET_X, TABLE_LENGTH
from pp_physics.params import TableParams

_TABLE = TableParams()
#: Half the playing surface width [m] (side lines at y = +-TABLE_HALF_WIDTH).
TABLE_HALF_WIDTH = _TABLE.half_width
#: Playing surface above the floor [m].
TABLE_HEIGHT = _TABLE.height_above_floor
#: Floor height in the table frame [m].
FLOOR_Z = -TABLE_HEIGHT
#: Thickness of the table's top slab [m].
TABLE_THICKNESS = 0.025
#: White band at the top of the net [m].
NET_TAPE = 0.015
#: Width of the white edge lines [m] (ITTF: 2 cm).
EDGE_LINE_WIDTH = 0.02
#: Width of the centre line [m] (ITTF: 3 mm).
CENTRE_LINE_WIDTH = 0.003

BGR = Tuple[int, int, int]
Point3 = Tuple[float, float, float]


# ---------------------------------------------------------------------- primitives
@dataclass(frozen=True)
class Box:
    """Axis-aligned box between corners ``lo`` and ``hi`` [m] with a flat colour."""

    lo: Point3
    hi: Point3
    bgr: BGR
    name: str = ''


@dataclass(frozen=True)
class Sphere:
    """Sphere of ``radius`` [m] at ``center`` [m] with a flat colour."""

    center: Point3
    radius: float
    bgr: BGR
    name: str = ''


@dataclass(frozen=True)
class Capsule:
    """Segment ``a``-``b`` [m] swept by a sphere of ``radius`` [m] (limbs, bottles)."""

    a: Point3
    b: Point3
    radius: float
    bgr: BGR
    name: str = ''


Primitive = Union[Box, Sphere, Capsule]


# ---------------------------------------------------------------------- colours
#: Playing surface: ITTF dark blue (the default) and green (also legal).
TABLE_BLUE_BGR = (105, 52, 14)
TABLE_GREEN_BGR = (60, 95, 20)
#: White lines of the table.
LINE_BGR = (232, 232, 232)
#: Mean floor colour (the planks vary around it).
FLOOR_BGR = (92, 96, 104)
#: Direction toward the main light, table frame (not normalised).
LIGHT_DIR = (-0.25, 0.3, 1.0)

#: Room shell: light wall panels, dark skirting, grey ceiling with bright light panels.
WALL_BGR = (170, 185, 195)
SKIRTING_BGR = (60, 60, 65)
CEILING_BGR = (110, 110, 115)
LAMP_BGR = (250, 250, 250)
#: Net: dark translucent mesh under an opaque white tape.
NET_MESH_BGR = (30, 30, 25)
NET_TAPE_BGR = (240, 240, 240)
#: Opacity of the net mesh.
NET_MESH_ALPHA = 0.45

#: Table frame, legs and net posts.
LEG_BGR = (50, 50, 55)
NET_POST_BGR = (35, 70, 20)
BARRIER_BGR = (70, 40, 30)

#: Colours of the distractors.
ORANGE = (20, 120, 245)
RED_ORANGE = (30, 60, 215)
RED = (40, 30, 190)
SKIN = (120, 160, 215)
SKIN_DARK = (80, 115, 165)
WHITE = (235, 235, 235)
TENNIS_YELLOW = (60, 230, 210)
PINK = (170, 110, 235)
GREEN = (70, 160, 60)
BLUE = (190, 90, 20)
DARK = (45, 40, 40)
GREY = (170, 170, 165)


@dataclass
class SceneConfig:
    """Look of the static scene.

    Attributes:
        clutter: add the robot, a player and distracting objects around the table.
        table_bgr: playing-surface colour (ITTF dark blue by default; green also legal).
        line_bgr: colour of the white lines.
        floor_bgr: mean floor colour.
        light_dir: direction toward the main light, table frame (normalised where used).
        ambient: share of light that is not directional, in [0, 1].
        shadow: darkening factor of the floor in shadow (1 = no shadow).
        optics_blur_px: Gaussian blur sigma [px] standing in for lens blur and antialiasing.
        supersample: ray-cast at this many samples per pixel along each axis.
        texture_noise: static per-pixel texture variation [DN].
        objects: primitives to use instead of :data:`CLUTTER_OBJECTS` (``clutter`` is then
            ignored); the table and the room are always there.
        extra_objects: primitives added to the scene whatever ``clutter`` and ``objects``
            say (the harder scene's white and orange things, :data:`HARD_OBJECTS`).
        table_gloss: strength of the ceiling lamps' mirror reflections on the playing
            surface, in [0, 1] (0: a matte table, the default scene).
    """

    clutter: bool = True
    table_bgr: BGR = TABLE_BLUE_BGR
    line_bgr: BGR = LINE_BGR
    floor_bgr: BGR = FLOOR_BGR
    light_dir: Tuple[float, float, float] = LIGHT_DIR
    ambient: float = 0.5
    shadow: float = 0.65
    optics_blur_px: float = 0.6
    supersample: int = 1
    texture_noise: float = 3.0
    objects: Optional[Sequence[Primitive]] = None
    extra_objects: Sequence[Primitive] = ()
    table_gloss: float = 0.0


# ---------------------------------------------------------------------- the default scene
#: Name of the table's top slab: its top face is drawn in ``table_bgr`` with the lines.
TABLE_TOP = 'table_top'


def _leg(x: float, y: float) -> Box:
    """A 5 cm square table leg with its corner at (x, y), floor to frame."""
    return Box((x, y, FLOOR_Z), (x + 0.05, y + 0.05, -0.09), LEG_BGR, 'leg')


_T = TABLE_THICKNESS
_HW = TABLE_HALF_WIDTH
_F = FLOOR_Z

#: The table's top slab, frame, legs and net posts (the net itself is a plane, see raycast).
TABLE_OBJECTS: Tuple[Primitive, ...] = (
    Box((0.0, -_HW, -_T), (TABLE_LENGTH, _HW, 0.0), (0, 0, 0), TABLE_TOP),
    Box((0.1, -_HW + 0.08, -0.09), (TABLE_LENGTH - 0.1, _HW - 0.08, -_T), LEG_BGR, 'frame'),
    _leg(0.25, -_HW + 0.12),
    _leg(0.25, _HW - 0.17),
    _leg(TABLE_LENGTH - 0.3, -_HW + 0.12),
    _leg(TABLE_LENGTH - 0.3, _HW - 0.17),
    Box((NET_X - 0.012, -NET_HALF_LENGTH - 0.025, -0.035),
        (NET_X + 0.012, -NET_HALF_LENGTH, NET_HEIGHT + 0.005), NET_POST_BGR, 'net_post'),
    Box((NET_X - 0.012, NET_HALF_LENGTH, -0.035),
        (NET_X + 0.012, NET_HALF_LENGTH + 0.025, NET_HEIGHT + 0.005), NET_POST_BGR, 'net_post'),
)

#: Low dark barriers around the playing area.
ROOM_OBJECTS: Tuple[Primitive, ...] = (
    Box((-2.6, -3.3, _F), (-2.55, 3.3, _F + 0.7), BARRIER_BGR, 'barrier'),
    Box((5.3, -3.3, _F), (5.35, 3.3, _F + 0.7), BARRIER_BGR, 'barrier'),
    Box((-2.6, -3.35, _F), (5.35, -3.3, _F + 0.7), BARRIER_BGR, 'barrier'),
    Box((-2.6, 3.3, _F), (5.35, 3.35, _F + 0.7), BARRIER_BGR, 'barrier'),
)

#: Robot, player, coach and distractors: orange/red boxes, wrong-colour balls, skin tones.
CLUTTER_OBJECTS: Tuple[Primitive, ...] = (
    # Robot behind its end line: pedestal and a grey arm resting low.
    Box((-0.75, -0.22, _F), (-0.35, 0.22, -0.05), GREY, 'robot_base'),
    Capsule((-0.55, 0.0, -0.05), (-0.55, 0.0, 0.35), 0.08, GREY, 'robot_link1'),
    Capsule((-0.55, 0.0, 0.35), (-0.2, -0.15, 0.45), 0.06, GREY, 'robot_link2'),
    Capsule((-0.2, -0.15, 0.45), (-0.15, -0.3, 0.2), 0.045, GREY, 'robot_link3'),
    Box((-0.19, -0.38, 0.05), (-0.11, -0.22, 0.2), RED, 'paddle'),
    # Opponent player behind the far end line: red-orange shirt, skin arms and head.
    Capsule((3.45, 0.15, _F + 0.05), (3.45, 0.15, _F + 0.85), 0.075, DARK, 'leg_l'),
    Capsule((3.45, -0.15, _F + 0.05), (3.45, -0.15, _F + 0.85), 0.075, DARK, 'leg_r'),
    Box((3.33, -0.24, _F + 0.85), (3.57, 0.24, _F + 1.45), RED_ORANGE, 'shirt'),
    Capsule((3.45, -0.3, _F + 1.40), (3.15, -0.45, _F + 1.0), 0.045, SKIN, 'arm_r'),
    Capsule((3.15, -0.45, _F + 1.0), (2.95, -0.35, _F + 0.95), 0.04, SKIN, 'forearm_r'),
    Capsule((3.45, 0.3, _F + 1.40), (3.35, 0.5, _F + 1.0), 0.045, SKIN, 'arm_l'),
    Capsule((3.45, 0.0, _F + 1.45), (3.45, 0.0, _F + 1.52), 0.05, SKIN, 'neck'),
    Sphere((3.45, 0.0, _F + 1.63), 0.11, SKIN, 'head'),
    Box((2.85, -0.42, _F + 0.9), (2.95, -0.27, _F + 1.05), RED, 'bat'),
    # Orange / red things that are not round.
    Box((-1.3, 1.05, _F), (-0.9, 1.45, _F + 0.3), ORANGE, 'ball_crate'),
    Box((1.0, 2.2, _F), (1.6, 2.6, _F + 0.45), RED_ORANGE, 'bench'),
    Box((4.0, -1.9, _F), (4.4, -1.5, _F + 0.25), ORANGE, 'box'),
    Box((-0.8, -1.6, _F), (-0.2, -1.25, _F + 0.02), RED, 'towel'),
    Capsule((2.2, -1.6, _F + 0.01), (2.6, -1.45, _F + 0.01), 0.01, ORANGE, 'cable'),
    # Round things of the wrong colour.
    Sphere((-0.5, 1.2, _F + 0.02), 0.02, WHITE, 'white_ball'),
    Sphere((3.2, 1.3, _F + 0.033), 0.033, TENNIS_YELLOW, 'tennis_ball'),
    Sphere((4.2, 1.8, _F + 0.3), 0.3, GREEN, 'gym_ball'),
    Sphere((0.9, -1.4, _F + 0.02), 0.02, PINK, 'pink_ball'),
    # Blue things (the colour of paper 000's painted ball), not round.
    Capsule((-1.0, -1.0, _F + 0.035), (-1.0, -1.0, _F + 0.22), 0.035, BLUE, 'bottle'),
    Box((2.0, 1.6, _F), (2.5, 1.9, _F + 0.12), BLUE, 'bag'),
    # Coach standing beyond the far corner, skin-toned arm and head.
    Capsule((4.6, -1.3, _F + 0.05), (4.6, -1.3, _F + 0.85), 0.08, DARK, 'coach_legs'),
    Box((4.48, -1.43, _F + 0.85), (4.72, -1.17, _F + 1.45), GREEN, 'coach_shirt'),
    Capsule((4.55, -1.15, _F + 1.4), (4.4, -1.1, _F + 1.0), 0.045, SKIN_DARK, 'coach_arm'),
    Sphere((4.6, -1.3, _F + 1.62), 0.11, SKIN_DARK, 'coach_head'),
)

#: Static things of the harder scene that look like a white or an orange ball from afar:
#: spare balls on the floor and in a basket, white towels, shoes, bottles and a sticker on
#: the barrier, an orange cone and an orange ball bucket.
HARD_OBJECTS: Tuple[Primitive, ...] = (
    Sphere((-0.9, 0.9, _F + 0.02), 0.02, WHITE, 'spare_white_ball'),
    Sphere((3.6, -1.0, _F + 0.02), 0.02, WHITE, 'spare_white_ball'),
    Sphere((1.9, -2.0, _F + 0.02), 0.02, WHITE, 'spare_white_ball'),
    Sphere((0.6, 2.1, _F + 0.02), 0.02, ORANGE, 'spare_orange_ball'),
    Sphere((3.8, 1.2, _F + 0.02), 0.02, ORANGE, 'spare_orange_ball'),
    Sphere((-1.25, 1.1, _F + 0.32), 0.02, ORANGE, 'crate_ball'),
    Sphere((-1.05, 1.3, _F + 0.32), 0.02, WHITE, 'crate_ball'),
    Sphere((-1.15, 1.2, _F + 0.32), 0.02, ORANGE, 'crate_ball'),
    Box((2.9, 1.9, _F), (3.3, 2.2, _F + 0.03), WHITE, 'white_towel'),
    Box((-0.3, -2.1, _F), (-0.02, -1.95, _F + 0.08), WHITE, 'white_shoe'),
    Box((0.02, -2.12, _F), (0.3, -1.97, _F + 0.08), WHITE, 'white_shoe'),
    Capsule((1.2, -2.0, _F + 0.04), (1.2, -2.0, _F + 0.24), 0.035, WHITE, 'white_bottle'),
    Capsule((2.7, 2.3, _F + 0.03), (2.7, 2.3, _F + 0.18), 0.03, ORANGE, 'orange_bottle'),
    Box((5.28, -0.6, _F + 0.35), (5.3, -0.5, _F + 0.45), WHITE, 'sticker'),
    Box((5.28, 0.8, _F + 0.3), (5.3, 0.86, _F + 0.36), ORANGE, 'sticker'),
    Capsule((4.3, 0.5, _F + 0.01), (4.3, 0.5, _F + 0.3), 0.06, ORANGE, 'cone'),
    Box((-1.9, -0.9, _F), (-1.6, -0.6, _F + 0.35), WHITE, 'ball_bucket'),
)

#: Corners of the room shell [m]: every ray that hits no primitive leaves through its floor,
#: walls or ceiling.
ROOM_LO = np.array([-5.0, -5.5, FLOOR_Z])
ROOM_HI = np.array([8.0, 5.5, FLOOR_Z + 4.0])


def scene_primitives(config: Optional[SceneConfig] = None) -> List[Primitive]:
    """All opaque primitives: table, barriers, the clutter or ``objects``, ``extra_objects``."""
    cfg = config or SceneConfig()
    objs: List[Primitive] = list(TABLE_OBJECTS) + list(ROOM_OBJECTS)
    if cfg.objects is not None:
        objs += list(cfg.objects)
    elif cfg.clutter:
        objs += list(CLUTTER_OBJECTS)
    return objs + list(cfg.extra_objects)
