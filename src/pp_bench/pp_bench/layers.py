"""The layer rules of the pp packages, checked from the imports the code really makes.

Every module of `src/<package>/<package>/` and `src/<package>/test/` is parsed (ast, so an
import inside a function or a try block counts as much as one at the top) and each import
is held against the rules of README's layout section:

* cores stay free of ROS: a module of a stage package (pp_physics, pp_vision, pp_predict,
  pp_racket, pp_sim) that is not a node module (`*_node.py`) imports no rclpy, nor
  pp_common's ROS modules (`pp_common.ros_*`); pp_common's plain modules (all but
  `ros_*.py`) import no rclpy either, since cores use them;
* pp_physics imports no other pp package and no ROS message package;
* pp_predict and pp_racket import of pp only pp_physics, pp_msgs and pp_common;
* pp_vision imports none of pp_predict, pp_racket and pp_sim;
* pp_bag (the recorder, player and bag tools a robot PC runs) imports of pp only pp_common
  and pp_msgs, and pp_viz only those, pp_physics and pp_bag: neither imports a stage
  package of the pipeline;
* nothing but pp_bringup and pp_bench (and the cross-package tests in the root `test/`)
  imports pp_sim;
* nothing but pp_bench imports pp_bringup, and no package imports pp_bench (the benchmarks
  and their tooling are not needed on a robot);
* a package's own tests (`src/<package>/test/`) follow the package's rules (rclpy allowed),
  so that colcon can build and test each package with its declared dependencies alone;
* every pp package and ROS package a package imports is declared in its package.xml.

`check(src_dir)` returns the violations as `Violation` records naming the file, the line
and the import; `cycles(src_dir)` the import cycles between modules (function-local imports
included; there are to be none); `python -m pp_bench.layers [SRC]` prints both.
"""

import ast
import sys
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence, Set, Tuple

STAGES = ('pp_physics', 'pp_vision', 'pp_predict', 'pp_racket', 'pp_sim')

#: pp packages each package may import (besides itself); None = no pp restriction.
ALLOWED_PP: Dict[str, Optional[Set[str]]] = {
    'pp_common': {'pp_msgs'},
    'pp_physics': set(),
    'pp_vision': {'pp_msgs', 'pp_common', 'pp_physics'},
    'pp_predict': {'pp_msgs', 'pp_common', 'pp_physics'},
    'pp_racket': {'pp_msgs', 'pp_common', 'pp_physics'},
    'pp_sim': {'pp_msgs', 'pp_common', 'pp_physics', 'pp_vision'},
    'pp_bag': {'pp_msgs', 'pp_common'},
    'pp_viz': {'pp_msgs', 'pp_common', 'pp_physics', 'pp_bag'},
    'pp_bringup': {'pp_msgs', 'pp_common', 'pp_physics', 'pp_vision', 'pp_predict',
                   'pp_racket', 'pp_sim', 'pp_bag', 'pp_viz'},
    'pp_bench': None,
}

#: the packages with a rule of their own (above): not repeated as an ALLOWED_PP violation
SPECIAL = ('pp_bench', 'pp_bringup', 'pp_sim')

#: Python modules that are ROS packages and so must be declared in package.xml.
ROS_PREFIXES = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'ament_index_python',
                'rosgraph_msgs')
ROS_SUFFIX = '_msgs'

#: imported module -> the package.xml key that declares it.
DECLARED_AS = {'yaml': 'python3-yaml', 'numpy': 'python3-numpy', 'cv2': 'python3-opencv'}


@dataclass(frozen=True)
class Violation:
    """One import that breaks a rule."""

    path: str
    line: int
    module: str
    rule: str

    def __str__(self) -> str:
        return f'{self.path}:{self.line}: imports {self.module}: {self.rule}'


def imports_of(source: str, filename: str = '<source>') -> List[Tuple[int, str]]:
    """(line, absolute module name) of every import statement in `source`."""
    out = []
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
    return out


def _top(module: str) -> str:
    return module.split('.')[0]


def _is_ros(top: str) -> bool:
    return top in ROS_PREFIXES or top.endswith(ROS_SUFFIX)


def _is_node_module(path: Path) -> bool:
    return path.name.endswith('_node.py')


def _declared(package_dir: Path) -> Optional[Set[str]]:
    xml = package_dir / 'package.xml'
    if not xml.is_file():
        return None
    root = ElementTree.parse(xml).getroot()
    return {e.text.strip() for e in root if e.tag.endswith('depend') and e.text}


