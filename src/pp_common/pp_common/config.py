"""Where pp's config files are: one lookup for every package (no rclpy).

The config directory (rigs, parameter files, graphs, shipped models) is the first of
1. ``$PP_CONFIG_DIR`` (set by ``./pp``),
2. ``config/`` of the source tree this module lies in (a checkout, editable and colcon
   symlink installs), so that an edit of config/ counts at once,
3. ``share/pp_common/config`` of an installed workspace (colcon ``install/``, found with
   ament_index_python when it is importable).
When none exists, :class:`ConfigNotFoundError` says where it looked.
"""

import os
from pathlib import Path
from typing import List, Optional, Tuple, Union

ENV_VAR = 'PP_CONFIG_DIR'
SHARE_PACKAGE = 'pp_common'    #: the package that installs config/ into its share dir

PathLike = Union[str, Path]


class ConfigNotFoundError(FileNotFoundError, ValueError):
    """No config directory or file where pp looks; the message lists the places.

    A ValueError too, so callers that refuse bad parameters refuse a missing file alike.
    """


def source_root() -> Optional[Path]:
    """The pp source tree holding this module (a directory with `config/` and `src/`)."""
    for parent in Path(__file__).resolve().parents:
        if (parent / 'config').is_dir() and (parent / 'src').is_dir():
            return parent
    return None


def _share_config() -> Optional[Path]:
    try:
        from ament_index_python.packages import (get_package_share_directory,
                                                 PackageNotFoundError)
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory(SHARE_PACKAGE)) / 'config'
    except (PackageNotFoundError, LookupError, OSError, ValueError):
        return None


def candidates() -> List[Tuple[str, Path]]:
    """The (origin, directory) pairs searched, in order (existing or not)."""
    out = []
    env = os.environ.get(ENV_VAR)
    if env:
        out.append((f'${ENV_VAR}', Path(env)))
    root = source_root()
    if root is not None:
        out.append(('source tree', root / 'config'))
    share = _share_config()
    if share is not None:
        out.append((f'share of {SHARE_PACKAGE}', share))
    return out


def _places() -> str:
    found = candidates()
    if not found:
        return (f'nowhere: ${ENV_VAR} is not set, {SHARE_PACKAGE} is not installed and '
                f'{Path(__file__).resolve()} is not inside a pp source tree')
    return ', '.join(f'{origin} {path}' for origin, path in found)


def config_dir() -> Path:
    """The config directory (the first candidate that exists)."""
    for _, path in candidates():
        if path.is_dir():
            return path
    raise ConfigNotFoundError(f'no pp config directory; looked in {_places()}')


def config_path(relative: PathLike) -> Path:
    """A path under the config directory; absolute paths are returned unchanged.

    The file need not exist (an output path, say); use :func:`find_config_file` to read.
    """
    p = Path(relative)
    return p if p.is_absolute() else config_dir() / p


def find_config_file(name: PathLike) -> Path:
    """An existing file: `name` itself if absolute or present from the working
    directory, else `name` under the first config directory that holds it.

    Raises ConfigNotFoundError naming every place looked in.
    """
    p = Path(name)
    if p.is_absolute() or p.exists():
        if p.is_file():
            return p
        raise ConfigNotFoundError(f'config file {name}: no such file')
    for _, directory in candidates():
        if (directory / p).is_file():
            return directory / p
    raise ConfigNotFoundError(f'config file {name}: not found; looked in the working '
                              f'directory {Path.cwd()}, {_places()}')
