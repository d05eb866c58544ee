"""Triangulation accuracy of the paper000 rig over the flight volume, against truth.

Random ball centres over the flight volume (x -0.2..2.9 m, |y| <= 0.8 m, z 0.02..0.5 m,
table frame) are projected into every camera that sees them, Gaussian pixel noise is added,
and each configuration triangulates them with :class:`pp_vision.triangulation.Triangulator`:

* ``main pair, midpoint``: paper 000's two main cameras and its midpoint (Eqs. 1-12);
* ``main pair, lsq``: the same two cameras, maximum-likelihood point;
* ``paper 000 rule``: paper 000's selection (main pair for x >= 0.7 m, nearer the robot the
  main camera on the ball's side with the auxiliary camera), midpoint of the chosen pair;
* ``3 cameras, lsq``: every camera that sees the ball, maximum-likelihood point.

Errors [mm] are binned by x along the table (near: x < 0.7 m, the auxiliary camera's zone;
mid; far: x > 2.2 m, the opponent's end), with the mean distance to the main cameras.
Only pixel noise is modelled: calibration errors, detection bias and motion blur are not.

Run: ``python -m pp_bench.triangulation [--n 20000] [--noise 0.3] [--json]``.
"""

import argparse
import math
import sys
import time
from typing import Any, Dict, List, Optional

import numpy as np

from pp_common import seeds
from pp_common.config import config_path
from pp_vision.rig import load_rig, Rig
from pp_vision.triangulation import TriangulationConfig, Triangulator
from pp_common.jsonio import dumps

#: Flight volume sampled [m], table frame: (low, high) per axis.
VOLUME = ((-0.2, 2.9), (-0.8, 0.8), (0.02, 0.5))
#: Bins along x [m]: name, low (inclusive), high (exclusive).
BINS = (('near (x < 0.7)', -math.inf, 0.7), ('mid (0.7-2.2)', 0.7, 2.2),
        ('far (x > 2.2)', 2.2, math.inf), ('all', -math.inf, math.inf))
FAR_BIN = 'far (x > 2.2)'
#: Configurations: name, cameras ('main' or 'all'), triangulation method.
CONFIGS = (('main pair, midpoint', 'main', 'midpoint'),
           ('main pair, lsq', 'main', 'lsq'),
           ('paper 000 rule', 'all', 'paper000'),
           ('3 cameras, lsq', 'all', 'lsq'))
TARGET_CONFIG = '3 cameras, lsq'
#: Targets for the 3-camera rig at 0.3 px [mm]: overall mean, far-end p95.
TARGET_MEAN_MM = 5.0
TARGET_FAR_MM = 15.0


def _stats(err_mm: np.ndarray) -> Dict[str, float]:
    """Mean, p95, max and RMS of errors [mm]."""
    if err_mm.size == 0:
        return {'mean_mm': math.nan, 'p95_mm': math.nan, 'max_mm': math.nan,
                'rms_mm': math.nan}
    return {'mean_mm': float(np.mean(err_mm)), 'p95_mm': float(np.percentile(err_mm, 95)),
            'max_mm': float(np.max(err_mm)), 'rms_mm': float(np.sqrt(np.mean(err_mm ** 2)))}


