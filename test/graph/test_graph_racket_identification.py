"""The planner node identifies the racket it plays with: against a worn simulated racket
(sim `racket` worn), its published estimate moves from the nominal racket toward the worn
one within 30 returns; the reset service takes it back; the estimate is saved to
`identification.file` at shutdown."""

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile
from std_srvs.srv import Trigger

from pp_bringup.graph_harness import GraphHarness
from pp_bringup.processes import NodeSpec
from pp_common.config import config_path
from pp_msgs.msg import RefereeResult
from pp_physics.params import RACKET_PRESETS, RacketParams
from pp_racket.identification import STATUS_NAME
from pp_racket.racket_model import RacketModelEstimator

RACKET_YAML = str(config_path('racket.yaml'))
N_BALLS = 30
NOMINAL, WORN = RacketParams(), RACKET_PRESETS['worn']


def latest(g):
    """The newest identification status's values (numbers where they are), or {}."""
    for msg in reversed(g.received.get('diagnostics', [])):
        for status in msg.status:
            if status.name == STATUS_NAME:
                out = {}
                for kv in status.values:
                    try:
                        out[kv.key] = float(kv.value)
                    except ValueError:
                        out[kv.key] = kv.value
                return out
    return {}


def toward_worn(v):
    """The estimate has moved at least a third of the way from nominal to worn in both
    k_e and k_v."""
    if not v or v.get('strikes_used', 0) < 3:
        return False
    return (v['k_e'] < NOMINAL.k_e - (NOMINAL.k_e - WORN.k_e) / 3
            and v['k_v'] > NOMINAL.k_v + (WORN.k_v - NOMINAL.k_v) / 3)


def test_the_estimate_moves_toward_a_worn_racket_within_30_returns(tmp_path):
    saved = tmp_path / 'racket.json'
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('sim', 'pp_sim.sim_node', parameters={
            'seed': 4, 'n_balls': N_BALLS, 'rate': 1.0, 'truth_rate': 200.0,
            'first_serve': 3.0, 'pause': 0.3, 'racket': 'worn'}))
        # the predictor and the identification work on the true states (200 Hz) instead
        # of fused ones (the demo runs the whole graph: docs/RACKET.md)
        g.start(NodeSpec('predictor', 'pp_predict.predictor_node',
                         parameters={'state_topic': 'ball/truth'}))
        g.start(NodeSpec('planner', 'pp_racket.planner_node', params_files=[RACKET_YAML],
                         parameters={'identification.state_topic': 'ball/truth',
                                     'identification.file': str(saved)}))
        g.subscribe(RefereeResult, 'referee/result', qos=QoSProfile(depth=100))
        g.subscribe(DiagnosticArray, 'diagnostics', qos=QoSProfile(depth=500))
        # the first strike used: then the reset service takes the estimate back
        g.wait_for(lambda: latest(g).get('strikes_used', 0) >= 1, 'a strike used', 90.0)
        client = g.node.create_client(Trigger, '/planner/reset_racket_model')
        g.wait_for(client.service_is_ready, 'the reset service', 20.0)
        fut = client.call_async(Trigger.Request())
        g.wait_for(fut.done, 'the reset', 20.0)
        assert fut.result().success, fut.result().message
        g.wait_for(lambda: latest(g).get('strikes_used', -1) == 0.0
                   or latest(g).get('k_e') == NOMINAL.k_e, 'the reset estimate', 20.0)
        n_reset = len(g.received.get('referee/result', []))
        g.wait_for(lambda: toward_worn(latest(g))
                   or len(g.received.get('referee/result', [])) >= N_BALLS,
                   'the estimate to move toward the worn racket', 150.0)
        final = latest(g)
        results = list(g.received.get('referee/result', []))
        codes = g.stop()
    assert codes == {'sim': 0, 'predictor': 0, 'planner': 0}
    returned = sum(r.outcome == RefereeResult.OUTCOME_RETURNED for r in results)
    assert toward_worn(final), (final, len(results), returned)
    assert len(results) <= N_BALLS and final['strikes_used'] <= len(results) - n_reset + 1
    # the shutdown saved what was published last (or a later strike's estimate)
    est = RacketModelEstimator()
    est.load(saved)
    assert est.used >= final['strikes_used']
    assert est.racket().k_e < NOMINAL.k_e - (NOMINAL.k_e - WORN.k_e) / 3
