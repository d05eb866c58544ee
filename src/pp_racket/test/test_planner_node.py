"""The planner node in this process (rclpy, no graph): the workspace parameters declared
from the Workspace dataclass with their ranges, and refusals counted and logged through
the core's FaultLog, throttled per kind with the running count."""

import pytest
import rclpy
from rclpy.parameter import Parameter

from pp_common.stamps import to_time
from pp_msgs.msg import PredictedTrajectory
from pp_racket.adapters import SPIN_SOURCES
from pp_racket.pipeline import PLANNER_FAULTS
from pp_racket.planner_node import PlannerNode
from pp_racket.workspace import Workspace


class Lines:
    """A logger that keeps its warnings."""

    def __init__(self):
        self.warnings = []

    def warning(self, line, **kw):
        self.warnings.append(line)

    def __getattr__(self, name):
        return lambda *a, **kw: None


@pytest.fixture
def node():
    rclpy.init()
    n = PlannerNode()
    yield n
    n.destroy_node()
    rclpy.try_shutdown()


def test_the_workspace_parameters_are_the_dataclass_with_its_ranges(node):
    assert node.workspace == Workspace()
    lead, box = node.describe_parameters(['workspace.lead_time', 'workspace.x_range'])
    r = lead.floating_point_range[0]
    assert (r.from_value, r.to_value, r.step) == (0.0, 5.0, 0.0)
    assert lead.read_only and box.read_only and not box.floating_point_range
    assert node.get_parameter('workspace.x_range').value == list(Workspace().x_range)
    assert not node.set_parameters([Parameter('workspace.lead_time', value=0.2)])[0].successful


def test_refusals_are_counted_by_kind_and_logged_throttled(node):
    lines = Lines()
    node.get_logger = lambda: lines
    assert set(PLANNER_FAULTS) <= set(node.core.faults.counts)
    msg = PredictedTrajectory(trajectory_id=1)
    msg.header.frame_id = 'world'
    for _ in range(3):
        node._on_prediction(msg)
    assert node.core.counts['prediction rejected'] == 3
    assert node.core.faults.counts['prediction rejected'] == 3
    assert lines.warnings == ["frame_id 'world' is not 'table' (prediction rejected: 1 so far)"]
    node._on_malformed('targets', ValueError('truncated'))
    assert lines.warnings[-1] == ('a message of the targets is not readable: truncated '
                                  '(message malformed: 1 so far)')
    assert node.received == {'predictions': 3, 'targets': 1, 'states': 0}


def test_the_spin_source_is_a_validated_parameter_and_its_use_is_logged(node):
    lines = Lines()
    lines.info = lambda line, **kw: lines.warnings.append(line)
    node.get_logger = lambda: lines
    (desc,) = node.describe_parameters(['spin_source'])
    assert node.get_parameter('spin_source').value == 'auto' == node.core.spin_source
    assert all(name in desc.description for name in SPIN_SOURCES) and not desc.read_only
    refused = node.set_parameters([Parameter('spin_source', value='guess')])[0]
    assert not refused.successful and "'auto', 'prediction', 'estimate', 'none'" in refused.reason
    assert node.core.spin_source == 'auto'
    assert node.set_parameters([Parameter('spin_source', value='estimate')])[0].successful
    assert node.core.spin_source == 'estimate'
    assert node.set_parameters([Parameter('spin_source', value='auto')])[0].successful
    # a plan from a prediction with its own spin: counted, and the change of source logged
    now = node.get_clock().now().nanoseconds * 1e-9
    msg = PredictedTrajectory(trajectory_id=7, predictor='test')
    msg.header.frame_id = 'table'
    msg.header.stamp = to_time(now)
    msg.strike_valid = True
    msg.strike_time = to_time(now + 0.5)
    msg.strike_point.x, msg.strike_point.y, msg.strike_point.z = 0.4, 0.1, 0.25
    msg.strike_velocity.x, msg.strike_velocity.z = -4.0, 1.0
    msg.strike_spin_valid = True
    msg.strike_spin.y = -150.0
    node._on_prediction(msg)
    assert node.counts['spin_prediction'] == 1
    assert lines.warnings[-1] == ('plans take the incoming spin from: prediction '
                                  '(spin_source auto, ball 7)')


def test_the_default_is_free_speed_within_the_return_limits(node):
    from pp_racket.base import MAX_APEX_HEIGHT, MIN_NET_CLEARANCE, SPEED_FREE
    assert node.get_parameter('planner').value == 'physics'
    assert node.planner_config.speed_mode == SPEED_FREE
    assert node.get_parameter('return.max_apex_height').value == MAX_APEX_HEIGHT
    assert node.get_parameter('return.min_net_clearance').value == MIN_NET_CLEARANCE
    assert node.planner_config.max_apex_height == MAX_APEX_HEIGHT
    assert node.core.planner.config.min_net_clearance == MIN_NET_CLEARANCE


def test_racket_yaml_asks_for_free_speed_and_the_default_return_limits():
    from pathlib import Path

    import yaml

    from pp_racket.base import MAX_APEX_HEIGHT, MIN_NET_CLEARANCE
    root = Path(__file__).resolve().parents[3]
    params = yaml.safe_load((root / 'config' / 'racket.yaml').read_text())
    params = params['planner']['ros__parameters']
    assert (params['planner'], params['speed_mode']) == ('physics', 'free')
    assert params['return.max_apex_height'] == MAX_APEX_HEIGHT
    assert params['return.min_net_clearance'] == MIN_NET_CLEARANCE