def bench_triangulation(n_points: int = 20000, pixel_noise: float = 0.3,
                        seed: int = seeds.TRIANGULATION_BENCH,
                        rig: Optional[Rig] = None) -> Dict[str, Any]:
    """Triangulation error against truth per configuration and x bin.

    ``rig`` defaults to ``config/rigs/paper000.yaml``. Returns a dict with ``rows`` (one per
    configuration and bin: ``config``, ``bin``, ``n``, ``failed``, ``mean_mm``, ``p95_mm``,
    ``max_mm``, ``rms_mm``, ``predicted_rms_mm`` (from the fused covariances), ``cameras``
    (mean number used), ``distance_m`` (mean distance to the main cameras)), ``far_end``
    (configuration -> the far bin's figures), ``targets`` and ``target_met``.
    """
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 1:
        raise ValueError(f'n_points: must be a positive integer, got {n_points!r}')
    if not (isinstance(pixel_noise, (int, float)) and math.isfinite(pixel_noise)
            and pixel_noise >= 0.0):
        raise ValueError(f'pixel_noise: must be a number >= 0, got {pixel_noise!r}')
    if rig is None:
        rig = load_rig(config_path('rigs/paper000.yaml'))
    rng = np.random.default_rng(seed)
    lo, hi = np.array(VOLUME).T
    truth = rng.uniform(lo, hi, (n_points, 3))
    pixels = {}
    for name, cam in rig.cameras.items():
        uv = cam.project(truth) + rng.normal(0.0, pixel_noise, (n_points, 2))
        uv[~cam.in_view(truth)] = np.nan
        pixels[name] = uv
    dist = np.mean([np.linalg.norm(truth - rig[n].center, axis=1) for n in rig.main], axis=0)
    x = truth[:, 0]
    sigma = pixel_noise if pixel_noise > 0.0 else 0.3
    rows: List[Dict[str, Any]] = []
    t0 = time.perf_counter()
    for config_name, which, method in CONFIGS:
        names = list(rig.main) if which == 'main' else rig.names
        tri = Triangulator(rig, TriangulationConfig(method=method, pixel_sigma=sigma))
        fused = tri.triangulate_batch({n: pixels[n] for n in names})
        ok = np.array([f is not None for f in fused])
        err = np.full(n_points, np.nan)
        var = np.full(n_points, np.nan)
        ncam = np.zeros(n_points)
        for i, f in enumerate(fused):
            if f is not None:
                err[i] = 1000.0 * np.linalg.norm(f.position - truth[i])
                var[i] = 1e6 * np.trace(f.covariance)
                ncam[i] = len(f.cameras)
        for bin_name, b_lo, b_hi in BINS:
            sel = (x >= b_lo) & (x < b_hi)
            good = sel & ok
            row = {'config': config_name, 'bin': bin_name, 'n': int(np.sum(sel)),
                   'failed': int(np.sum(sel & ~ok))}
            row.update(_stats(err[good]))
            row['predicted_rms_mm'] = float(np.sqrt(np.mean(var[good]))) if np.any(good) \
                else math.nan
            row['cameras'] = float(np.mean(ncam[good])) if np.any(good) else math.nan
            row['distance_m'] = float(np.mean(dist[sel])) if np.any(sel) else math.nan
            rows.append(row)
    elapsed = time.perf_counter() - t0
    far_end = {r['config']: {k: r[k] for k in ('n', 'mean_mm', 'p95_mm', 'max_mm')}
               for r in rows if r['bin'] == FAR_BIN}
    overall = next(r for r in rows if r['config'] == TARGET_CONFIG and r['bin'] == 'all')
    far = far_end[TARGET_CONFIG]
    return {
        'rig': rig.name, 'n_points': n_points, 'pixel_noise': float(pixel_noise),
        'seed': seed, 'volume': VOLUME, 'seconds': elapsed,
        'rows': rows, 'far_end': far_end,
        'targets': {'config': TARGET_CONFIG, 'mean_mm': TARGET_MEAN_MM,
                    'far_p95_mm': TARGET_FAR_MM},
        'target_met': bool(overall['mean_mm'] <= TARGET_MEAN_MM
                           and far['p95_mm'] <= TARGET_FAR_MM),
    }


def format_triangulation_table(result: Dict[str, Any]) -> str:
    """The result of :func:`bench_triangulation` as a markdown table with a summary line."""
    lines = [
        f"Triangulation error, rig {result['rig']}, {result['n_points']} points, "
        f"{result['pixel_noise']:g} px noise, seed {result['seed']}",
        '',
        '| configuration | x bin [m] | dist. to main cams [m] | n | cams used | mean [mm] | '
        'p95 [mm] | max [mm] | RMS [mm] | predicted RMS [mm] | failed |',
        '|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for r in result['rows']:
        lines.append(
            f"| {r['config']} | {r['bin']} | {r['distance_m']:.2f} | {r['n']} | "
            f"{r['cameras']:.2f} | {r['mean_mm']:.2f} | {r['p95_mm']:.2f} | "
            f"{r['max_mm']:.2f} | {r['rms_mm']:.2f} | {r['predicted_rms_mm']:.2f} | "
            f"{r['failed']} |")
    lines.append('')
    lines.append('Far end (x > 2.2 m): ' + '; '.join(
        f"{name}: mean {v['mean_mm']:.2f}, p95 {v['p95_mm']:.2f}, max {v['max_mm']:.2f} mm"
        for name, v in result['far_end'].items()))
    t = result['targets']
    lines.append(f"Target ({t['config']}): mean <= {t['mean_mm']:g} mm, far-end p95 <= "
                 f"{t['far_p95_mm']:g} mm: {'met' if result['target_met'] else 'NOT met'}")
    return '\n'.join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    """Command line: run the benchmark and print the table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--n', type=int, default=20000, help='number of points')
    parser.add_argument('--noise', type=float, default=0.3, help='pixel noise sigma [px]')
    parser.add_argument('--seed', type=int, default=seeds.TRIANGULATION_BENCH)
    parser.add_argument('--json', action='store_true', help='print the result as JSON')
    args = parser.parse_args(argv)
    result = bench_triangulation(args.n, args.noise, args.seed)
    if args.json:
        print(dumps(result))
    else:
        print(format_triangulation_table(result))
        print(f"({result['seconds']:.1f} s)")
    return 0


if __name__ == '__main__':
    sys.exit(main())
