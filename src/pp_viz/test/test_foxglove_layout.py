"""The Foxglove layout of the demo (config/foxglove/demo_layout.json): a layout Foxglove's
"Import layout" reads, naming only topics the demo graphs publish."""

import json
import re

import pytest
import yaml

from pp_common.config import config_path, find_config_file

LAYOUT = 'foxglove/demo_layout.json'
DEMO = 'graphs/demo.yaml'
DEMO_IMAGES = 'graphs/demo_images.yaml'
#: the top-level keys of a layout file as Foxglove exports and imports it
LAYOUT_KEYS = {'configById', 'layout', 'globalVariables', 'userNodes', 'playbackConfig'}
#: the panel types the layout uses (the part of a panel id before `!`)
PANEL_TYPES = {'3D', 'Plot', 'Image', 'DiagnosticSummary'}

#: what the node processes of a graph publish, by module (read from the nodes: their
#: default topic names, resolved in the root namespace; `{camera}` is the camera's name);
#: the simulated camera's output is chosen by its `output` parameter, and the rig node
#: publishes CameraInfo only with `camera_info` true (CAMERA_OUTPUTS, RIG_CAMERA_INFO)
PUBLISHES = {
    'pp_sim.sim_node': ('/ball/truth', '/ball/truth_batch', '/referee/result', '/clock'),
    'pp_sim.camera_node': ('/{camera}/camera_info',),
    'pp_vision.detector_node': ('/ball/detections',),
    'pp_vision.rig_node': ('/tf_static',),
    'pp_vision.fusion_node': ('/ball/state',),
    'pp_predict.predictor_node': ('/ball/prediction',),
    'pp_racket.planner_node': ('/strike_goal', '/racket/pose', '/racket/twist'),
    'pp_viz.viz_node': ('/viz/markers', '/tf'),
}
CAMERA_OUTPUTS = {'detections': '/ball/detections', 'images': '/{camera}/image_raw'}
RIG_CAMERA_INFO = '/{camera}/camera_info'
#: what every pp node publishes (run_node's 1 Hz diagnostics, rclpy's own topics)
EVERY_NODE = ('/diagnostics', '/rosout', '/parameter_events')

#: the end of a topic name in a Foxglove message path (`/ball/state.position.x`,
#: `/strike_goal{status==1}.racket_pose`, `/topic[0]`)
_PATH_END = re.compile(r'[.{\[]')


def load_yaml(relative: str):
    return yaml.safe_load(find_config_file(relative).read_text(encoding='utf-8'))


def rig_of(graph: dict) -> dict:
    return load_yaml(graph['rig'])


def graph_topics(relative: str) -> set:
    """Every topic the node processes of a graph file publish (fully qualified)."""
    graph = load_yaml(relative)
    cameras = list(rig_of(graph)['cameras'])
    topics = set(EVERY_NODE)
    for node in graph['nodes']:
        if not node.get('enabled', True):
            continue
        module = node['module']
        assert module in PUBLISHES, (f'{relative}: node module {module}: add what it '
                                     f'publishes to PUBLISHES')
        params = node.get('parameters') or {}
        names = list(PUBLISHES[module])
        if module == 'pp_sim.camera_node':
            names.append(CAMERA_OUTPUTS[params.get('output', 'detections')])
        if module == 'pp_vision.rig_node' and params.get('camera_info', True):
            names.append(RIG_CAMERA_INFO)
        for name in names:
            topics.update({name.format(camera=c) for c in cameras})
    return topics


def named_topics(tree) -> set:
    """Every topic a panel configuration names: each string or key that starts with `/`
    (a topic, or a message path whose topic ends at the first `.`, `{` or `[`)."""
    found = set()
    if isinstance(tree, dict):
        for key, value in tree.items():
            found |= named_topics(key) | named_topics(value)
    elif isinstance(tree, list):
        for value in tree:
            found |= named_topics(value)
    elif isinstance(tree, str) and tree.startswith('/'):
        found.add(_PATH_END.split(tree, 1)[0])
    return found


