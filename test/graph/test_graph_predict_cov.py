"""The predictor node takes each state's position_covariance as the EKF's measurement noise.

Real predictor process over Fast DDS: the same flight published four times (its own
trajectory id each) with a covariance C, with 10 C, with a malformed covariance and with
none (all zeros). Every state from the 10th on gets a prediction; the strike-point
covariance grows with the states' covariance; the malformed one is warned about and
predicted from with the default noise, exactly like the unknown one. And a prediction a
network declines (inputs outside its training range) is published without strike and
warned about with its reason.
"""


import numpy as np
from rclpy.qos import QoSProfile

from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallState, PredictedTrajectory
from pp_physics.params import BallParams, TableParams
from pp_physics.simulate import simulate

FPS = 169.0
STATES = 25
OBSERVATIONS = 10
BASE = 4e-6 * np.eye(3)                 # (2 mm)^2


def flight():
    """(t, p) of a serve's first STATES frames with 1 mm noise."""
    ball = BallParams()
    traj = simulate((3.0, 0.15, 0.30), (-6.5, -0.25, 1.4), (0.0, -60.0, 0.0), ball,
                    TableParams(restitution=0.93), t_max=1.2, dt=0.0005)
    t = 0.002 + np.arange(STATES) / FPS
    p = np.array([traj.state_at(float(x), ball)[0] for x in t])
    return t, p + np.random.default_rng(11).normal(0.0, 0.001, p.shape)


def states(t, p, traj_id, cov):
    out = []
    for tk, pk in zip(t, p):
        msg = BallState(trajectory_id=traj_id)
        msg.header.stamp = to_time(100.0 + float(tk))
        msg.header.frame_id = 'table'
        msg.position.x, msg.position.y, msg.position.z = map(float, pk)
        msg.position_covariance = [float(x) for x in np.asarray(cov).reshape(9)]
        out.append(msg)
    return out


def start_predictor(g, predictor):
    """The predictor node, the probe's subscription and publisher; (publisher, box)."""
    g.start(NodeSpec('predictor', 'pp_predict.predictor_node',
                     parameters={'predictor': predictor, 'observations': OBSERVATIONS}))
    g.subscribe(PredictedTrajectory, 'ball/prediction', qos=QoSProfile(depth=500))
    pub = g.publisher(BallState, 'ball/state', qos=QoSProfile(depth=500))
    g.wait_for(lambda: pub.get_subscription_count() > 0, 'predictor subscribed')
    g.wait_for_publishers('ball/prediction')
    return pub, g.received['ball/prediction']


def warm_up(g, pub, box, flight_states):
    """Throwaway flights (ids from 1000, ``flight_states(id)``) until a prediction comes
    back (:meth:`GraphHarness.warm_up`), then clear what arrived."""
    def publish(k):
        for m in flight_states(1000 + k)[:OBSERVATIONS + 2]:
            pub.publish(m)
    g.warm_up(publish, lambda: any(m.trajectory_id >= 1000 for m in box),
              'warm-up prediction')
    box.clear()


def test_strike_covariance_grows_with_the_states_covariance(tmp_path):
    t, p = flight()
    asymmetric = BASE.copy()
    asymmetric[0, 1] = 1e-6
    cases = {1: BASE, 2: 10.0 * BASE, 3: asymmetric, 4: np.zeros((3, 3))}
    with GraphHarness(tmp_path) as g:
        pub, _ = start_predictor(g, 'physics/ekf')
        box = g.received['ball/prediction']
        warm_up(g, pub, box, lambda warm_id: states(t, p, warm_id, BASE))

        preds = {}
        for traj_id, cov in cases.items():
            for m in states(t, p, traj_id, cov):
                pub.publish(m)
            n = STATES - OBSERVATIONS + 1
            g.wait_for(lambda: sum(m.trajectory_id == traj_id for m in box) >= n,
                       f'{n} predictions of flight {traj_id}')
            preds[traj_id] = [m for m in box if m.trajectory_id == traj_id]
        log = tmp_path / 'predictor.log'
        g.wait_for(lambda: 'position_covariance is not symmetric' in log.read_text(),
                   'the warning about the malformed covariance')
        assert g.stop() == {'predictor': 0}

    for traj_id, got in preds.items():
        # one prediction per state from the 10th on, in order
        assert [m.observations_used for m in got] == list(range(OBSERVATIONS, STATES + 1))
        assert all(m.strike_valid for m in got[5:])

    def plane_sd(msg):
        c = np.array(msg.strike_point_covariance).reshape(3, 3)
        assert c[1, 1] > 0.0 and c[2, 2] > 0.0
        return np.sqrt([c[1, 1], c[2, 2]])

    for k in (-1, -5):                           # 25 and 21 states
        small, large = plane_sd(preds[1][k]), plane_sd(preds[2][k])
        assert np.all(large > 1.3 * small), (small, large)
    # the malformed covariance: the default noise, as for the unknown one (bit for bit)
    for a, b in zip(preds[3], preds[4]):
        assert list(a.strike_point_covariance) == list(b.strike_point_covariance)
        assert (a.strike_point.y, a.strike_point.z) == (b.strike_point.y, b.strike_point.z)
    assert list(preds[1][-1].strike_point_covariance) != list(
        preds[4][-1].strike_point_covariance)
    text = log.read_text()
    assert 'ball state of flight 3: position_covariance is not symmetric' in text
    assert 'default noise used' in text


def test_a_declined_prediction_is_published_without_strike_and_warned_about(tmp_path):
    t, p = flight()
    far = p + np.array([0.0, 3.0, 0.0])          # 3 m to the side: outside the training
    with GraphHarness(tmp_path) as g:
        pub, box = start_predictor(g, 'dual_ann')
        warm_up(g, pub, box, lambda warm_id: states(t, p, warm_id, np.zeros((3, 3))))
        msgs = states(t, far, 7, np.zeros((3, 3)))[:OBSERVATIONS + 4]
        for m in msgs:
            pub.publish(m)
        got = g.wait_for_messages('ball/prediction', 5)
        log = tmp_path / 'predictor.log'
        g.wait_for(lambda: 'no strike for flight 7' in log.read_text(),
                   'the warning about the declined prediction')
        assert g.stop() == {'predictor': 0}
    # one per state from the 10th on (stamped like it), none with a strike
    assert [from_time(m.header.stamp) for m in got] == [
        from_time(m.header.stamp) for m in msgs[OBSERVATIONS - 1:]]
    assert not any(m.strike_valid for m in got)
    line = next(x for x in log.read_text().splitlines() if 'no strike for flight 7' in x)
    assert 'published without: dual_ann: net 1 input' in line and 'training SDs' in line
    assert line.endswith('(1 so far)')
