"""Running the predictors needs no torch: the node and every registered predictor import and
construct with torch blocked (torch is for ``pp train`` only)."""

import subprocess
import sys

SCRIPT = '''
import sys
sys.modules['torch'] = None          # any "import torch" now raises ImportError
import pp_predict.predictor_node
from pp_predict.registry import make_predictor, predictor_names
names = predictor_names()
for name in names:
    make_predictor(name)
import pp_predict.ann.train     # importable too; only training itself needs torch
try:
    import torch
except ImportError:
    pass
else:
    raise SystemExit('torch was not blocked')
assert 'torch' not in [m.split('.')[0] for m, v in sys.modules.items() if v is not None]
print(len(names), 'predictors without torch')
'''


def test_node_and_every_predictor_work_without_torch():
    res = subprocess.run([sys.executable, '-c', SCRIPT], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'predictors without torch' in res.stdout
