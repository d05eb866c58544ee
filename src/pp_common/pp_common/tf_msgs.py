"""Transforms as plain values and as tf2 messages (no rclpy): the graph's transform tree.

A :class:`Transform` is the pose of a child frame in its parent frame (REP 103: x forward,
y left, z up; the rotation a unit quaternion x, y, z, w): a point p_child in the child
frame is ``R p_child + t`` in the parent. That is what a ``geometry_msgs/TransformStamped``
with ``header.frame_id`` parent and ``child_frame_id`` child carries, and what
``tf2_ros`` looks up as the transform from the child to the parent.
"""

from dataclasses import dataclass
import math
from typing import Iterable, Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage


@dataclass(frozen=True)
class Transform:
    """The pose of ``child`` in ``parent``: translation [m] and rotation (x, y, z, w)."""

    parent: str
    child: str
    translation: Tuple[float, float, float]
    rotation_xyzw: Tuple[float, float, float, float]

    def __post_init__(self) -> None:
        """Check the frame names and the numbers; the quaternion is normalised."""
        for what, name in (('parent', self.parent), ('child', self.child)):
            if not isinstance(name, str) or not name or name.startswith('/'):
                raise ValueError(f'{what}: expected a frame id without a leading /, '
                                 f'got {name!r}')
        if self.parent == self.child:
            raise ValueError(f'child: {self.child!r} is its own parent')
        t = tuple(float(v) for v in self.translation)
        q = tuple(float(v) for v in self.rotation_xyzw)
        if len(t) != 3 or not all(map(math.isfinite, t)):
            raise ValueError(f'translation: expected 3 finite numbers, got {self.translation}')
        norm = math.sqrt(sum(v * v for v in q)) if len(q) == 4 else 0.0
        if not (math.isfinite(norm) and norm > 1e-9):
            raise ValueError(f'rotation_xyzw: expected a non-zero quaternion, got '
                             f'{self.rotation_xyzw}')
        object.__setattr__(self, 'translation', t)
        object.__setattr__(self, 'rotation_xyzw', tuple(v / norm for v in q))


def pose_transform(parent: str, child: str, values: Sequence[float]) -> Transform:
    """A transform from 7 numbers ``x y z qx qy qz qw`` (a parameter's form)."""
    v = [float(x) for x in values]
    if len(v) != 7:
        raise ValueError(f'expected 7 numbers x y z qx qy qz qw, got {len(v)}')
    return Transform(parent, child, tuple(v[:3]), tuple(v[3:]))


def transform_stamped(transform: Transform, stamp: Time) -> TransformStamped:
    """``transform`` as a TransformStamped at ``stamp``."""
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = transform.parent
    msg.child_frame_id = transform.child
    t, q = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = transform.translation
    q.x, q.y, q.z, q.w = transform.rotation_xyzw
    return msg


def tf_message(transforms: Iterable[Transform], stamp: Time) -> TFMessage:
    """One TFMessage of ``transforms``, all at ``stamp``."""
    return TFMessage(transforms=[transform_stamped(t, stamp) for t in transforms])


def transform_from_msg(msg: TransformStamped) -> Transform:
    """The plain transform of a TransformStamped (ValueError names what is wrong)."""
    t, q = msg.transform.translation, msg.transform.rotation
    return Transform(msg.header.frame_id, msg.child_frame_id, (t.x, t.y, t.z),
                     (q.x, q.y, q.z, q.w))
