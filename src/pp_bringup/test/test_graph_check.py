"""`pp launch` refuses a bad configuration before any node starts, naming the file and
the key: parameters checked against the node classes' declared descriptors, unknown
nodes, modules and files (the CLI in a process of its own, as a user runs it)."""

import os
import subprocess
import sys
import textwrap

import pytest

from pp_bringup.launch import load_graph
from pp_bringup.graph_check import check_specs
from pp_common.config import config_path

DEMO = str(config_path('graphs/demo.yaml'))


def pp_launch(tmp_path, *args):
    env = dict(os.environ, ROS_DOMAIN_ID='0')       # the check must not use it
    res = subprocess.run([sys.executable, '-m', 'pp_bringup.commands.launch', *map(str, args),
                          '--log-dir', str(tmp_path / 'logs')],
                         capture_output=True, text=True, env=env, timeout=120)
    return res.returncode, res.stdout, res.stderr.splitlines()


def test_bad_values_and_undeclared_parameters_are_refused_before_anything_starts(tmp_path):
    mine = tmp_path / 'mine.yaml'
    mine.write_text('predictor:\n  ros__parameters:\n    observations: 1\n')
    rc, out, err = pp_launch(tmp_path, DEMO, '--set', 'predictor.strike_x=99',
                             '--set', 'sim.rate=0', '--set', 'sim.n_ball=3',
                             '--set', 'cam_left.seed=x', '--params-file', mine,
                             '--planner', 'nosuch', '--duration', 5)
    assert rc == 2, (out, err)
    assert not (tmp_path / 'logs').exists() and out == ''        # nothing started
    where = f'pp launch: graph {DEMO}: node'
    assert f"{where} 'predictor': parameter strike_x = 99.0 out of range [-0.5, 1.37]  " \
           '(set by --set predictor.strike_x)' in err
    assert f"{where} 'sim': parameter rate = 0.0 out of range [0.01, 10.0]  " \
           '(set by --set sim.rate)' in err
    assert f"{where} 'sim': parameter n_ball is not declared by pp_sim.sim_node  " \
           '(set by --set sim.n_ball)' in err
    assert f"{where} 'cam_left': parameter seed = 'x' is of type string, expected integer" \
           '  (set by --set cam_left.seed)' in err
    assert f"{where} 'predictor': parameter observations = 1 out of range [3, 200]  " \
           f'(set by params file {mine})' in err
    assert any(line.startswith(f"{where} 'planner': ") and "unknown planner 'nosuch'" in line
               for line in err), err
    assert err[-1] == 'pp launch: 6 problem(s); nothing started'


@pytest.mark.parametrize('args,message', [
    (['--set', 'nosuch.x=1'], "--set nosuch.x: no node 'nosuch'"),
    (['--rig', 'no_such_rig.yaml'], '--rig no_such_rig.yaml: config file no_such_rig.yaml'),
    (['--params-file', 'no_such_params.yaml'], '--params-file no_such_params.yaml: no such'),
    (['--set', 'sim.rate'], "override 'sim.rate' is not of the form node.param=value"),
    (['--record', '.'], '--record .: exists already (give a new directory)'),
])
def test_unknown_nodes_and_missing_files_are_refused(tmp_path, args, message):
    rc, out, err = pp_launch(tmp_path, DEMO, *args)
    assert rc == 2 and len(err) == 1 and message in err[0], err
    assert err[0].endswith('nothing started') and not (tmp_path / 'logs').exists()


def test_a_missing_graph_and_an_unknown_module_are_refused(tmp_path):
    rc, _, err = pp_launch(tmp_path, 'graphs/no_such_graph.yaml')
    assert rc == 2 and 'no_such_graph.yaml' in err[0], err
    graph = tmp_path / 'g.yaml'
    graph.write_text(textwrap.dedent('''
        nodes:
          - {name: relay, module: pp_bringup.relay_node, parameters: {input_topic: a}}
          - {name: ghost, module: pp_bringup.no_such_node}
        '''))
    rc, _, err = pp_launch(tmp_path, graph)
    assert rc == 2 and len(err) == 2, err
    assert err[0].startswith(f"pp launch: graph {graph}: node 'ghost': module "
                             'pp_bringup.no_such_node cannot be imported'), err


def test_the_check_passes_the_demo_graph_and_gives_integers_to_doubles_as_doubles():
    specs = load_graph('graphs/demo.yaml', {'sim': {'rate': 2}, 'planner': {
        'swing_direction': [1, 0, 0]}})
    assert check_specs(specs, 'demo') == []
    by = {s.name: s for s in specs}
    assert by['sim'].parameters['rate'] == 2.0 and isinstance(by['sim'].parameters['rate'],
                                                              float)
    assert by['planner'].parameters['swing_direction'] == [1.0, 0.0, 0.0]