def mosaic_leaves(node) -> list:
    """The panel ids of a layout's mosaic tree (leaves are ids, nodes have first/second)."""
    if isinstance(node, str):
        return [node]
    assert set(node) >= {'first', 'second', 'direction'}, node
    assert node['direction'] in ('row', 'column'), node
    assert 0 < node.get('splitPercentage', 50) < 100, node
    return mosaic_leaves(node['first']) + mosaic_leaves(node['second'])


@pytest.fixture(scope='module')
def layout() -> dict:
    return json.loads(config_path(LAYOUT).read_text(encoding='utf-8'))


def panels(layout: dict, kind: str) -> dict:
    return {k: v for k, v in layout['configById'].items() if k.split('!')[0] == kind}


def test_the_layout_is_a_foxglove_layout_file(layout):
    assert set(layout) == LAYOUT_KEYS
    leaves = mosaic_leaves(layout['layout'])
    assert sorted(leaves) == sorted(layout['configById']), 'every panel placed once'
    assert {pid.split('!')[0] for pid in leaves} <= PANEL_TYPES
    assert all(re.fullmatch(r'[A-Za-z0-9]+![\w-]+', pid) for pid in leaves), leaves
    assert layout['userNodes'] == {} and layout['globalVariables'] == {}


def test_every_topic_of_the_layout_is_one_the_demo_publishes(layout):
    demo, images = graph_topics(DEMO), graph_topics(DEMO_IMAGES)
    image_panels = panels(layout, 'Image')
    rest = {k: v for k, v in layout['configById'].items() if k not in image_panels}
    assert named_topics(rest) <= demo, sorted(named_topics(rest) - demo)
    # the camera images: `pp demo --images` only
    shown = named_topics(image_panels)
    assert shown <= images, sorted(shown - images)
    cameras = list(rig_of(load_yaml(DEMO_IMAGES))['cameras'])
    assert {f'/{c}/image_raw' for c in cameras} <= shown
    assert not {t for t in shown if t.endswith('/image_raw')} & demo


def test_the_3d_panel_follows_the_table_frame(layout):
    (scene,) = panels(layout, '3D').values()
    frame = rig_of(load_yaml(DEMO))['frame_id']
    assert scene['followTf'] == frame == 'table'
    assert load_yaml('viz.yaml')['viz']['ros__parameters']['frame_id'] == frame
    topics = set(scene['topics'])
    cameras = list(rig_of(load_yaml(DEMO))['cameras'])
    assert topics == {'/viz/markers'} | {f'/{c}/camera_info' for c in cameras}


def test_the_plots_show_ball_state_strike_and_racket_goal(layout):
    paths = [p['value'] for plot in panels(layout, 'Plot').values() for p in plot['paths']]
    for prefix in ('/ball/state.position.', '/ball/prediction{strike_valid==true}'
                   '.strike_point.', '/strike_goal{status==1}.racket_pose.position.'):
        assert {prefix + axis for axis in 'xyz'} <= set(paths), prefix
    (diagnostics,) = panels(layout, 'DiagnosticSummary').values()
    assert diagnostics['topicToRender'] == '/diagnostics'


@pytest.mark.parametrize('path,topic', [
    ('/ball/state.position.x', '/ball/state'),
    ('/strike_goal{status==1}.racket_pose.position.x', '/strike_goal'),
    ('/ball/prediction.positions[0]', '/ball/prediction'),
    ('/cam_left/image_raw', '/cam_left/image_raw'),
])
def test_a_message_path_names_its_topic(path, topic):
    assert named_topics({'paths': [{'value': path}], path: {}}) == {topic}


def test_a_topic_the_demo_does_not_publish_is_caught(layout):
    wrong = json.loads(json.dumps(layout))
    wrong['configById']['Plot!pp_ball_state']['paths'][0]['value'] = '/ball/stat.position.x'
    assert '/ball/stat' in named_topics(wrong['configById']) - graph_topics(DEMO)
