"""Graph files: a YAML description of a node graph read into one `NodeSpec` per process.

Graph file (e.g. `config/graphs/demo.yaml`; the format in full in docs/LAUNCH.md)::

    namespace: ''                      # optional, prefixed to every node's namespace
    rig: rigs/paper000.yaml            # the camera rig of `for_each_camera` and `rig`
    nodes:
      - name: sim                      # node name (also the parameter-file key)
        module: pp_sim.sim_node        # Python module with main()
        group: sim                     # the simulated world: dropped by --no-sim
        params_files: [sim.yaml]       # ROS 2 parameter files, relative to config/
        parameters: {n_balls: 5}       # single parameters, override the files
        remappings: {strike_goal: /robot/strike_goal}    # from: to, the ROS way
        namespace: world               # optional
        respawn: true                  # restart after a crash (non-zero exit) ...
        respawn_delay: 1.0             # ... after this many seconds [s]
        max_respawns: 3                # ... at most this many times
        standby: true                  # respawn from a warm spare (imports done, waiting)
        required: true                 # false: the graph goes on without it
        enabled: true                  # false skips the node
      - name: '{camera}'               # one node per camera of the rig
        for_each_camera: true          # placeholders {camera}, {index} (0..), {number} (1..)
        module: pp_sim.camera_node
        parameters: {camera: '{camera}', seed: '{number}'}

Precedence of a node's parameters, lowest first: the graph's parameter files, the graph's
`parameters`, the options (`--rig`, `--predictor`, `--planner`), the user's parameter
files (`--params-file`), and `overrides` (`--set node.param=value`). Each spec records in
`origins` where each parameter was set, so that a refusal can say so.
"""

import importlib.metadata
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Tuple

import yaml

from pp_bringup.processes import NodeSpec
from pp_common.config import config_path, find_config_file

_LOG = logging.getLogger(__name__)

GRAPH_KEYS = {'nodes', 'namespace', 'rig', 'sim'}
NODE_KEYS = {'name', 'module', 'params_files', 'parameters', 'remappings', 'enabled', 'args',
             'namespace', 'for_each_camera', 'group', 'respawn', 'respawn_delay',
             'max_respawns', 'standby', 'required'}
#: the group of the simulated world's nodes (the sim and the simulated cameras)
SIM_GROUP = 'sim'
#: the recorder node `--record DIR` adds (pp_bag.recorder_node, parameter `output`)
RECORDER = ('recorder', 'pp_bag.recorder_node')
#: params-file keys that apply to every node
WILDCARDS = ('/**', '**')


@dataclass
class GraphOptions:
    """The launcher's switches over a graph file (None: as the file says)."""

    sim: Optional[bool] = None
    rig: Optional[str] = None
    predictor: Optional[str] = None
    planner: Optional[str] = None
    params_files: List[str] = field(default_factory=list)
    record: Optional[str] = None


def console_scripts() -> Dict[str, Tuple[str, str]]:
    """{module: (package, executable)} of every installed console script `NAME = MODULE:main`
    (each package's setup.py lists its nodes' executables)."""
    out = {}
    for ep in importlib.metadata.entry_points(group='console_scripts'):
        module, _, func = ep.value.partition(':')
        if func.strip() == 'main' and ep.dist is not None:
            out[module.strip()] = (ep.dist.metadata['Name'], ep.name)
    return out


def entry_point(module: str) -> Tuple[str, str]:
    """(package, console_scripts executable) of a node module, read from the installed
    console_scripts table: `pp_sim.camera_node` is `ros2 run pp_sim camera`. ValueError for
    a module that no package installs as an executable."""
    table = console_scripts()
    if module not in table:
        raise ValueError(f'module {module!r}: no installed package has a console script '
                         f'for it (NAME = {module}:main in its setup.py)')
    return table[module]


