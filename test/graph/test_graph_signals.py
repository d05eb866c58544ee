"""Signals and faults of a running `pp launch` graph, in real processes
(pp_bench.faults.inject): SIGINT, SIGTERM and SIGHUP stop every node within the bound,
leave no process of the run behind and close the bag (read whole by the `mcap` reader);
a launcher killed with SIGKILL leaves no orphan either; a camera's detector killed with
SIGKILL: fusion goes on with the other cameras, the launcher respawns the detector and
its camera is tracked again; a killed recorder's bag is repaired."""

import os
import re
import signal
import textwrap
import time

import pytest

from pp_bench.faults.cases import detector_killed, VICTIM
from pp_bench.faults.inject import signal_case, write_small_graph
from pp_bench.faults.runs import (bag_summary, launch_cmd, marked_processes, Run, STOP_BOUND,
                                  wait_recording)


def small_graph(tmp_path):
    return write_small_graph(tmp_path)


@pytest.mark.parametrize('signame', ['SIGINT', 'SIGTERM', 'SIGHUP'])
def test_a_signal_stops_every_node_and_closes_the_bag(tmp_path, signame):
    r = signal_case(signame, 'launch', str(small_graph(tmp_path)), tmp_path / 'run',
                    ready_topic='/ball/truth', ready_timeout=60.0)
    text = (tmp_path / 'run' / 'out.txt').read_text()
    assert r['ready'] and r['children'] == 3, text       # sim, relay, recorder
    assert r['children_left'] == 0, text
    assert r['exit_code'] == 0 and r['seconds'] < STOP_BOUND, text
    assert f'stopping ({signame})' in text and 'clean' in text
    for node in ('sim', 'relay', 'recorder'):
        assert re.search(rf'{node}: exit code 0 \(on SIGINT\)', text), text
    assert r['summary'] and not r['traceback'], text
    assert r['bag_readable'] and r['topics'].get('/ball/truth', 0) > 0, r
    # the recorder's own count agrees with what the independent reader read
    log = (tmp_path / 'run' / 'logs' / 'recorder.log').read_text()
    written = int(re.search(r'bag closed: .* \((\d+) topics, (\d+) messages\)', log).group(2))
    assert written == r['messages']


def test_a_killed_launcher_leaves_no_orphan(tmp_path):
    """SIGKILL cannot be handled by the launcher: the kernel sends each node SIGTERM
    when its parent dies (PR_SET_PDEATHSIG, pp_common.ros_node.run_node); the recorder closes
    its bag on it."""
    bag = tmp_path / 'bag'
    run = Run(launch_cmd(str(small_graph(tmp_path)), bag), tmp_path)
    try:
        assert wait_recording(bag, run, '/ball/truth', 60.0), run.text()
        assert len(marked_processes(run.token)) == 4
        os.killpg(run.popen.pid, signal.SIGKILL)
        assert run.popen.wait(10) == -signal.SIGKILL
        deadline = time.monotonic() + STOP_BOUND
        while marked_processes(run.token) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert marked_processes(run.token) == []
    finally:
        run.close()
    readable, n, topics = bag_summary(bag)
    log = (tmp_path / 'logs' / 'recorder.log').read_text()
    assert readable, log
    assert topics.get('/ball/truth', 0) > 0


def test_a_killed_recorder_leaves_the_graph_running_and_a_bag_to_repair(tmp_path):
    from pp_bag.recover import recover
    bag = tmp_path / 'bag'
    run = Run(launch_cmd(str(small_graph(tmp_path)), bag), tmp_path)
    try:
        assert wait_recording(bag, run, '/ball/truth', 60.0), run.text()
        os.kill(run.pid_of('recorder'), signal.SIGKILL)
        assert run.wait_output(r'recorder: crashed with exit code -9; no respawn; not '
                               r'required, the graph goes on', 20.0), run.text()
        assert run.popen.poll() is None and len(marked_processes(run.token)) == 3
        os.killpg(run.popen.pid, signal.SIGTERM)
        assert run.popen.wait(STOP_BOUND) == 0, run.text()
    finally:
        assert run.close() == 0
    counts = recover(bag)
    readable, n, topics = bag_summary(bag)
    assert readable and topics == {t: k for t, k in counts.items() if k}
    assert counts['/ball/truth'] > 0


#: three cameras, the victim (the auxiliary camera) on the image path with its own
#: detector node (respawned), the two main ones detecting in the camera process; the
#: world at a fixed rate, not held back by the camera that lost its detector
DETECTOR_GRAPH = '''
    rig: rigs/paper000.yaml
    nodes:
      - name: sim
        module: pp_sim.sim_node
        params_files: [sim.yaml]
        parameters: {max_camera_lag: 0.0, rate: 0.15}
      - name: {victim}
        module: pp_sim.camera_node
        params_files: [sim_cameras.yaml]
        parameters: {camera: {victim}, seed: 1, output: images,
                     image_encoding: bayer_rggb8}
      - name: {victim}_detector
        module: pp_vision.detector_node
        params_files: [sim_cameras.yaml]
        parameters: {image_topic: {victim}/image_raw, image_reliable: true}
        respawn: true
        respawn_delay: 0.0
        standby: true
      - name: cam_left
        module: pp_sim.camera_node
        params_files: [sim_cameras.yaml]
        parameters: {camera: cam_left, seed: 2}
      - name: cam_right
        module: pp_sim.camera_node
        params_files: [sim_cameras.yaml]
        parameters: {camera: cam_right, seed: 3}
      - name: fusion
        module: pp_vision.fusion_node
        params_files: [vision.yaml]
    '''


def test_a_killed_detector_is_respawned_and_fusion_goes_on(tmp_path):
    graph = tmp_path / 'graph.yaml'
    graph.write_text(textwrap.dedent(DETECTOR_GRAPH).replace('{victim}', VICTIM))
    r = detector_killed(tmp_path / 'run', ready_timeout=90.0, recover_timeout=60.0, sets=(),
                        graph=graph)
    text = (tmp_path / 'run' / 'out.txt').read_text()
    assert r['ready'], text
    assert re.search(rf'{VICTIM}_detector: crashed with exit code -9; respawning', text)
    assert re.search(rf'{VICTIM}_detector: restarted \(respawn 1 of 3, warm standby', text)
    assert r['warm_standby'], r
    # fusion went on with the other two cameras while the detector was down
    assert r['states_while_down'] > 0 and VICTIM not in r['cameras_while_down'], r
    # the respawned detector found the ball again; the parts of the time in order
    assert r['graph_running'], text
    assert r['recovered'], (r['parts_s'], r['timeline_s'], text[-3000:])
    assert r['survived'] and r['recovery_s'] is not None, r
    parts = r['parts_s']
    assert parts['launcher_respawn'] < parts['node_up'] < parts['first_found_fused']
    assert parts['process_start'] < parts['node_up']
    # back to tracking: the earlier of fusion's first found ball from it and (the probe's
    # frames) its first detection if it found the ball in the first frame with the ball in
    # view, else its first found ball
    assert parts['first_in_view_probe'] is not None, r
    assert r['recovery_s'] in (parts['first_found_fused'], parts['first_detection_probe'],
                               parts['first_found_probe']), r
    assert parts['node_up'] <= r['recovery_s'] <= parts['first_found_fused'], r
    assert r['children_left'] == 0
