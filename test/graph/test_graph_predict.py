"""The predictor node in its own process: predictions from ball states, its hit in the hit
volume by the default policy and by the plane policy set at run time, run-time switching."""


import numpy as np
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.parameter_client import AsyncParameterClient

from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness, position_states
from pp_msgs.msg import BallState, PredictedTrajectory
from pp_physics.hit import HitBox
from pp_common.stamps import from_time
from pp_sim.dataset import GeneratorConfig, generate
from pp_sim.flight_samples import load_meta
from pp_common.trajectory_io import read_trajectories


def states(traj, traj_id):
    return position_states(traj_id, 100.0 + traj.t, traj.p)


def set_param(g, client, name, value):
    fut = client.set_parameters([Parameter(name, value=value)])
    g.wait_for(fut.done, f'set {name}')
    return fut.result().results[0]


def test_predictor_node_predicts_and_switches(tmp_path):
    path = tmp_path / 'flights.csv'
    generate(GeneratorConfig(n=8, seed=2101), path)
    # two flights that bounce well in front of the strike plane and then cross it
    meta = load_meta(path)['trajectories']
    keep = [i for i, m in enumerate(meta)
            if m['strike'] is not None and m['bounces'][0]['point'][0] > 0.6][:2]
    flights = [read_trajectories(path)[i] for i in keep]
    truth = [meta[i] for i in keep]
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('predictor', 'pp_predict.predictor_node',
                         parameters={'predictor': 'physics/ekf', 'observations': 10}))
        g.subscribe(PredictedTrajectory, 'ball/prediction', qos=QoSProfile(depth=500))
        pub = g.publisher(BallState, 'ball/state', qos=QoSProfile(depth=500))  # bursts
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'predictor subscribed')
        client = AsyncParameterClient(g.node, 'predictor')
        g.wait_for(lambda: client.services_are_ready(), 'parameter services')
        g.wait_for_publishers('ball/prediction')
        # warm up with throwaway flights until a prediction comes back, so nothing of the
        # real ones is published too early

        def publish(k):
            for m in list(states(flights[1], 1000 + k))[:12]:
                pub.publish(m)
        g.warm_up(publish, lambda: any(p.trajectory_id >= 1000
                                       for p in g.received['ball/prediction']),
                  'warm-up prediction')
        g.received['ball/prediction'].clear()

        msgs = list(states(flights[0], 0))
        for m in msgs[:30]:
            pub.publish(m)
        preds = g.wait_for_messages('ball/prediction', 21)     # from the 10th state on
        assert [p.observations_used for p in preds[:21]] == list(range(10, 31))
        first, last = preds[0], preds[20]
        assert first.predictor == 'physics/ekf'
        assert from_time(first.header.stamp) == from_time(msgs[9].header.stamp)
        assert last.bounce_valid and last.strike_valid
        # the default hit: rising through 0.2 m in the hit volume, said in the message
        assert last.hit_policy == 'rising' and last.hit_height == 0.2
        assert list(last.hit_box) == HitBox().as_list()
        assert last.hit_probability_valid and last.hit_probability == 1.0
        hit = np.array([last.strike_point.x, last.strike_point.y, last.strike_point.z])
        assert HitBox().contains(hit) and abs(hit[2] - 0.2) < 1e-6
        # the plane policy set over DDS: paper 000's crossing of x = 0.4 m
        assert set_param(g, client, 'hit_policy', 'plane').successful
        bad = set_param(g, client, 'hit_policy', 'lob')
        assert not bad.successful and "'rising'" in bad.reason
        g.received['ball/prediction'].clear()
        for m in list(states(flights[0], 2))[:30]:
            pub.publish(m)
        preds = g.wait_for_messages('ball/prediction', 21)
        last = preds[20]
        assert last.hit_policy == 'plane' and last.strike_valid and not any(last.hit_box)
        strike = truth[0]['strike']
        err = np.hypot(last.strike_point.y - strike['point'][1],
                       last.strike_point.z - strike['point'][2])
        assert err < 0.1 and abs(last.strike_point.x - 0.4) < 1e-6

        bad = set_param(g, client, 'predictor', 'no/such_predictor')
        assert not bad.successful and 'physics/paper000' in bad.reason
        ok = set_param(g, client, 'predictor', 'dual_ann')
        assert ok.successful
        msgs = list(states(flights[1], 1))
        g.received['ball/prediction'].clear()
        for m in msgs[:12]:
            pub.publish(m)
        preds = g.wait_for_messages('ball/prediction', 3)
        assert {p.predictor for p in preds} == {'dual_ann'}
        assert all(p.trajectory_id == 1 for p in preds)
        bad_state = BallState(trajectory_id=1)
        bad_state.position.x = float('nan')
        pub.publish(bad_state)                      # rejected, node keeps running
        pub.publish(msgs[12])
        g.wait_for_messages('ball/prediction', 4)
        assert g.stop() == {'predictor': 0}
