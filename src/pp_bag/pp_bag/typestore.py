"""The message types of pp bags: rosbags' ROS 2 Jazzy store plus the installed interfaces.

rosbags writes each topic's message definition (ros2msg text, dependencies after `=====`
lines, as `ros2 bag record` stores them) and its RIHS01 type hash from a `Typestore`. The
standard Jazzy types come with rosbags (`Stores.ROS2_JAZZY`); pp_msgs, and any other
interface package a recorded topic uses, is registered from the `.msg` files it installs
(`share/PKG/msg/*.msg`, found through the ament index, else beside the package's Python
module in its install prefix).
"""

import functools
import importlib
import threading
from pathlib import Path
from typing import Dict, Optional

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

#: interface packages registered from their .msg files into every store `typestore()` makes
INSTALLED_PACKAGES = ('pp_msgs',)

_LOCK = threading.Lock()


def msg_dir(package: str) -> Optional[Path]:
    """The installed `share/PACKAGE/msg` folder of an interface package, or None."""
    try:
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
        try:
            folder = Path(get_package_share_directory(package)) / 'msg'
            if folder.is_dir():
                return folder
        except (PackageNotFoundError, ValueError):
            pass
    except ImportError:                 # no ament index: fall back to the install prefix
        pass
    try:
        module = importlib.import_module(package)
    except ImportError:
        return None
    # PREFIX/lib/pythonX.Y/site-packages/PACKAGE/__init__.py -> PREFIX/share/PACKAGE/msg
    for parent in Path(module.__file__).resolve().parents:
        folder = parent / 'share' / package / 'msg'
        if folder.is_dir():
            return folder
    return None


def _definitions(package: str) -> Dict[str, object]:
    folder = msg_dir(package)
    if folder is None:
        raise ValueError(f'message package {package!r}: no installed share/{package}/msg '
                         f'folder found (ament index, install prefix)')
    types: Dict[str, object] = {}
    for f in sorted(folder.glob('*.msg')):
        types.update(get_types_from_msg(f.read_text(encoding='utf-8'),
                                        f'{package}/msg/{f.stem}'))
    if not types:
        raise ValueError(f'message package {package!r}: no .msg file in {folder}')
    return types


def register_package(store: Typestore, package: str) -> None:
    """Register every message of an installed interface package into `store`."""
    types = {k: v for k, v in _definitions(package).items() if k not in store.fielddefs}
    if types:
        store.register(types)


def ensure_type(store: Typestore, msgtype: str) -> None:
    """Make `msgtype` (`pkg/msg/Name`) known to `store`, registering its package if needed.

    Raises ValueError naming the type when neither the store nor an installed package
    defines it; the dependencies of a registered type are resolved the same way.
    """
    with _LOCK:
        _ensure(store, msgtype, set())


def _ensure(store: Typestore, msgtype: str, seen: set) -> None:
    if msgtype in store.fielddefs or msgtype in seen:
        return
    seen.add(msgtype)
    package = msgtype.split('/')[0]
    types = {k: v for k, v in _definitions(package).items() if k not in store.fielddefs}
    if msgtype not in types:
        raise ValueError(f'message type {msgtype!r} is not defined by package {package!r}')
    for dep in _dependencies(types):
        if dep not in types:
            _ensure(store, dep, seen)
    store.register(types)


def _dependencies(types: Dict[str, object]):
    """The message type names the fields of `types` refer to."""
    out = set()
    for _consts, fields in types.values():
        for _name, desc in fields:
            node = desc[1] if desc[0].name in ('ARRAY', 'SEQUENCE') else desc
            node = node[0] if isinstance(node, tuple) and isinstance(node[0], tuple) else node
            if node[0].name == 'NAME':
                out.add(node[1])
    return out


@functools.lru_cache(maxsize=None)
def typestore() -> Typestore:
    """The store of pp bags: ROS 2 Jazzy's standard types plus pp_msgs (built once)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for package in INSTALLED_PACKAGES:
        register_package(store, package)
    return store