def worn_file(path):
    """An estimator's file after strikes of the worn racket."""
    import numpy as np

    from pp_physics.contacts import racket_rebound
    from pp_physics.params import RACKET_PRESETS
    from pp_racket.base import PlannerConfig
    from pp_racket.racket_model import RacketModelEstimator
    worn = RACKET_PRESETS['worn']
    est = RacketModelEstimator(PlannerConfig(speed_mode='free'))
    rng = np.random.default_rng(0)
    for _ in range(30):
        v0 = np.array([rng.uniform(-7, -3), rng.uniform(-1, 1), rng.uniform(0, 2)])
        n = np.array([1.0, rng.uniform(-0.2, 0.2), rng.uniform(0.0, 0.4)])
        n /= np.linalg.norm(n)
        vr = rng.uniform(1, 4) * n
        v1, _ = racket_rebound(v0, np.zeros(3), n, vr, worn)
        est.observe(v0, np.zeros(3), n, vr, v1)
    est.save(path)
    return est


def test_identification_file_switch_reset_and_save(tmp_path):
    """The identified racket read at start and planned with; switched off and on at run
    time; reset to the nominal one (the service's callback); saved at shutdown; a state
    in another frame refused and counted; a malformed file stops the node in one line."""
    from std_srvs.srv import Trigger

    from pp_common.ros_node import BadConfiguration
    from pp_physics.params import RacketParams
    from pp_racket.racket_model import RacketModelEstimator
    path = tmp_path / 'racket.json'
    saved = worn_file(path)
    rclpy.init(args=['--ros-args', '-p', f'identification.file:={path}'])
    try:
        node = PlannerNode()
        try:
            assert node.identification.enabled and node.identification.path == str(path)
            assert node.identification.estimator.racket() == saved.racket()
            assert node.core.planner.config.racket == saved.racket()
            assert abs(saved.racket().k_e - 0.702) < 0.01
            (desc,) = node.describe_parameters(['identification.file'])
            assert desc.read_only
            assert node.set_parameters([Parameter('identification.enabled',
                                                  value=False)])[0].successful
            assert node.core.planner.config.racket == RacketParams()
            assert node.set_parameters([Parameter('identification.enabled',
                                                  value=True)])[0].successful
            assert node.core.planner.config.racket == saved.racket()
            from pp_msgs.msg import BallState
            msg = BallState()
            msg.header.frame_id = 'world'
            node._on_state(msg)
            assert node.core.counts['state rejected'] == 1 and node.received['states'] == 1
            res = node._on_reset(Trigger.Request(), Trigger.Response())
            assert res.success and 'nominal' in res.message
            assert node.core.planner.config.racket == RacketParams()
        finally:
            node.destroy_node()
        again = RacketModelEstimator()
        again.load(path)
        assert again.racket() == RacketParams() and again.used == 0
        path.write_text('{"format": "pp-racket-model/1"}')
        with pytest.raises(BadConfiguration):
            PlannerNode()
    finally:
        rclpy.try_shutdown()


def test_a_node_built_and_destroyed_writes_no_identification_file(tmp_path):
    """The launcher's parameter check builds each node once: nothing identified, nothing
    written."""
    path = tmp_path / 'racket.json'
    rclpy.init(args=['--ros-args', '-p', f'identification.file:={path}'])
    try:
        node = PlannerNode()
        assert 'starting from the nominal one' in node.identification.loaded
        node.destroy_node()
        assert not path.exists()
    finally:
        rclpy.try_shutdown()


def test_with_a_key_every_goal_published_is_signed_and_verifies(tmp_path):
    """auth.key_file: the planner signs each goal just before it publishes it, counters
    increasing; the guard's verifier accepts them and refuses a replayed one."""
    from pp_msgs.msg import StrikeGoal
    from pp_racket.goal_auth import GoalVerifier, load_key, write_key_file
    key_file = tmp_path / 'goal.key'
    write_key_file(key_file)
    rclpy.init(args=['--ros-args', '-p', f'auth.key_file:={key_file}'])
    try:
        n = PlannerNode()
        sent = []
        n.goal_pub.publish = sent.append
        for k in range(3):
            goal = StrikeGoal(trajectory_id=4, goal_id=k + 1, planner='physics',
                              status=StrikeGoal.STATUS_CANCELLED)
            goal.header.frame_id = 'table'
            goal.header.stamp = to_time(100.0 + 0.01 * k)
            n._publish(goal)
        n.destroy_node()
    finally:
        rclpy.try_shutdown()
    assert [len(g.signature) for g in sent] == [32, 32, 32]
    counters = [g.auth_counter for g in sent]
    assert counters == sorted(counters) and len(set(counters)) == 3
    verifier = GoalVerifier(load_key(key_file), max_age_s=0.5)
    assert [verifier.verify(g, 100.03) for g in sent] == [(True, 'ok')] * 3
    ok, why = verifier.verify(sent[1], 100.03)
    assert not ok and why.startswith('replayed')