def _rules(package: str, path: Path, module: str, in_tests: bool) -> Iterator[str]:
    top = _top(module)
    is_core_module = package in STAGES and not in_tests and not _is_node_module(path)
    plain_common = package == 'pp_common' and not in_tests and not path.name.startswith('ros_')
    if top == 'rclpy' and (is_core_module or plain_common):
        yield 'a core module imports no rclpy (only *_node.py, pp_common.ros_*)'
    if is_core_module and module.startswith('pp_common.ros_'):
        yield 'a core module imports no ROS helper (pp_common.ros_* imports rclpy)'
    if package == 'pp_physics' and (top.startswith('pp_') or _is_ros(top)) \
            and top != 'pp_physics':
        yield 'pp_physics imports no other pp package and nothing of ROS'
    if not top.startswith('pp_') or top == package:
        return
    if top == 'pp_bench':
        yield 'no package imports pp_bench'
    elif top == 'pp_bringup' and package != 'pp_bench':
        yield 'only pp_bench imports pp_bringup'
    elif top == 'pp_sim' and package not in ('pp_bringup', 'pp_bench'):
        yield 'only pp_bringup, pp_bench and the root tests import pp_sim'
    allowed = ALLOWED_PP.get(package)
    if allowed is not None and top not in allowed and top not in SPECIAL:
        yield f'{package} imports of pp only {sorted(allowed) or "nothing"}'


def _modules(package_dir: Path, package: str) -> Iterator[Tuple[Path, bool]]:
    for sub, in_tests in ((package_dir / package, False), (package_dir / 'test', True)):
        if sub.is_dir():
            for f in sorted(sub.rglob('*.py')):
                yield f, in_tests


def check(src_dir) -> List[Violation]:
    """Every rule violation of the packages under `src_dir` (one folder per package)."""
    src = Path(src_dir)
    out: List[Violation] = []
    for package_dir in sorted(p for p in src.iterdir() if p.is_dir()):
        package = package_dir.name
        if not (package_dir / package).is_dir():
            continue                   # pp_msgs (CMake) or not a Python package
        declared = _declared(package_dir)
        for f, in_tests in _modules(package_dir, package):
            rel = str(f.relative_to(src.parent)) if src.parent in f.parents else str(f)
            try:
                found = imports_of(f.read_text(encoding='utf-8'), str(f))
            except SyntaxError as exc:
                out.append(Violation(rel, exc.lineno or 0, '?', f'cannot be parsed: {exc.msg}'))
                continue
            for line, module in found:
                for rule in _rules(package, f, module, in_tests):
                    out.append(Violation(rel, line, module, rule))
                top = _top(module)
                key = DECLARED_AS.get(top, top)
                needs_decl = top.startswith('pp_') or _is_ros(top) or top in DECLARED_AS
                if declared is not None and not in_tests and needs_decl and top != package \
                        and key not in declared:
                    out.append(Violation(rel, line, module,
                                         f'{key} is not a dependency in '
                                         f'{package}/package.xml'))
    return out


def module_imports(src_dir) -> Dict[str, Set[str]]:
    """{module: the pp modules it imports} of every module of the packages under `src_dir`
    (tests left out; `from pkg import name` counts as importing `pkg.name` when that is a
    module, else `pkg`)."""
    src = Path(src_dir)
    files: Dict[str, Path] = {}
    for package_dir in sorted(p for p in src.iterdir() if p.is_dir()):
        package = package_dir.name
        if (package_dir / package).is_dir():
            for f in sorted((package_dir / package).rglob('*.py')):
                parts = list(f.relative_to(package_dir).with_suffix('').parts)
                if parts[-1] == '__init__':
                    parts = parts[:-1]
                files['.'.join(parts)] = f
    graph: Dict[str, Set[str]] = {}
    for name, f in files.items():
        deps = set()
        for node in ast.walk(ast.parse(f.read_text(encoding='utf-8'), str(f))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                targets = [f'{node.module}.{a.name}' for a in node.names] + [node.module]
            for t in targets:
                while t and t not in files:
                    t = t.rpartition('.')[0]
                if t and t != name:
                    deps.add(t)
                    if isinstance(node, ast.ImportFrom):
                        break
        graph[name] = deps
    return graph


def cycles(src_dir) -> List[List[str]]:
    """The import cycles between the modules under `src_dir`: each strongly connected group
    of more than one module (Tarjan), its modules sorted. A package's `__init__` importing its
    own modules is left out (it runs first, so it closes no loop)."""
    graph = module_imports(src_dir)
    for name, deps in graph.items():
        graph[name] = {d for d in deps if not name.startswith(d + '.') and
                       not d.startswith(name + '.')}
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on: Set[str] = set()
    out: List[List[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Print the violations and import cycles under SRC (default: the source tree's src/);
    1 if any."""
    args = list(sys.argv[1:] if argv is None else argv)
    src = Path(args[0]) if args else Path(__file__).resolve().parents[2]
    found = check(src)
    for v in found:
        print(v)
    loops = cycles(src)
    for group in loops:
        print('import cycle: ' + ' <-> '.join(group))
    print(f'{len(found)} layer-rule violations, {len(loops)} import cycles under {src}')
    return 1 if found or loops else 0


if __name__ == '__main__':
    sys.exit(main())
