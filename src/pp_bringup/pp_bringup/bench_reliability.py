"""`pp bench reliability [--quick] [--json PATH]`: bad input, safety and bad command lines,
measured (issue 13).

Sections, each printed as a table and written to the JSON document:

  fuzz     a fuzz run per node (pp_bringup.fuzz_nodes): ``{NODE: {"messages", "crashes",
           "answered_after", ...}}``; 10,000 messages per node (``--quick``: 2,000)
  safety   the planner's safety property on generated inputs (pp_racket.safety_check):
           ``{"goals_checked", "violations", ...}``; 100,000 inputs (``--quick``: 20,000)
  cli      the bad command lines of pp_bringup.cli_cases, each run as ``pp ...``:
           ``{"cases", "tracebacks", "failed"}`` (every case, quick or not)

The sections of the issue not measured here (``faults``, ``signals``, ``load``) are in
the document as ``{"measured": false}``: no figure is made up for them. The command exits
1 when a target is missed (a crash or a node not answering after its fuzz, a safety
violation or crash, a bad command line with a traceback or not ending as it should).
"""

import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Dict, Optional

#: sections of the report this benchmark does not measure (yet)
NOT_MEASURED = ('faults', 'signals', 'load')
#: (fuzz messages per node, safety inputs) of the full and the quick run
SIZES = {False: (10_000, 100_000), True: (2_000, 20_000)}


def _say(msg: str) -> None:
    print(f'  {msg}', file=sys.stderr, flush=True)


def bench_fuzz(n: int, seed: int, log_dir: Path,
               progress: Callable[[str], None] = _say) -> Dict[str, Dict[str, object]]:
    """The fuzz run of every node with ``n`` messages each."""
    from pp_bringup.fuzz_nodes import fuzz_node, NODES
    out = {}
    for k, node in enumerate(NODES):
        progress(f'fuzz {node}: {n} messages')
        out[node] = fuzz_node(node, n, seed=seed + k, log_dir=log_dir)
        r = out[node]
        progress(f'fuzz {node}: {r["crashes"]} crashes, answered after: '
                 f'{r["answered_after"]}, {r["seconds"]} s')
    return out


def bench_safety(n: int, seed: int = 0) -> Dict[str, object]:
    """The planner's safety property on ``n`` generated inputs."""
    from pp_racket.safety_check import run
    res = run(n, seed)
    res['seed'] = seed
    return res


def bench_cli(folder: Path) -> Dict[str, object]:
    """Every bad command line of pp_bringup.cli_cases."""
    from pp_bringup.cli_cases import run_cases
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


def run(quick: bool = False, json_path: Optional[str] = None, seed: int = 0,
        log_dir: Optional[str] = None) -> Dict[str, object]:
    """Every section (see the module doc); prints the tables, writes ``json_path``."""
    n_fuzz, n_safety = SIZES[bool(quick)]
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
    for section in NOT_MEASURED:
        doc[section] = {'measured': False}
    doc['seconds'] = round(time.monotonic() - t0, 1)
    print(f'\nnot measured here: {", ".join(NOT_MEASURED)}; {doc["seconds"]:.0f} s in all')
    if json_path:
        from pp_bringup.bench_predict import write_json
        write_json(json_path, doc)
    return doc


def missed_targets(doc: Dict[str, object]) -> list:
    """The issue's targets a report misses, in words ([] when it meets them all)."""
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
    return out


def cmd_bench_reliability(args) -> int:
    """`pp bench reliability [--quick] [--json PATH]`: exit 1 when a target is missed."""
    doc = run(quick=getattr(args, 'quick', False), json_path=args.json)
    missed = missed_targets(doc)
    for line in missed:
        print(f'target missed: {line}', file=sys.stderr)
    return 1 if missed else 0
