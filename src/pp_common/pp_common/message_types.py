"""Message classes by their ROS name (`pp_msgs/msg/BallState`), for the tools that take a
type from a bag, a parameter or a command line, and a message's named constants (no rclpy)."""

import importlib


def import_message(type_name: str):
    """Import a message class from its ROS name, e.g. `pp_msgs/msg/BallState`."""
    parts = type_name.replace('.', '/').split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f'message type {type_name!r} is not of the form pkg/msg/Name')
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError) as exc:
        raise ValueError(f'message type {type_name!r} cannot be imported: {exc}') from exc


def constant_names(msg_class, prefix: str) -> dict:
    """{value: name} of the message's constants named `prefix` + NAME, the name in lower
    case without the prefix: ``constant_names(StrikeGoal, 'STATUS_')`` is ``{0: 'unset', 1:
    'ok', ...}``."""
    return {getattr(msg_class, n): n[len(prefix):].lower()
            for n in dir(msg_class) if n.startswith(prefix)}
