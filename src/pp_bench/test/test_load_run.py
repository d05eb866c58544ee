"""The arithmetic of the load run (pp_bench.load_run): the rig at another frame rate,
what the nodes' logs say they published, latencies from the world clock."""

import numpy as np
import pytest
import yaml

from pp_bench.load_run import largest_latencies, latencies_ms, published_counts, rig_at
from pp_vision.rig import load_rig


def test_rig_at_a_frame_rate(tmp_path):
    rig = load_rig(str(rig_at(200.0, tmp_path)))
    assert rig.names == ['cam_right', 'cam_left', 'cam_aux']
    assert all(rig[n].fps == 200.0 for n in rig.names)
    doc = yaml.safe_load(next(tmp_path.glob('*.yaml')).read_text())
    assert doc['name'] == 'paper000'


def test_published_counts_from_the_last_reports(tmp_path):
    (tmp_path / 'cam_left.log').write_text(
        '[INFO] [1.0] [cam_left]: 100 frames, ball visible in 3, detected in 3\n'
        '[INFO] [2.0] [cam_left]: 250 frames, ball visible in 9, detected in 9\n')
    (tmp_path / 'cam_right.log').write_text(
        '[INFO] [2.0] [cam_right]: 240 frames, ball visible in 9, detected in 9\n')
    (tmp_path / 'fusion.log').write_text(
        "[fusion]: received 9 detections, instants {'groups': 4, 'fused': 3}\n"
        "[fusion]: received 20 detections, instants {'groups': 9, 'fused': 7}\n")
    assert published_counts(tmp_path) == {'/ball/detections': 490, '/ball/state': 7}


def test_latency_from_the_clock_tick_at_the_stamp():
    clock_sim = [0.0, 0.001, 0.002, 0.003]
    clock_wall = [10.0, 10.01, 10.02, 10.03]         # the world at 0.1 x real time
    stamps = [(0.001, 10.05), (0.0025, 10.04), (0.009, 10.2)]
    lat = latencies_ms(clock_sim, clock_wall, stamps)
    assert lat == pytest.approx([40.0, 10.0])         # the last: after the last tick
    assert latencies_ms([], [], stamps).size == 0
    assert isinstance(lat, np.ndarray)


def test_the_largest_latencies_with_their_stamps():
    clock_sim = [0.0, 0.001, 0.002, 0.003]
    clock_wall = [10.0, 10.01, 10.02, 10.03]
    stamps = [(0.001, 10.05), (0.0025, 10.04), (0.009, 10.2), (0.0, 10.5)]
    assert largest_latencies(clock_sim, clock_wall, stamps, n=2) == [
        {'stamp': 0.0, 'ms': 500.0}, {'stamp': 0.001, 'ms': 40.0}]
    assert largest_latencies([], [], stamps) == []
