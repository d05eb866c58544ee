"""`pp bench reliability [--quick] [--json PATH]`: bad input, safety and bad command lines,
measured.

Sections, each printed as a table and written to the JSON document:

  fuzz     a fuzz run per node (pp_bench.fuzz.nodes): ``{NODE: {"messages", "crashes",
           "answered_after", ...}}``; 10,000 messages per node (``--quick``: 2,000)
  safety   the planner's safety property on generated inputs (pp_racket.safety_property):
           ``{"goals_checked", "violations", ...}``; 100,000 inputs (``--quick``: 20,000)
  cli      the bad command lines of pp_bench.bad_command_lines, each run as ``pp ...``:
           ``{"cases", "tracebacks", "failed"}`` (every case, quick or not)

  load     the demo graph with the three cameras at 200 fps, in-camera detection, recorded
           (pp_bench.load_run): ``{"minutes", "topics": {TOPIC: {"published",
           "received", "recorded", ...}}, "lost_reliable", "rss_growth_mb", "latency_ms",
           ...}``; 10 simulated minutes (``--quick``: a quarter of a minute), ``--minutes M``

  signals  SIGINT, SIGTERM and SIGHUP to ``pp launch`` of the demo graph with a recorder
           (pp_bench.faults.inject.signals): ``{SIGNAL: {"children_left", "seconds",
           "bag_readable", ...}}``; ``signals_demo`` the same for ``pp demo`` (``--quick``:
           ``pp launch`` of a two-node graph, no ``signals_demo``)
  faults   a camera's detector, the predictor and the recorder killed in a running graph
           (pp_bench.faults.inject.faults): ``{CASE: {"survived", "recovery_s", "lost",
           ...}}`` (``--quick``: the recorder only) The command exits
1 when a target is missed (a crash or a node not answering after its fuzz, a safety
violation or crash, a bad command line with a traceback or not ending as it should).
"""

import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Dict, Optional

from pp_common import seeds
from pp_bench.load_run import format_load

#: (fuzz messages per node, safety inputs, simulated minutes of the load run) of the full
#: and the quick run
SIZES = {False: (10_000, 100_000, 10.0), True: (2_000, 20_000, 0.25)}
#: the load run's camera rate [frames/s]
LOAD_FPS = 200.0
#: a respawned detector back to tracking within this [s] (the target)
DETECTOR_RECOVERY_S = 2.0


def _say(msg: str) -> None:
    print(f'  {msg}', file=sys.stderr, flush=True)


def bench_fuzz(n: int, seed: int, log_dir: Path,
               progress: Callable[[str], None] = _say) -> Dict[str, Dict[str, object]]:
    """The fuzz run of every node with ``n`` messages each."""
    from pp_bench.fuzz.nodes import fuzz_node, NODES
    out = {}
    for k, node in enumerate(NODES):
        progress(f'fuzz {node}: {n} messages')
        out[node] = fuzz_node(node, n, seed=seed + k, log_dir=log_dir)
        r = out[node]
        progress(f'fuzz {node}: {r["crashes"]} crashes, answered after: '
                 f'{r["answered_after"]}, {r["seconds"]} s')
    return out


def bench_safety(n: int, seed: int = seeds.RELIABILITY_BENCH) -> Dict[str, object]:
    """The planner's safety property on ``n`` generated inputs."""
    from pp_racket.safety_property import run
    res = run(n, seed)
    res['seed'] = seed
    return res


def bench_cli(folder: Path) -> Dict[str, object]:
    """Every bad command line of pp_bench.bad_command_lines."""
    from pp_bench.bad_command_lines import run_cases
    res = run_cases(folder)
    return {'cases': res['cases'], 'tracebacks': res['tracebacks'], 'failed': res['failed'],
            'seconds': round(sum(r['seconds'] for r in res['results']), 1)}


