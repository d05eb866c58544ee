"""Strict JSON, the one writer of every report, data-set metadata and model file (no rclpy).

JSON has no NaN or infinity: a non-finite float becomes null. numpy scalars and arrays
become plain Python, paths become strings. `check_writable` is the one check of an output
path before a long run, so that a bad ``--json PATH`` fails at once with one line.
"""

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np


def plain(obj: Any) -> Any:
    """`obj` as plain JSON values: dicts (keys made strings), lists and tuples as lists,
    numpy arrays and scalars made Python, paths made strings, every non-finite float None."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        obj = float(obj)
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(doc: Any, indent: int = 1) -> str:
    """`doc` as strict JSON text (see :func:`plain`); any other object as its string."""
    return json.dumps(plain(doc), indent=indent, allow_nan=False, default=str)


def write_json(path, doc: Any, indent: int = 1) -> None:
    """Write `doc` to `path` as strict JSON with a final newline."""
    Path(path).write_text(dumps(doc, indent) + '\n', encoding='utf-8')


def check_writable(path, what: str = 'output') -> None:
    """ValueError naming `path` unless a file can be written there."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path('.')
    if path.is_dir():
        raise ValueError(f'{what} {path}: is a directory')
    if not parent.is_dir():
        raise ValueError(f'{what} {path}: directory {parent} does not exist')
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ValueError(f'{what} {path}: not writable')
