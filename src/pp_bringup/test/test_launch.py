"""The graph-file loader behind `pp demo` (no ROS graph): specs, overrides and refusals."""

import os
import textwrap

import pytest

from pp_bringup.launch import GraphOptions, load_graph, parse_overrides
from pp_common.config import config_path


def write(tmp_path, text, name='graph.yaml'):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_the_demo_graph_loads_with_its_parameter_files():
    specs = load_graph('graphs/demo.yaml')
    names = [s.name for s in specs]
    # one simulated camera per camera of the rig, in the rig file's order
    assert names == ['sim', 'cam_right', 'cam_left', 'cam_aux', 'rig', 'fusion', 'predictor',
                     'planner', 'viz']
    modules = {s.name: s.module for s in specs}
    assert modules['sim'] == 'pp_sim.sim_node'
    assert modules['predictor'] == 'pp_predict.predictor_node'
    assert modules['planner'] == 'pp_racket.planner_node'
    cams = [s for s in specs if s.module == 'pp_sim.camera_node']
    assert [c.parameters['camera'] for c in cams] == ['cam_right', 'cam_left', 'cam_aux']
    assert [c.parameters['seed'] for c in cams] == [1, 2, 3]        # independent noise
    sim = {s.name for s in specs if s.group == 'sim'}
    assert sim == {'sim', 'cam_right', 'cam_left', 'cam_aux'}
    for s in specs:
        assert s.params_files and all(config_path(f).is_file() for f in s.params_files)
        assert not s.namespace and not s.respawn and s.required


def test_overrides_take_precedence_and_must_name_a_node_of_the_graph():
    specs = load_graph('graphs/demo.yaml',
                       parse_overrides(['predictor.predictor=dual_ann', 'cam_left.seed=9',
                                        'sim.n_balls=3']))
    by = {s.name: s for s in specs}
    assert by['predictor'].parameters['predictor'] == 'dual_ann'
    assert by['predictor'].origins['predictor'] == '--set predictor.predictor'
    assert by['cam_left'].parameters['seed'] == 9
    assert by['cam_left'].parameters['camera'] == 'cam_left'
    assert by['sim'].parameters['n_balls'] == 3
    with pytest.raises(ValueError, match=r"--set nosuchnode.x: no node 'nosuchnode'"):
        load_graph('graphs/demo.yaml', parse_overrides(['nosuchnode.x=1']))


@pytest.mark.parametrize('item,value', [
    ('a.b=1', 1), ('a.b=1.5', 1.5), ('a.b=true', True), ('a.b=[1, 2]', [1, 2]),
    ('a.b=text', 'text'), ("a.b='3'", '3'), ('a.b.c=x', 'x'),
])
def test_override_values_are_yaml(item, value):
    node, _, rest = item.partition('.')
    param = rest.partition('=')[0]
    assert parse_overrides([item]) == {node: {param: value}}


@pytest.mark.parametrize('item', ['a.b', 'ab=1', '.b=1', 'a.=1', '=1'])
def test_malformed_overrides_are_refused(item):
    with pytest.raises(ValueError, match='node.param=value'):
        parse_overrides([item])


def test_a_graph_with_remappings_args_and_a_disabled_node(tmp_path):
    path = write(tmp_path, '''
        nodes:
          - name: a
            module: pp_bringup.relay_node
            parameters: {input_topic: x}
            remappings: {out: /robot/out}
            args: [--flag]
          - name: b
            module: pp_bringup.relay_node
            enabled: false
        ''')
    (spec,) = load_graph(path)
    assert spec.name == 'a' and spec.remappings == {'out': '/robot/out'}
    assert spec.args == ['--flag'] and spec.parameters == {'input_topic': 'x'}
    assert spec.command()[-2:] == ['-r', 'out:=/robot/out']