def format_fuzz(fuzz: Dict[str, Dict[str, object]]) -> str:
    """The fuzz section as a table."""
    rows = [f'{"node":<10} {"messages":>8} {"sent":>6} {"received":>8} {"crashes":>7} '
            f'{"answered after":>14} {"s":>6}']
    for node, r in fuzz.items():
        received = '-' if r.get('received') is None else str(r['received'])
        rows.append(f'{node:<10} {r["messages"]:>8} {r.get("sent", 0):>6} {received:>8} '
                    f'{r["crashes"]:>7} {"yes" if r["answered_after"] else "NO":>14} '
                    f'{r["seconds"]:>6}')
    return ('Fuzz per node (messages: fuzzed; sent: with the warm-up, pings and good input; '
            'received: what the node counted)\n' + '\n'.join(rows))


def format_safety(s: Dict[str, object]) -> str:
    """The safety section as a table."""
    return ('Planner safety property (generated inputs)\n'
            f'{"inputs":>8} {"goals checked":>13} {"accepted":>8} {"violations":>10} '
            f'{"crashes":>7} {"s":>6}\n'
            f'{s["inputs"]:>8} {s["goals_checked"]:>13} {s["accepted"]:>8} '
            f'{s["violations"]:>10} {s["crashes"]:>7} {s["seconds"]:>6}')


def format_cli(c: Dict[str, object]) -> str:
    """The cli section as a table."""
    failed = ', '.join(c['failed']) or '-'
    return ('Bad command lines\n'
            f'{"cases":>6} {"tracebacks":>10} {"not as expected":>15} {"s":>6}\n'
            f'{c["cases"]:>6} {c["tracebacks"]:>10} {len(c["failed"]):>15} '
            f'{c["seconds"]:>6}\n'
            f'not as expected: {failed}')


def format_signals(launch: Dict[str, Dict], demo: Optional[Dict[str, Dict]] = None) -> str:
    """One row per command and signal."""
    lines = ['| command | signal | children left | seconds | bag readable | messages | '
             'summary | traceback |', '|---|---|---|---|---|---|---|---|']
    for command, rows in (('pp launch', launch), ('pp demo', demo or {})):
        for name, r in rows.items():
            lines.append(f'| {command} | {name} | {r["children_left"]} | {r["seconds"]:.1f} | '
                         f'{"yes" if r["bag_readable"] else "no"} | {r["messages"]} | '
                         f'{"yes" if r["summary"] else "no"} | '
                         f'{"yes" if r["traceback"] else "no"} |')
    return '\n'.join(lines)


def format_faults(faults: Dict[str, Dict]) -> str:
    """One row per fault case."""
    lines = ['| case | survived | recovery [s] | lost |', '|---|---|---|---|']
    for name, r in faults.items():
        rec = r.get('recovery_s')
        lines.append(f'| {name} | {"yes" if r["survived"] else "no"} | '
                     f'{"-" if rec is None else f"{rec:.2f}"} | {r.get("lost")} |')
    return '\n'.join(lines)


