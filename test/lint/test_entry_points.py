"""Every module string the tree names resolves: `python -m MODULE` in code and docs, each
graph file's `module:`, NodeSpec modules, every console script and `pp` command entry point of
the packages' setup.py; every node module a graph starts has a console script (the launcher
and the `ros2 launch` twin find executables there). A rename fails here, not at run time."""

import ast
import importlib
import importlib.util
import re
import subprocess
from pathlib import Path

import pytest
import yaml

from pp_bringup.launch import entry_point

ROOT = Path(__file__).resolve().parents[2]
DASH_M = re.compile(r"python3? -m ((?:pp_|pytest)[\w.]*)|'-m', '(pp_[\w.]+)'")
GRAPH_MODULE = re.compile(r'module:\s*(pp_[\w.]+)')
NODESPEC = re.compile(r"NodeSpec\(\s*[^,()]+,\s*'(pp_[\w.]+)'")


def tracked(*suffixes):
    out = subprocess.run(['git', 'ls-files', '-z'], cwd=ROOT, capture_output=True,
                         check=True).stdout.decode().split('\0')
    for rel in filter(None, out):
        p = ROOT / rel
        if p.suffix in suffixes and p.is_file():
            yield rel, p.read_text(encoding='utf-8')


def named_modules():
    """{module: first place that names it} for `python -m`, `module:` and NodeSpec strings."""
    found = {}
    for rel, text in tracked('.py', '.md', '.yaml', '.yml', '.cfg', '.txt', ''):
        for n, line in enumerate(text.splitlines(), 1):
            for pattern in (DASH_M, GRAPH_MODULE, NODESPEC):
                for m in pattern.finditer(line):
                    mod = next(g for g in m.groups() if g).rstrip('.')
                    found.setdefault(mod, f'{rel}:{n}')
    return found


def setup_entry_points():
    """(package, group, 'name = module:function') of every entry point in src/*/setup.py."""
    out = []
    for setup in sorted((ROOT / 'src').glob('*/setup.py')):
        tree = ast.parse(setup.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.keyword) and node.arg == 'entry_points':
                for key, value in zip(node.value.keys, node.value.values):
                    for item in value.elts:
                        out.append((setup.parent.name, key.value, item.value))
    return out


def test_the_tree_names_modules():
    names = named_modules()
    assert 'pp_bringup.cli' in names or any(m.startswith('pp_') for m in names)
    assert len(names) > 20


@pytest.mark.parametrize('module,where', sorted(named_modules().items()))
def test_every_named_module_resolves(module, where):
    if module == 'pytest' or 'no_such' in module:     # pytest; a test's deliberate bad name
        return
    assert importlib.util.find_spec(module) is not None, f'{where}: no module {module}'


@pytest.mark.parametrize('package,group,entry', setup_entry_points())
def test_every_entry_point_resolves(package, group, entry):
    name, _, target = entry.partition('=')
    module, _, func = target.strip().partition(':')
    assert module.split('.')[0] == package, f"{package}/setup.py: {entry} is another package's"
    assert callable(getattr(importlib.import_module(module), func)), f'{package}: {entry}'


def graph_node_modules():
    out = set()
    for f in sorted((ROOT / 'config' / 'graphs').glob('*.yaml')):
        doc = yaml.safe_load(f.read_text())
        for node in doc.get('nodes', []):
            out.add((f.name, node['module']))
    return sorted(out)


def test_graph_files_name_nodes():
    assert len(graph_node_modules()) >= 5


@pytest.mark.parametrize('graph,module', graph_node_modules())
def test_every_graph_node_has_a_console_script(graph, module):
    package, executable = entry_point(module)
    assert package == module.split('.')[0] and executable, f'{graph}: {module}'


def test_a_module_without_a_console_script_is_refused():
    with pytest.raises(ValueError, match='no installed package has a console script'):
        entry_point('pp_sim.launcher')
