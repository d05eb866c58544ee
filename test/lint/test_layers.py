"""The layer rules of README's layout section, read from the imports of every module."""

import textwrap
from pathlib import Path

import pytest

from pp_bench.layers import check, cycles, imports_of

ROOT = Path(__file__).resolve().parents[2]

DEPS = {'pp_physics': ['python3-numpy'],
        'pp_bag': ['pp_physics', 'pp_common'],
        'pp_viz': ['pp_predict', 'pp_common'],
        'pp_bench': ['pp_bringup', 'pp_sim'],
        'pp_common': ['rclpy'],
        'pp_vision': ['pp_common', 'pp_physics', 'pp_msgs', 'rclpy'],
        'pp_predict': ['pp_common', 'pp_physics', 'pp_msgs', 'rclpy'],
        'pp_racket': ['pp_physics'],
        'pp_sim': ['pp_vision', 'pp_physics'],
        'pp_bringup': ['pp_sim', 'rclpy']}


def make_tree(tmp_path: Path, files: dict) -> Path:
    """A src/ tree with package.xml per package and the given module sources."""
    src = tmp_path / 'src'
    for pkg, deps in DEPS.items():
        (src / pkg / pkg).mkdir(parents=True)
        (src / pkg / pkg / '__init__.py').write_text('')
        body = ''.join(f'<exec_depend>{d}</exec_depend>' for d in deps)
        (src / pkg / 'package.xml').write_text(f'<package format="3">{body}</package>')
    for rel, text in files.items():
        p = src / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text))
    return src


def test_the_tree_keeps_the_layer_rules():
    found = check(ROOT / 'src')
    assert not found, 'layer rules broken:\n' + '\n'.join(map(str, found))


def test_imports_are_read_from_the_code_not_the_file_name():
    src = '''
    import os, numpy as np
    from pp_physics.flight import rk4_step
    def f():
        import rclpy.node
        try:
            from pp_sim import world
        except ImportError:
            pass
    from . import sibling
    '''
    found = [m for _, m in imports_of(textwrap.dedent(src))]
    assert sorted(found) == sorted(['os', 'numpy', 'pp_physics.flight', 'rclpy.node', 'pp_sim'])


CASES = [
    ('pp_predict/pp_predict/core.py', 'def f():\n    import rclpy\n', 'rclpy',
     'core module imports no rclpy'),
    ('pp_vision/pp_vision/fusion.py', 'from pp_common.ros_qos import STREAM_QOS\n',
     'pp_common.ros_qos', 'no ROS helper'),
    ('pp_common/pp_common/config.py', 'import rclpy\n', 'rclpy', 'no rclpy'),
    ('pp_physics/pp_physics/flight.py', 'from pp_msgs.msg import BallState\n', 'pp_msgs.msg',
     'pp_physics imports no other pp package'),
    ('pp_physics/pp_physics/flight.py', 'import pp_common.config\n', 'pp_common.config',
     'pp_physics imports no other pp package'),
    ('pp_predict/pp_predict/x.py', 'from pp_vision.camera import CameraModel\n',
     'pp_vision.camera', 'pp_predict imports of pp only'),
    ('pp_racket/pp_racket/x.py', 'from pp_predict.base import Prediction\n',
     'pp_predict.base', 'pp_racket imports of pp only'),
    ('pp_vision/pp_vision/x.py', 'import pp_predict\n', 'pp_predict', 'pp_vision imports'),
    ('pp_vision/pp_vision/x.py', 'from pp_racket import planner\n', 'pp_racket',
     'pp_vision imports'),
    ('pp_vision/test/test_x.py', 'from pp_sim.render import Renderer\n', 'pp_sim.render',
     'only pp_bringup, pp_bench and the root tests import pp_sim'),
    ('pp_predict/pp_predict/x.py', 'from pp_sim.dataset import generate\n', 'pp_sim.dataset',
     'only pp_bringup, pp_bench and the root tests import pp_sim'),
    ('pp_sim/pp_sim/x.py', 'from pp_bringup.paths import repo_root\n', 'pp_bringup.paths',
     'only pp_bench imports pp_bringup'),
    ('pp_bringup/pp_bringup/x.py', 'from pp_bench.predict import eval_file\n',
     'pp_bench.predict', 'no package imports pp_bench'),
    ('pp_bag/pp_bag/x.py', 'from pp_physics.geometry import TABLE\n', 'pp_physics.geometry',
     'pp_bag imports of pp only'),
    ('pp_viz/pp_viz/x.py', 'from pp_predict.base import Prediction\n', 'pp_predict.base',
     'pp_viz imports of pp only'),
    ('pp_racket/pp_racket/x.py', 'import numpy\n', 'numpy',
     'python3-numpy is not a dependency in pp_racket/package.xml'),
]


@pytest.mark.parametrize('rel,text,module,rule', CASES, ids=[c[0] + ':' + c[2] for c in CASES])
def test_the_checker_catches_a_violation(tmp_path, rel, text, module, rule):
    found = check(make_tree(tmp_path, {rel: text}))
    hits = [v for v in found if v.module == module and rule in v.rule]
    assert len(hits) == 1 and all(v.module == module for v in found), found
    assert hits[0].path.endswith(rel) and hits[0].line >= 1
    assert module in str(hits[0]) and rel in str(hits[0])


def test_the_checker_lets_the_allowed_imports_pass(tmp_path):
    files = {
        'pp_predict/pp_predict/core.py': 'import numpy\nfrom pp_physics import flight\n'
                                         'from pp_common.config import find_config_file\n',
        'pp_predict/pp_predict/predictor_node.py': 'import rclpy\n'
                                                   'from pp_common.ros_node import run_node\n'
                                                   'from pp_msgs.msg import BallState\n',
        'pp_predict/test/test_core.py': 'import rclpy\nimport pytest\n',
        'pp_common/pp_common/ros_node.py': 'import rclpy\n',
        'pp_sim/pp_sim/render.py': 'from pp_vision.camera import CameraModel\n',
        'pp_bringup/pp_bringup/demo.py': 'from pp_sim.render import Renderer\nimport rclpy\n',
        'pp_bench/pp_bench/bench.py': 'from pp_bringup.paths import repo_root\n'
                                      'from pp_sim.render import Renderer\n',
    }
    src = make_tree(tmp_path, files)
    (src / 'pp_predict' / 'package.xml').write_text(
        '<package format="3"><exec_depend>python3-numpy</exec_depend><exec_depend>pp_physics'
        '</exec_depend><exec_depend>pp_common</exec_depend><exec_depend>pp_msgs</exec_depend>'
        '<exec_depend>rclpy</exec_depend></package>')
    assert check(src) == []


def test_the_tree_has_no_import_cycle():
    loops = cycles(ROOT / 'src')
    assert not loops, 'import cycles:\n' + '\n'.join(' <-> '.join(g) for g in loops)


def test_a_cycle_is_found_through_a_function_local_import(tmp_path):
    src = make_tree(tmp_path, {
        'pp_sim/pp_sim/a.py': 'from pp_sim.b import g\n',
        'pp_sim/pp_sim/b.py': 'def g():\n    from pp_sim import a\n    return a\n',
        'pp_sim/pp_sim/c.py': 'from pp_sim import a\n',
    })
    assert cycles(src) == [['pp_sim.a', 'pp_sim.b']]
