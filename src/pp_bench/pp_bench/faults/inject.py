"""Signals and faults of a running graph, measured on real processes (`pp bench
reliability` reports these figures).

`signals()`: `pp launch` (or `pp demo`) of a graph with a recorder, sent SIGINT, SIGTERM
or SIGHUP once the recorder writes: {SIGNAL: {"children_left", "seconds", "bag_readable",
"messages", "exit_code", "summary", "traceback"}}, where `children_left` counts the
processes of the run still alive when the launcher has exited (found by a marker in their
environment, `PP_FAULTS_RUN`, which every child inherits), `seconds` is the time from the
signal to the launcher's exit, `bag_readable` says that the bag was closed (metadata.yaml
written, the MCAP summary present) and read whole by the independent `mcap` reader, and
`messages` is the count it read.

`faults()`: {CASE: {"survived", "recovery_s", "lost", ...}} for a camera's detector
killed (SIGKILL; the launcher respawns it), the predictor killed (respawned; no stale
strike goal meanwhile) and the recorder killed (its bag repaired by
`pp_bag.recover`); the cases live in `pp_bench.faults.cases`.

Every run is in a private ROS domain with loopback-only discovery; processes a case
leaves behind are counted, then killed.
"""

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, Optional, Sequence

from pp_bench.faults.runs import (bag_summary, demo_cmd, launch_cmd, marked_processes, Run,
                                  SIGNALS, STOP_BOUND, wait_recording)
from pp_common.jsonio import write_json

#: A small graph for the quick checks: the world alone (truth at 1 kHz, clock) and a
#: relay, messages to record, two nodes.
SMALL_GRAPH = '''
nodes:
  - name: sim
    module: pp_sim.sim_node
    params_files: [sim.yaml]
    parameters: {max_camera_lag: 0.0}
  - {name: relay, module: pp_bringup.relay_node}
'''


def write_small_graph(folder: Path) -> Path:
    """:data:`SMALL_GRAPH` as ``folder/small.yaml``."""
    path = Path(folder) / 'small.yaml'
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(SMALL_GRAPH)
    return path


def signal_case(signame: str, command: str = 'launch', graph: str = 'graphs/demo.yaml',
                work: Optional[Path] = None, ready_topic: str = '/ball/state',
                ready_timeout: float = 90.0, balls: int = 30) -> Dict[str, object]:
    """Start the graph with a recorder, send `signame` once `ready_topic` is recorded,
    and measure the stop (the keys of `signals()`)."""
    work = Path(work or tempfile.mkdtemp(prefix=f'pp-signal-{signame.lower()}-'))
    work.mkdir(parents=True, exist_ok=True)
    bag = work / 'bag'
    cmd = launch_cmd(graph, bag) if command == 'launch' else demo_cmd(bag, balls)
    run = Run(cmd, work)
    try:
        ready = wait_recording(bag, run, ready_topic, ready_timeout)
        children = len(marked_processes(run.token)) - 1
        t0 = time.monotonic()
        os.killpg(run.popen.pid, signal.Signals[signame])
        try:
            rc = run.popen.wait(STOP_BOUND)
        except subprocess.TimeoutExpired:
            rc = None
        seconds = time.monotonic() - t0
        left = marked_processes(run.token)
    finally:
        run.close()
    text = run.text()
    readable, messages, per_topic = bag_summary(bag)
    summary = (re.search(r'stopped in [\d.]+ s', text) if command == 'launch'
               else re.search(r'\d+ balls, \d+ returned', text))
    return {'children_left': len(left), 'seconds': round(seconds, 2),
            'bag_readable': readable, 'messages': messages,
            'topics': per_topic, 'exit_code': rc, 'summary': bool(summary),
            'traceback': 'Traceback (most recent call last)' in text,
            'children': children, 'ready': ready, 'work': str(work)}


def signals(command: str = 'launch', graph: str = 'graphs/demo.yaml',
            names: Sequence[str] = SIGNALS, work: Optional[Path] = None,
            **kwargs) -> Dict[str, Dict[str, object]]:
    """{SIGNAL: figures} of `signal_case` for each signal name (each a new run)."""
    base = Path(work or tempfile.mkdtemp(prefix='pp-signals-'))
    return {name: signal_case(name, command, graph, base / name.lower(), **kwargs)
            for name in names}


def faults(work: Optional[Path] = None, cases: Optional[Sequence[str]] = None,
           **kwargs) -> Dict[str, Dict[str, object]]:
    """{CASE: {"survived", "recovery_s", "lost", ...}} of each fault case
    (`pp_bench.faults.cases.CASES`), each a new run of its graph."""
    from pp_bench.faults.cases import CASES
    base = Path(work or tempfile.mkdtemp(prefix='pp-faults-'))
    return {name: CASES[name](base / name, **kwargs)
            for name in (cases or list(CASES))}


def main(argv=None) -> int:
    """`python -m pp_bench.faults.inject [signals|faults] [--demo] [--json PATH]`."""
    import argparse
    import json
    p = argparse.ArgumentParser(prog='python -m pp_bench.faults.inject',
                                description=__doc__.split('\n\n')[0])
    p.add_argument('what', choices=['signals', 'faults', 'both'], nargs='?', default='both')
    p.add_argument('--demo', action='store_true',
                   help='signals to `pp demo` instead of `pp launch`')
    p.add_argument('--graph', default='graphs/demo.yaml', help='graph of the signal runs')
    p.add_argument('--signal', action='append', choices=SIGNALS, help='only these')
    p.add_argument('--case', action='append', help='only these fault cases')
    p.add_argument('--json', metavar='PATH')
    args = p.parse_args(argv)
    out: Dict[str, object] = {}
    if args.what in ('signals', 'both'):
        out['signals'] = signals('demo' if args.demo else 'launch', args.graph,
                                 args.signal or SIGNALS)
        print(json.dumps(out['signals'], indent=1), flush=True)
    if args.what in ('faults', 'both'):
        out['faults'] = faults(cases=args.case)
        print(json.dumps(out['faults'], indent=1), flush=True)
    if args.json:
        write_json(args.json, out, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