@pytest.mark.parametrize('text,message', [
    ('nodes: 3\n', 'expected a mapping with a list `nodes`'),
    ('[1, 2]\n', 'expected a mapping with a list `nodes`'),
    ('nodes: [3]\n', r'nodes\[0\]: expected a mapping'),
    ('nodes: [{name: a}]\n', r'nodes\[0\]: `module` must be a non-empty string'),
    ('nodes: [{name: "", module: m}]\n', r'`name` must be a non-empty string'),
    ('nodes: [{name: a, module: m, colour: red}]\n', r"unknown keys \['colour'\]"),
    ('nodes: [{name: a, module: m, parameters: [1]}]\n', r'`parameters` must be a mapping'),
    ('nodes: [{name: a, module: m, params_files: x.yaml}]\n', r'`params_files` must be a'),
    ('rigg: x\nnodes: []\n', r"unknown keys \['rigg'\]"),
    ('nodes: [{name: a, module: m, for_each_camera: true}]\n', r'needs \{camera\}'),
    ('nodes: [{name: "{camera}", module: m, for_each_camera: true}]\n', r'needs a rig'),
    ('nodes: [{name: a, module: m}, {name: a, module: n}]\n', "duplicate node name 'a'"),
    ('nodes: [{name: a, module: m, params_files: [no_such.yaml]}]\n',
     r'params file .*no_such.yaml does not exist'),
    ('nodes: [\n', 'graph file'),
])
def test_bad_graph_files_are_refused_naming_the_file_and_the_entry(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ValueError, match=message) as info:
        load_graph(path)
    assert str(path) in str(info.value)


def test_a_missing_graph_file_is_refused():
    with pytest.raises(ValueError, match='no_such_graph.yaml'):
        load_graph('graphs/no_such_graph.yaml')


def test_namespaces_the_graphs_and_the_nodes(tmp_path):
    path = write(tmp_path, '''
        namespace: table1
        nodes:
          - {name: a, module: pp_bringup.relay_node}
          - {name: b, module: pp_bringup.relay_node, namespace: left}
          - {name: c, module: pp_bringup.relay_node, namespace: /robot}
        ''')
    a, b, c = load_graph(path)
    assert (a.namespace, b.namespace, c.namespace) == ('/table1', '/table1/left', '/robot')
    assert b.full_name == '/table1/left/b'
    assert b.command()[b.command().index('--ros-args'):][:5] == [
        '--ros-args', '-r', '__node:=b', '-r', '__ns:=/table1/left']


def test_for_each_camera_expands_over_the_rig_and_rig_overrides_it(tmp_path):
    path = write(tmp_path, '''
        rig: rigs/paper000.yaml
        nodes:
          - name: det_{camera}
            for_each_camera: true
            module: pp_vision.detector_node
            parameters: {frame_id: '{camera}_optical', index: '{index}', label: 'n{number}'}
            remappings: {image_raw: '/{camera}/image_raw'}
          - name: fusion
            module: pp_vision.fusion_node
            params_files: [vision.yaml]
        ''')
    specs = load_graph(path)
    assert [s.name for s in specs] == ['det_cam_right', 'det_cam_left', 'det_cam_aux', 'fusion']
    right = specs[0]
    assert right.parameters == {'frame_id': 'cam_right_optical', 'index': 0, 'label': 'n1'}
    assert right.remappings == {'image_raw': '/cam_right/image_raw'}
    # the graph's rig reaches every node whose configuration has a `rig` parameter
    assert specs[-1].parameters['rig'] == 'rigs/paper000.yaml'
    quad = load_graph(path, options=GraphOptions(rig='rigs/quad200.yaml'))
    assert [s.name for s in quad][:4] == ['det_cam_right', 'det_cam_left', 'det_cam_aux_right',
                                          'det_cam_aux_left']
    assert quad[-1].parameters['rig'] == str(config_path('rigs/quad200.yaml'))
    assert quad[-1].origins['rig'] == '--rig'
    assert quad[0].origins.get('rig') is None           # no rig in its configuration
    with pytest.raises(ValueError, match=r'--rig rigs/no_such_rig.yaml: .*not found'):
        load_graph(path, options=GraphOptions(rig='rigs/no_such_rig.yaml'))


def test_sim_group_predictor_planner_and_record_switches(tmp_path):
    no_sim = load_graph('graphs/demo.yaml', options=GraphOptions(sim=False))
    assert [s.name for s in no_sim] == ['rig', 'fusion', 'predictor', 'planner', 'viz']
    specs = load_graph('graphs/demo.yaml', options=GraphOptions(
        predictor='dual_ann', planner='cascade', record='bags/run1'))
    by = {s.name: s for s in specs}
    assert by['predictor'].parameters['predictor'] == 'dual_ann'
    assert by['planner'].parameters['planner'] == 'cascade'
    assert by['planner'].origins['planner'] == '--planner'
    rec = specs[-1]
    assert (rec.name, rec.module, rec.parameters) == (
        'recorder', 'pp_bag.recorder_node', {'output': os.path.abspath('bags/run1')})
    assert rec.stop_last
    only_sim = write(tmp_path, 'sim: false\nnodes: [{name: s, module: m, group: sim}]\n')
    assert load_graph(only_sim) == []
    assert [s.name for s in load_graph(only_sim, options=GraphOptions(sim=True))] == ['s']
    with pytest.raises(ValueError, match=r"--predictor dual_ann: no node 'predictor'"):
        load_graph(only_sim, options=GraphOptions(sim=True, predictor='dual_ann'))


