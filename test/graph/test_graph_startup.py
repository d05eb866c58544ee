"""Every node executable starts through the one start-up check (pp_common.ros_node): a bad
parameter value or a bad or missing file stops it with exit 2 and a single FATAL line
naming what is wrong, no traceback. Each case is a real node process (`python -m MODULE
--ros-args ...`) in a private ROS domain with loopback-only discovery."""

import ast
from pathlib import Path
import subprocess
import sys

import pytest

from pp_common.domains import ensure_private_domain

ROOT = Path(__file__).resolve().parents[2]
#: [s] longest a node may take to refuse its configuration (imports on a loaded machine)
TIMEOUT = 90.0

#: (module, parameters as `name:=value`, a word the FATAL line must hold); the module
#: strings are the node executables' (console_scripts of src/*/setup.py)
CASES = [
    ('pp_vision.detector_node', ['source:=camera'], "'camera' is not one of topic, video"),
    ('pp_vision.detector_node', ['max_image_pixels:=1'], 'max_image_pixels'),
    ('pp_vision.detector_node', ['ball:=no_such_ball.yaml'], 'no_such_ball.yaml'),
    ('pp_vision.fusion_node', ['method:=best'], "method: 'best'"),
    ('pp_vision.fusion_node', ['rig:=rigs/no_such_rig.yaml'], 'no_such_rig.yaml'),
    # the EventsExecutor runs no timer on the simulated clock
    ('pp_vision.fusion_node', ['executor:=events', 'use_sim_time:=true'],
     'use_sim_time is true'),
    ('pp_vision.fusion_node', ['executor:=threads'], "'threads' is not one of single, events"),
    # the queue lag needs the message info, which the EventsExecutor does not pass
    ('pp_predict.predictor_node', ['executor:=events', 'max_queue_lag:=0.03'],
     'max_queue_lag: 0.03 s needs the message info'),
    ('pp_predict.predictor_node', ['predictor:=no_such_predictor'], 'no_such_predictor'),
    ('pp_racket.planner_node', ['speed_mode:=fastest'], 'fastest'),
    # an identification file that is no racket model (a YAML file)
    ('pp_racket.planner_node', [f'identification.file:={ROOT / "config" / "sim.yaml"}'],
     'sim.yaml: not JSON'),
    ('pp_sim.sim_node', ['presets:=[lob]'], 'lob'),
    ('pp_sim.sim_node', ['tick:=1.0'], 'tick'),
    ('pp_sim.sim_node', ['racket:=shiny'], "racket 'shiny'"),
    ('pp_sim.camera_node', ['camera:=cam_nowhere'], 'cam_nowhere'),
    ('pp_sim.camera_node', ['rig:=rigs/no_such_rig.yaml'], 'no_such_rig.yaml'),
    ('pp_viz.viz_node', ['max_points:=1'], 'max_points'),
    ('pp_viz.serve_node', ['host:=10.0.0.1'], 'not a loopback address'),
    ('pp_vision.rig_node', ['rig:=rigs/no_such_rig.yaml'], 'no_such_rig.yaml'),
    ('pp_vision.rig_node', ['base.frame_id:=robot_base', 'base.pose:=[0.0, 1.0]'],
     'base.pose: expected 7 numbers'),
    ('pp_vision.rig_node', ['camera_info_topic:=info'], 'has no {camera}'),
    ('pp_vision.fusion_node', ['diagnostics_period:=-1.0'], 'diagnostics_period'),
    ('pp_racket.guard_node', ["key_files:=['/nonexistent/pp_no_such_key']"], 'pp_no_such_key'),
    ('pp_bag.recorder_node', ['depth:=0'], 'depth'),
    ('pp_bag.player_node', ['bag:=/nonexistent/pp_no_such_bag'], 'pp_no_such_bag'),
    ('pp_bringup.relay_node', ['message_type:=pp_nothing/msg/Nothing'], 'pp_nothing'),
]


def node_modules():
    """The modules of the node executables: every `console_scripts` entry of a package's
    setup.py whose module is a `*_node`."""
    modules = set()
    for setup in sorted(ROOT.glob('src/*/setup.py')):
        for node in ast.walk(ast.parse(setup.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                    and ' = ' in node.value and node.value.endswith(':main'):
                module = node.value.split(' = ', 1)[1].rsplit(':', 1)[0]
                if module.endswith('_node'):
                    modules.add(module)
    return modules


def test_every_node_executable_has_a_bad_configuration_case():
    modules = node_modules()
    assert len(modules) >= 10, modules
    assert modules == {module for module, _, _ in CASES}


@pytest.mark.parametrize('module, parameters, word', CASES,
                         ids=[f'{m.split(".")[-1]}-{p[0].split(":=")[0]}'
                              for m, p, _ in CASES])
def test_a_bad_configuration_is_one_fatal_line_and_exit_2(module, parameters, word):
    ensure_private_domain()
    args = [a for p in parameters for a in ('-p', p)]
    res = subprocess.run([sys.executable, '-m', module, '--ros-args'] + args,
                         capture_output=True, text=True, timeout=TIMEOUT,
                         stdin=subprocess.DEVNULL)
    out = res.stdout + res.stderr
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert res.returncode == 2, out
    assert 'Traceback' not in out, out
    assert len(lines) == 1, out
    assert 'FATAL' in lines[0] and 'bad configuration' in lines[0], lines
    assert word in lines[0], lines