def read_params_file(path: Path, label: str) -> Dict[str, Dict[str, object]]:
    """A ROS 2 parameter file as {node key: {param (dotted): value}}; ValueError names the
    file and the key of a malformed entry."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f'params file {label}: {exc}') from exc
    if not isinstance(data, dict):
        raise ValueError(f'params file {label}: expected a mapping of node names')
    out = {}
    for key, body in data.items():
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
            raise ValueError(f'params file {label}: key {key!r}: expected a mapping with '
                             '`ros__parameters`')
        out[str(key)] = _flatten(body['ros__parameters'])
    return out


def _flatten(tree: Dict[str, object], prefix: str = '') -> Dict[str, object]:
    out: Dict[str, object] = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f'{prefix}{k}.'))
        else:
            out[f'{prefix}{k}'] = v
    return out


def key_matches(key: str, spec: NodeSpec) -> bool:
    """Whether a params-file key (`/**`, `name`, `/ns/name`, `/**/name`) names `spec`."""
    if key in WILDCARDS:
        return True
    if key.startswith('/**/'):
        return key[4:] == spec.name
    return '/' + key.lstrip('/') == spec.full_name


def is_wildcard_origin(origin: str) -> bool:
    """An origin from a `/**` section: such parameters need not be declared by every
    node they reach."""
    return origin.endswith('(/**)')


def _join_ns(outer: str, inner: str) -> str:
    if inner.startswith('/'):
        return inner.rstrip('/') if inner != '/' else ''
    parts = [p for p in (outer.strip('/'), inner.strip('/')) if p]
    return '/' + '/'.join(parts) if parts else ''


def _fill(value, subst: Dict[str, object], where: str):
    """Fill `{camera}`-style placeholders in strings (recursively in lists); a value that
    is one placeholder of a number stays a number."""
    if isinstance(value, list):
        return [_fill(v, subst, where) for v in value]
    if not isinstance(value, str):
        return value
    for k, v in subst.items():
        if value == '{' + k + '}':
            return v
    try:
        return value.format_map(subst)
    except (KeyError, ValueError, IndexError) as exc:
        raise ValueError(f'{where}: bad placeholder in {value!r} (known: '
                         f'{sorted(subst)}): {exc}') from exc


class _Graph:
    """The reading of one graph file (`load_graph` is its interface)."""

    def __init__(self, path, overrides, options: GraphOptions):
        given = Path(path)
        self.path = given if given.exists() else config_path(path)
        self.label = str(given if given.exists() else self.path)
        try:
            self.data = yaml.safe_load(self.path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f'graph file {self.label}: {exc}') from exc
        if not isinstance(self.data, dict) or not isinstance(self.data.get('nodes'), list):
            raise ValueError(f'graph file {self.label}: expected a mapping with a list `nodes`')
        unknown = set(self.data) - GRAPH_KEYS
        if unknown:
            raise ValueError(f'graph file {self.label}: unknown keys {sorted(unknown)}')
        self.overrides = overrides or {}
        self.options = options
        self._file_cache: Dict[str, Dict[str, Dict[str, object]]] = {}
        self._rig = None

    def error(self, text: str) -> ValueError:
        return ValueError(f'graph {self.label}: {text}')

    def rig(self, where: str):
        """The rig of the graph (`--rig` over the file's `rig`), loaded once."""
        if self._rig is None:
            from pp_vision.rig import load_rig
            name = self.options.rig or self.data.get('rig')
            key = '--rig' if self.options.rig else 'rig'
            if not name:
                raise ValueError(f'{where}: for_each_camera needs a rig (graph key `rig` '
                                 'or --rig)')
            try:
                found = find_config_file(name)
                self._rig = (os.path.abspath(found), load_rig(found))
            except (OSError, ValueError) as exc:
                raise self.error(f'{key} {name}: {exc}') from exc
        return self._rig

    def params(self, path: str, label: str) -> Dict[str, Dict[str, object]]:
        if path not in self._file_cache:
            self._file_cache[path] = read_params_file(Path(path), label)
        return self._file_cache[path]

    def entries(self) -> Iterable[Tuple[str, dict, Dict[str, object]]]:
        """(where, entry, placeholders) for each enabled node, cameras expanded."""
        for i, entry in enumerate(self.data['nodes']):
            where = f'graph file {self.label}: nodes[{i}]'
            if not isinstance(entry, dict):
                raise ValueError(f'{where}: expected a mapping')
            for key in ('name', 'module'):
                if not isinstance(entry.get(key), str) or not entry[key]:
                    raise ValueError(f'{where}: `{key}` must be a non-empty string')
            unknown = set(entry) - NODE_KEYS
            if unknown:
                raise ValueError(f'{where}: unknown keys {sorted(unknown)}')
            for key, kind in (('parameters', dict), ('remappings', dict),
                              ('params_files', list), ('args', list)):
                if not isinstance(entry.get(key) or kind(), kind):
                    raise ValueError(f'{where}: `{key}` must be a '
                                     f'{"mapping" if kind is dict else "list"}')
            if not entry.get('enabled', True):
                continue
            group = entry.get('group', '')
            sim = self.options.sim if self.options.sim is not None else \
                bool(self.data.get('sim', True))
            if group == SIM_GROUP and not sim:
                continue
            if not entry.get('for_each_camera', False):
                yield where, entry, {}
                continue
            if '{camera}' not in entry['name']:
                raise ValueError(f'{where}: a for_each_camera name needs {{camera}}')
            _, rig = self.rig(where)
            for k, cam in enumerate(rig.cameras):
                yield (f'{where} ({cam})', entry,
                       {'camera': cam, 'index': k, 'number': k + 1})

    def spec(self, where: str, entry: dict, subst: Dict[str, object]) -> NodeSpec:
        fill = (lambda v: _fill(v, subst, where)) if subst else (lambda v: v)
        name = fill(entry['name'])
        origins: Dict[str, str] = {}
        files = []
        for f in entry.get('params_files', []) or []:
            p = config_path(f)
            if not p.exists():
                raise ValueError(f'{where}: params file {p} does not exist')
            files.append(str(p))
        params = {k: fill(v) for k, v in (entry.get('parameters', {}) or {}).items()}
        spec = NodeSpec(
            name=name, module=entry['module'], parameters=params, params_files=files,
            remappings={fill(a): fill(b) for a, b in
                        (entry.get('remappings', {}) or {}).items()},
            args=list(entry.get('args', []) or []),
            namespace=_join_ns(self.data.get('namespace', '') or '',
                               fill(entry.get('namespace', '') or '')),
            group=str(entry.get('group', '')), origins=origins)
        for key, kind in (('respawn', bool), ('required', bool), ('respawn_delay', float),
                          ('max_respawns', int), ('standby', bool)):
            if key in entry:
                value = entry[key]
                ok = isinstance(value, kind) or (kind is float and isinstance(value, int))
                if not ok or isinstance(value, bool) != (kind is bool) or \
                        (kind is not bool and value < 0):
                    what = 'true or false' if kind is bool else f'a {kind.__name__} >= 0'
                    raise ValueError(f'{where}: `{key}` must be {what}, not {value!r}')
                setattr(spec, key, kind(value))
        if spec.standby and not spec.respawn:
            raise ValueError(f'{where}: `standby: true` needs `respawn: true` (a spare '
                             f'process only replaces a crashed node that is respawned)')
        for f in spec.params_files:
            for key, values in self.params(f, f).items():
                if spec.namespace and key.lstrip('/') == spec.name:
                    # rcl matches a section by the full name: it would be silently lost
                    raise ValueError(
                        f'{where}: params file {f}: key {key!r} does not reach node '
                        f'{spec.full_name} (rcl matches the full name); key it '
                        f"'/**/{spec.name}' or '{spec.full_name}'")
                if key_matches(key, spec):
                    tag = ' (/**)' if key in WILDCARDS else ''
                    origins.update({k: f'params file {f}{tag}' for k in values})
        origins.update({k: f'graph file {self.label}' for k in params})
        return spec


def load_graph(path, overrides: Optional[Dict[str, Dict[str, object]]] = None,
               options: Optional[GraphOptions] = None) -> List[NodeSpec]:
    """Read a graph file into node specs; ValueError names the file and the bad key."""
    options = options or GraphOptions()
    graph = _Graph(path, overrides, options)
    specs: List[NodeSpec] = []
    names = set()
    for where, entry, subst in graph.entries():
        spec = graph.spec(where, entry, subst)
        if spec.name in names:
            raise ValueError(f'{where}: duplicate node name {spec.name!r}')
        names.add(spec.name)
        specs.append(spec)
    if options.record:
        name, module = RECORDER
        if name in names:
            raise graph.error(f'--record: the graph has a node {name!r} already')
        # not required: a recorder that dies leaves the robot's graph running (its bag
        # is repaired by `pp bag reindex`)
        specs.append(NodeSpec(name=name, module=module,
                              parameters={'output': os.path.abspath(options.record)},
                              stop_last=True, required=False, origins={'output': '--record'}))
    _apply_options(graph, specs)
    _apply_user_files(graph, specs)
    by_name = {s.name: s for s in specs}
    for node, params in graph.overrides.items():
        if node not in by_name:
            raise graph.error(f'--set {node}.{next(iter(params), "")}: no node {node!r} '
                              f'(nodes: {sorted(by_name)})')
        for k, v in params.items():
            by_name[node].parameters[k] = v
            by_name[node].origins[k] = f'--set {node}.{k}'
    return specs


def _apply_options(graph: _Graph, specs: List[NodeSpec]) -> None:
    by_name = {s.name: s for s in specs}
    for flag, node, value in (('--predictor', 'predictor', graph.options.predictor),
                              ('--planner', 'planner', graph.options.planner)):
        if value is None:
            continue
        if node not in by_name:
            raise graph.error(f'{flag} {value}: no node {node!r} (nodes: {sorted(by_name)})')
        by_name[node].parameters[node] = value
        by_name[node].origins[node] = flag
    rig = graph.options.rig or graph.data.get('rig')
    if rig:
        path, _ = graph.rig('rig' if not graph.options.rig else '--rig')
        origin = '--rig' if graph.options.rig else f'graph file {graph.label} (rig)'
        for spec in specs:
            if 'rig' in spec.origins:
                spec.parameters['rig'] = path if graph.options.rig else rig
                # a rig from a /** section may reach nodes that do not declare one
                tag = ' (/**)' if is_wildcard_origin(spec.origins['rig']) else ''
                spec.origins['rig'] = origin + tag


def _apply_user_files(graph: _Graph, specs: List[NodeSpec]) -> None:
    for given in graph.options.params_files:
        p = Path(given)
        if not p.is_file():
            raise graph.error(f'--params-file {given}: no such file')
        entries = graph.params(str(p.resolve()), given)
        for key in entries:
            if not any(key_matches(key, s) for s in specs):
                raise ValueError(f'params file {given}: key {key!r} names no node of graph '
                                 f'{graph.label} (nodes: {sorted(s.name for s in specs)})')
        for spec in specs:
            mine = [(k, v) for k, v in entries.items() if key_matches(k, spec)]
            if not mine:
                continue
            spec.params_files.append(str(p.resolve()))
            for key, values in mine:
                tag = ' (/**)' if key in WILDCARDS else ''
                for name in values:
                    # the file comes after the graph's inline -p values: drop them so
                    # that the user's file wins, as its place in the order promises
                    spec.parameters.pop(name, None)
                    spec.origins[name] = f'params file {given}{tag}'


def parse_overrides(items: List[str]) -> Dict[str, Dict[str, object]]:
    """`node.param=value` strings (value in YAML syntax) to {node: {param: value}}."""
    out: Dict[str, Dict[str, object]] = {}
    for item in items:
        key, sep, value = item.partition('=')
        node, dot, param = key.partition('.')
        if not sep or not dot or not node or not param:
            raise ValueError(f'override {item!r} is not of the form node.param=value')
        out.setdefault(node, {})[param] = yaml.safe_load(value)
    return out