def test_a_users_params_file_comes_after_the_graphs(tmp_path):
    graph = write(tmp_path, '''
        nodes:
          - {name: predictor, module: pp_predict.predictor_node, params_files: [predict.yaml],
             parameters: {observations: 12}}
          - {name: planner, module: pp_racket.planner_node}
        ''')
    user = write(tmp_path, '''
        predictor:
          ros__parameters: {observations: 20, strike_x: 0.3}
        /**:
          ros__parameters: {use_sim_time: false}
        ''', 'mine.yaml')
    pred, plan = load_graph(graph, parse_overrides(['predictor.strike_x=0.35']),
                            GraphOptions(params_files=[str(user)]))
    assert pred.params_files == [str(config_path('predict.yaml')), str(user.resolve())]
    assert plan.params_files == [str(user.resolve())]
    # the user's file beats the graph's inline value; --set beats the user's file
    assert 'observations' not in pred.parameters
    assert pred.origins['observations'] == f'params file {user}'
    assert pred.parameters['strike_x'] == 0.35
    assert plan.origins['use_sim_time'] == f'params file {user} (/**)'
    bad = write(tmp_path, 'predicter:\n  ros__parameters: {a: 1}\n', 'bad.yaml')
    with pytest.raises(ValueError, match=r"params file .*bad.yaml: key 'predicter' names no"):
        load_graph(graph, options=GraphOptions(params_files=[str(bad)]))
    with pytest.raises(ValueError, match=r'--params-file .*missing.yaml: no such file'):
        load_graph(graph, options=GraphOptions(params_files=[str(tmp_path / 'missing.yaml')]))


def test_respawn_keys_are_read_and_checked(tmp_path):
    path = write(tmp_path, '''
        nodes:
          - {name: a, module: m, respawn: true, respawn_delay: 2, max_respawns: 5,
             required: false}
        ''')
    (a,) = load_graph(path)
    assert (a.respawn, a.respawn_delay, a.max_respawns, a.required) == (True, 2.0, 5, False)
    assert not a.standby
    for bad in ('respawn: 1', 'respawn_delay: -1', 'max_respawns: 1.5', 'required: yes2',
                'standby: 1'):
        path = write(tmp_path, f'nodes: [{{name: a, module: m, {bad}}}]\n')
        with pytest.raises(ValueError, match=rf'nodes\[0\]: `{bad.split(":")[0]}` must be'):
            load_graph(path)


def test_a_warm_standby_needs_respawn(tmp_path):
    (a,) = load_graph(write(tmp_path, 'nodes: [{name: a, module: m, respawn: true, '
                                      'standby: true}]\n'))
    assert a.standby and a.standby_command()[2:4] == ['pp_bringup.standby', 'm']
    assert a.standby_command()[4:] == a.command()[3:]
    with pytest.raises(ValueError, match=r'nodes\[0\]: `standby: true` needs `respawn: true`'):
        load_graph(write(tmp_path, 'nodes: [{name: a, module: m, standby: true}]\n'))


def test_a_namespaced_node_refuses_a_section_that_rcl_would_not_apply(tmp_path):
    """rcl matches a params-file section by the node's full name: `predictor:` does not
    reach /table1/predictor, which would silently run on its defaults."""
    path = write(tmp_path, '''
        namespace: table1
        nodes: [{name: predictor, module: pp_predict.predictor_node,
                 params_files: [predict.yaml]}]
        ''')
    with pytest.raises(ValueError, match=r"key 'predictor' does not reach node "
                                         r"/table1/predictor .* '/\*\*/predictor'"):
        load_graph(path)
    (tmp_path / 'ns.yaml').write_text('/**/predictor:\n  ros__parameters: {observations: 12}\n')
    path = write(tmp_path, '''
        namespace: table1
        nodes: [{name: predictor, module: pp_predict.predictor_node, params_files: [PATH]}]
        '''.replace('PATH', str(tmp_path / 'ns.yaml')))
    (spec,) = load_graph(path)
    assert spec.origins == {'observations': f'params file {tmp_path / "ns.yaml"}'}
