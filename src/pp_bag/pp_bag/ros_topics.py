"""Which topics of a live graph a recorder or a server takes, and with what QoS: the
topic selectors of a `topics` / `exclude` parameter and a subscription QoS that every
offered publisher QoS can serve (the recorder node, pp_bag.recorder_node, and the
Foxglove serve node, pp_viz.serve_node)."""

import fnmatch
from typing import List, Sequence

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: topics never recorded unless named in `topics` (as `ros2 bag record --all`)
ALWAYS_EXCLUDED = ('/rosout', '/parameter_events')


def is_pattern(name: str) -> bool:
    """Whether a topic selector is an fnmatch pattern rather than a name."""
    return any(c in name for c in '*?[')


def selected(topic: str, topics: Sequence[str], exclude: Sequence[str]) -> bool:
    """Whether `topic` (fully qualified) is recorded for the selectors `topics` (empty:
    all but /rosout and /parameter_events) and `exclude` (names or fnmatch patterns)."""
    if any(fnmatch.fnmatchcase(topic, p) for p in exclude):
        return False
    if topics:
        return any(fnmatch.fnmatchcase(topic, p) for p in topics)
    return topic not in ALWAYS_EXCLUDED


def topic_selectors(node: Node, names: Sequence[str]) -> List[str]:
    """The topic names and fnmatch patterns of a `topics` / `exclude` parameter as full
    names in ``node``'s namespace (a pattern prefixed with it, a name resolved as ROS
    resolves it); empty entries dropped."""
    out = []
    for name in names:
        if not name:
            continue
        if is_pattern(name):
            ns = node.get_namespace().rstrip('/')
            out.append(name if name.startswith('/') else f'{ns}/{name}')
        else:
            out.append(node.resolve_topic_name(name))
    return out


def subscription_qos(offered: Sequence[QoSProfile], depth: int) -> QoSProfile:
    """A QoS that matches every offered publisher QoS: best effort if any publisher is
    best effort, else reliable; transient local only if all publishers are; keep last
    `depth`."""
    best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
