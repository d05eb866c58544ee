"""``python -m pp_predict.physics fit-rebound --train FILE [--out FILE] [--segment N]``.

Fits paper 002's rebound model (Eq 29, :mod:`pp_predict.physics.rebound_fit`) on a
trajectory CSV (``pp sim generate``) and writes it (default
``<config>/models/paper002_rebound.json``), with the data set's seed and size from its
``.meta.json`` when there is one.
"""

import argparse
import json
import sys
from pathlib import Path
from typing import Dict, Optional, Sequence

from pp_common.trajectory_io import read_trajectories
from pp_predict.physics.rebound_fit import fit_rebound_model
from pp_predict.physics.rebound_model import (default_rebound_model_path, REBOUND_MODEL_FILE,
                                              save_rebound_model)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The command line above; returns the exit status."""
    parser = argparse.ArgumentParser(prog='python -m pp_predict.physics',
                                     description='physics predictor tools')
    sub = parser.add_subparsers(dest='command', required=True)
    fit = sub.add_parser('fit-rebound', help="fit paper 002's Eq 29 on a training set")
    fit.add_argument('--train', required=True, help='trajectory CSV (pp sim generate)')
    fit.add_argument('--out', default=None,
                     help=f'model JSON (default <config>/models/{REBOUND_MODEL_FILE})')
    fit.add_argument('--segment', type=int, default=12,
                     help='samples fitted on each side of the bounce')
    args = parser.parse_args(argv)
    train = Path(args.train)
    trajectories = read_trajectories(train)
    model = fit_rebound_model(trajectories, segment=args.segment)
    source: Dict[str, object] = {'file': train.name, 'n': len(trajectories)}  # no machine path
    meta = train.with_name(train.stem + '.meta.json')
    if meta.is_file():
        info = json.loads(meta.read_text())
        source.update({'seed': info.get('seed'), 'n': info.get('n'),
                       'generator': 'pp sim generate'})
    out = save_rebound_model(model, args.out or default_rebound_model_path(), source)
    print(f'wrote {out} ({model["n_bounces"]} bounces of {len(trajectories)} flights; '
          f'residual RMS {model["residual_rms"]})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
