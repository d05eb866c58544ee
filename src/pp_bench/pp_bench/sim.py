"""`pp bench sim`: speed of the simulated world (rendering per camera, serving balls)."""

import time
from typing import Dict

import cv2
import numpy as np

from pp_common import seeds
from pp_common.config import config_path
from pp_sim.launcher import Launcher
from pp_sim.render import exposure_positions, RenderConfig, Renderer
from pp_vision.rig import load_rig


def bench_render(rig_file: str = 'rigs/paper000.yaml', frames: int = 300,
                 scales=(0.5, 1.0), seed: int = seeds.SIM_BENCH) -> Dict[str, object]:
    """Render time per frame for each camera of the rig at each scale, one thread."""
    cv2.setNumThreads(1)
    rig = load_rig(str(config_path(rig_file)))
    serve = Launcher(seed=seed).serve()
    tr = serve.trajectory
    times = np.linspace(tr.t[0], tr.t[-1] * 0.8, frames)
    rows = []
    for scale in scales:
        for name, cam in rig.cameras.items():
            t0 = time.perf_counter()
            renderer = Renderer(cam, RenderConfig(scale=scale), seed=seed)
            t_bg = time.perf_counter() - t0
            paths = []
            for t in times:
                p, v, _ = tr.state_at(float(t), serve.ball)
                paths.append(exposure_positions(p, v, cam.exposure, 5))
            lat = []
            for path in paths:
                t0 = time.perf_counter()
                renderer.render(path)
                lat.append(time.perf_counter() - t0)
            lat = np.asarray(lat)
            rows.append({'camera': name, 'width': renderer.camera.width,
                         'height': renderer.camera.height, 'frames': frames,
                         'fps': float(1.0 / lat.mean()),
                         'p99_ms': float(np.percentile(lat, 99) * 1e3),
                         'background_s': t_bg, 'camera_fps': cam.fps})
    return {'rig': rig_file, 'rows': rows}


def bench_launcher(n: int = 100, seed: int = seeds.SIM_BENCH) -> Dict[str, object]:
    """Serves drawn per second (aiming and the full flight simulation included)."""
    launcher = Launcher(seed=seed)
    t0 = time.perf_counter()
    launcher.serves(n)
    dt = time.perf_counter() - t0
    return {'serves': n, 'serves_per_s': n / dt, 'ms_per_serve': dt / n * 1e3}


def format_sim_tables(render: Dict[str, object], launcher: Dict[str, object]) -> str:
    """Markdown tables of bench_render and bench_launcher."""
    lines = [f'Rendering, rig {render["rig"]}, one thread:', '',
             '| camera | resolution | frames/s | p99 [ms] | camera rate [Hz] | '
             'background build [s] |', '|---|---|---|---|---|---|']
    for r in render['rows']:
        lines.append(f'| {r["camera"]} | {r["width"]}x{r["height"]} | {r["fps"]:.0f} | '
                     f'{r["p99_ms"]:.2f} | {r["camera_fps"]:.0f} | {r["background_s"]:.2f} |')
    lines += ['', f'Launcher: {launcher["serves"]} serves, {launcher["serves_per_s"]:.1f} '
              f'serves/s ({launcher["ms_per_serve"]:.1f} ms each, aiming and full flight)']
    return '\n'.join(lines)
