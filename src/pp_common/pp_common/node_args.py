"""The `--ros-args` of a node's command line, built from plain values (no rclpy): what the
launcher and the tools that start one node (`pp bag play`) pass to `python -m MODULE`."""

from typing import Mapping, Sequence


def format_param(value) -> str:
    """Format a parameter value for `-p name:=value` (YAML syntax)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value) if ('.' in repr(value) or 'e' in repr(value)) else f'{value}.0'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(format_param(v) for v in value) + ']'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return str(value)


def ros_args(name: str, parameters: Mapping[str, object] = (), namespace: str = '',
             params_files: Sequence[str] = (), remappings: Mapping[str, str] = ()) -> list:
    """`--ros-args -r __node:=NAME [-r __ns:=NS] [--params-file F]... [-p k:=v]... [-r a:=b]...`"""
    cmd = ['--ros-args', '-r', f'__node:={name}']
    if namespace:
        cmd += ['-r', f'__ns:={namespace}']
    for f in params_files:
        cmd += ['--params-file', str(f)]
    for k, v in dict(parameters).items():
        cmd += ['-p', f'{k}:={format_param(v)}']
    for a, b in dict(remappings).items():
        cmd += ['-r', f'{a}:={b}']
    return cmd
