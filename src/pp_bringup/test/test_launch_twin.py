"""The ros2 launch twin (`launch/pp.launch.py`) is consistent with the graph file.

`launch` and `launch_ros` are not installable here, so the launch file is loaded with
minimal stand-ins for the four names it uses, which record their keyword arguments. This
is a consistency test of the launch file against `load_graph`: the same nodes,
executables (entry points in the packages' setup.py that run the graph's modules),
parameters and remappings.
"""

import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest

from pp_bringup.launch import entry_point, GraphOptions, load_graph

SRC = Path(__file__).resolve().parents[2]
LAUNCH_FILE = SRC / 'pp_bringup' / 'launch' / 'pp.launch.py'


class Recorded:
    """A stand-in launch entity: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class LaunchDescription(Recorded):
    pass


class DeclareLaunchArgument(Recorded):
    pass


class OpaqueFunction(Recorded):
    pass


class Shutdown(Recorded):
    pass


class Node(Recorded):
    pass


@pytest.fixture
def launch_file(monkeypatch):
    launch = types.ModuleType('launch')
    launch.LaunchDescription = LaunchDescription
    actions = types.ModuleType('launch.actions')
    actions.DeclareLaunchArgument = DeclareLaunchArgument
    actions.OpaqueFunction = OpaqueFunction
    actions.Shutdown = Shutdown
    launch_ros = types.ModuleType('launch_ros')
    ros_actions = types.ModuleType('launch_ros.actions')
    ros_actions.Node = Node
    for name, module in (('launch', launch), ('launch.actions', actions),
                         ('launch_ros', launch_ros), ('launch_ros.actions', ros_actions)):
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('pp_launch_file', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_launch(module, **arguments):
    """The Node actions of the launch description for `arguments` (the defaults else)."""
    desc = module.generate_launch_description()
    (entities,) = desc.args
    declared = {e.args[0]: e.kwargs['default_value'] for e in entities
                if isinstance(e, DeclareLaunchArgument)}
    assert set(arguments) <= set(declared)
    context = types.SimpleNamespace(launch_configurations=dict(declared, **arguments))
    (opaque,) = [e for e in entities if isinstance(e, OpaqueFunction)]
    nodes = opaque.kwargs['function'](context)
    assert all(isinstance(n, Node) for n in nodes)
    return declared, [n.kwargs for n in nodes]


def console_scripts():
    """{(package, executable): module} from every package's setup.py."""
    out = {}
    for setup in SRC.glob('*/setup.py'):
        for exe, module in re.findall(r"'(\w+) = ([\w.]+):main'", setup.read_text()):
            out[(setup.parent.name, exe)] = module
    return out


def test_the_launch_file_names_the_graphs_nodes_parameters_and_remappings(launch_file):
    declared, nodes = run_launch(launch_file, check='false')
    assert declared['graph'] == 'graphs/demo.yaml'
    specs = load_graph('graphs/demo.yaml')
    assert [n['name'] for n in nodes] == [s.name for s in specs]
    scripts = console_scripts()
    for node, spec in zip(nodes, specs):
        assert (node['package'], node['executable']) == entry_point(spec.module)
        assert scripts[(node['package'], node['executable'])] == spec.module
        assert node['namespace'] == spec.namespace
        assert node['parameters'] == spec.params_files + [spec.parameters]
        assert node['remappings'] == list(spec.remappings.items())
        assert node['arguments'] == spec.args


def test_the_launch_arguments_reach_the_graph_as_pp_launchs_options(launch_file, tmp_path):
    mine = tmp_path / 'mine.yaml'
    mine.write_text('planner:\n  ros__parameters: {replan_period: 0.1}\n')
    _, nodes = run_launch(launch_file, check='false', sim='false', predictor='dual_ann',
                          params_file=str(mine), record=str(tmp_path / 'bag'))
    specs = load_graph('graphs/demo.yaml', options=GraphOptions(
        sim=False, predictor='dual_ann', params_files=[str(mine)],
        record=str(tmp_path / 'bag')))
    assert [n['name'] for n in nodes] == [s.name for s in specs] == [
        'rig', 'fusion', 'predictor', 'planner', 'viz', 'recorder']
    by = {n['name']: n for n in nodes}
    assert by['predictor']['parameters'][-1]['predictor'] == 'dual_ann'
    assert by['planner']['parameters'][-2] == str(mine.resolve())
    assert (by['recorder']['package'], by['recorder']['executable']) == ('pp_bag',
                                                                         'recorder')
    # a required node without respawn ends the launch when it exits
    assert isinstance(by['fusion']['on_exit'], Shutdown)


def test_every_node_module_has_an_entry_point():
    scripts = set(console_scripts().values())
    modules = {f'{p.parent.name}.{p.stem}' for p in SRC.glob('*/*/*_node.py')
               if p.parent.name == p.parent.parent.name}       # modules, not tests
    modules.discard('pp_common.ros_node')            # the shared main(), not a node
    assert modules <= scripts, sorted(modules - scripts)
