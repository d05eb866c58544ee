"""Every racket planner by name: `make_planner('physics', config)`, `planner_names()`.

Each entry names a module and its factory ``make(config: PlannerConfig) -> Planner``
(``module:function``, default function ``make``); modules are imported on first use, so a
planner's dependencies (a shipped model file) are only needed by the planner chosen.
"""

import importlib
from typing import List, Optional

from pp_racket.base import Planner, PlannerConfig

#: name -> module[:factory]
PLANNERS = {
    'physics': 'pp_racket.physics_planner',
    'cascade': 'pp_racket.distilled',
    'cascade_paper': 'pp_racket.cascade',
    'cascade_spin': 'pp_racket.cascade:make_spin',
    'lwr': 'pp_racket.lwr',
}


def planner_names() -> List[str]:
    """The registered planner names, sorted."""
    return sorted(PLANNERS)


def make_planner(name: str, config: Optional[PlannerConfig] = None) -> Planner:
    """The planner `name` for `config` (default PlannerConfig()); ValueError if unknown or
    if the planner cannot be built (a missing model file, say)."""
    if name not in PLANNERS:
        raise ValueError(f'unknown planner {name!r}; known: {", ".join(planner_names())}')
    module_name, _, factory = PLANNERS[name].partition(':')
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f'planner {name!r} cannot be loaded: {exc}') from exc
    make = getattr(module, factory or 'make')
    return make(config if config is not None else PlannerConfig())
