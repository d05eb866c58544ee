"""Model files: named numpy arrays in one .npz with their metadata, and the same metadata
as a readable .json beside it (no rclpy). One format check and one error style for every
learned model of the project."""

import json
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Dict, Iterator, Mapping, Tuple, Union

import numpy as np

from pp_common.jsonio import dumps, plain, write_json

PathLike = Union[str, Path]


def save_model_file(path: PathLike, arrays: Mapping[str, np.ndarray],
                    metadata: Dict[str, Any], model_format: str) -> Path:
    """Write `arrays` and `metadata` (with `format`) to `path` (.npz) and the metadata to
    the .json beside it; returns the path. ValueError for a name not ending in .npz."""
    path = Path(path)
    if path.suffix != '.npz':
        raise ValueError(f'path: a model file ends in .npz, got {path}')
    meta = plain(dict(metadata, format=model_format))
    save_npz(path, arrays, meta)
    write_json(path.with_suffix('.json'), meta)
    return path


def save_npz(path: PathLike, arrays: Mapping[str, np.ndarray],
             metadata: Mapping[str, Any]) -> Path:
    """Write `arrays` and `metadata` (strict JSON in the array `metadata`) to the .npz
    `path`, its folder made, through a temporary file beside it (a reader never sees half a
    file); returns the path. The one writer of the project's .npz files (models, strike data)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + '.part.npz')
    with open(tmp, 'wb') as f:
        np.savez(f, metadata=np.array(dumps(metadata, indent=None)), **arrays)
    tmp.replace(path)
    return path


@contextmanager
def open_model_file(path: PathLike, model_format: str, what: str = 'model file'
                    ) -> Iterator[Tuple[Mapping[str, np.ndarray], Dict[str, Any]]]:
    """``with open_model_file(path, fmt) as (arrays, metadata): ...`` for a file of
    :func:`save_model_file` (or any .npz with a JSON `metadata` array holding `format`).
    An unreadable file, another format, a missing array (KeyError inside the block) or a bad
    value (ValueError inside) is a ValueError naming the file; `what` names its kind."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ValueError(f'{path}: cannot read the {what}: {exc}') from exc
    with data:
        try:
            meta = json.loads(str(data['metadata']))
            if meta.get('format') != model_format:
                raise ValueError(f'format {meta.get("format")!r} is not {model_format!r}')
            yield data, meta
        except KeyError as exc:
            raise ValueError(f'{path}: {what} lacks the field {exc}') from exc
        except ValueError as exc:
            raise ValueError(f'{path}: {exc}') from exc


def save_json_model(path: PathLike, data: Mapping[str, Any]) -> Path:
    """Write a model that is plain numbers (a rebound model, a covariance model) as strict
    JSON at `path`, its folder made; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, dict(data))
    return path


def read_json_model(path: PathLike, what: str) -> Dict[str, Any]:
    """The JSON object of a model file; ValueError naming the file and `what` it should be
    when it cannot be read or is not JSON."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f'{path}: cannot read {what}: {exc}') from exc