def run(quick: bool = False, json_path: Optional[str] = None, seed: int = seeds.RELIABILITY_BENCH,
        log_dir: Optional[str] = None, minutes: Optional[float] = None) -> Dict[str, object]:
    """Every section (see the module doc); prints the tables, writes ``json_path``."""
    n_fuzz, n_safety, n_minutes = SIZES[bool(quick)]
    if minutes is not None:
        n_minutes = float(minutes)
    t0 = time.monotonic()
    doc: Dict[str, object] = {'quick': bool(quick)}
    with tempfile.TemporaryDirectory(prefix='pp_reliability_') as tmp:
        logs = Path(log_dir) if log_dir else Path(tmp) / 'logs'
        doc['fuzz'] = bench_fuzz(n_fuzz, seed, logs)
        print(format_fuzz(doc['fuzz']))
        print()
        _say(f'safety: {n_safety} generated inputs')
        doc['safety'] = bench_safety(n_safety, seed)
        print(format_safety(doc['safety']))
        print()
        _say('cli: every bad command line')
        doc['cli'] = bench_cli(Path(tmp) / 'cli')
        print(format_cli(doc['cli']))
        print()
        from pp_bench.faults import inject as fc
        work = Path(log_dir) if log_dir else Path(tmp)
        if quick:
            _say('signals: pp launch of a two-node graph with a recorder')
            doc['signals'] = fc.signals(graph=str(fc.write_small_graph(work)),
                                        work=work / 'signals', ready_topic='/ball/truth',
                                        ready_timeout=60.0)
        else:
            _say('signals: pp launch and pp demo of the demo graph with a recorder')
            doc['signals'] = fc.signals(work=work / 'signals')
            doc['signals_demo'] = fc.signals('demo', work=work / 'signals_demo')
        print(format_signals(doc['signals'], doc.get('signals_demo')))
        print()
        _say('faults: nodes killed in a running graph')
        doc['faults'] = fc.faults(work / 'faults', ['recorder_killed'] if quick else None)
        print(format_faults(doc['faults']))
        print()
        if json_path:       # what is measured so far, should the long load run be cut short
            from pp_common.jsonio import write_json
            write_json(json_path, doc)
        _say(f'load: {n_minutes:g} simulated minutes at {LOAD_FPS:.0f} frames/s')
        from pp_bench.load_run import run_load
        doc['load'] = run_load(n_minutes, LOAD_FPS, Path(log_dir) / 'load' if log_dir
                               else None, say=_say)
        print(format_load(doc['load']))
    doc['seconds'] = round(time.monotonic() - t0, 1)
    print(f'\n{doc["seconds"]:.0f} s in all')
    if json_path:
        from pp_common.jsonio import write_json
        write_json(json_path, doc)
    return doc


def missed_targets(doc: Dict[str, object]) -> list:
    """The targets a report misses, in words ([] when it meets them all)."""
    out = []
    for node, r in doc.get('fuzz', {}).items():
        if r['crashes'] or not r['answered_after']:
            out.append(f'fuzz {node}: {r["crashes"]} crashes, answered after: '
                       f'{r["answered_after"]}')
    s = doc.get('safety', {})
    if s.get('violations') or s.get('crashes'):
        out.append(f'safety: {s.get("violations")} violations, {s.get("crashes")} crashes')
    c = doc.get('cli', {})
    if c.get('tracebacks') or c.get('failed'):
        out.append(f'cli: {c.get("tracebacks")} tracebacks, not as expected: {c.get("failed")}')
    load = doc.get('load', {})
    if load.get('lost_reliable'):
        out.append(f'load: {load["lost_reliable"]} messages lost on reliable topics')
    for key in ('signals', 'signals_demo'):
        for name, r in doc.get(key, {}).items():
            if r['children_left'] or not r['bag_readable']:
                out.append(f'{key} {name}: {r["children_left"]} children left, bag '
                           f'readable: {r["bag_readable"]}')
    for name, r in doc.get('faults', {}).items():
        if not r['survived']:
            out.append(f'faults {name}: not survived')
    det = doc.get('faults', {}).get('detector_killed')
    if det and (det.get('recovery_s') is None or det['recovery_s'] > DETECTOR_RECOVERY_S):
        out.append(f'faults detector_killed: back to tracking in {det.get("recovery_s")} s '
                   f'(target {DETECTOR_RECOVERY_S:g} s)')
    return out


def cmd_bench_reliability(args) -> int:
    """`pp bench reliability [--quick] [--json PATH]`: exit 1 when a target is missed."""
    doc = run(quick=getattr(args, 'quick', False), json_path=args.json,
              minutes=getattr(args, 'minutes', None))
    missed = missed_targets(doc)
    for line in missed:
        print(f'target missed: {line}', file=sys.stderr)
    return 1 if missed else 0
