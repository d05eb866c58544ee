"""Lint: flake8 (line length 99, single quotes) over every Python file of the project, and no
path of one machine anywhere in the tree. The layer rules are test_layers.py."""

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_flake8():
    res = subprocess.run([sys.executable, '-m', 'flake8', 'src', 'test', 'tools', 'conftest.py'],
                         cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, 'flake8 found problems:\n' + res.stdout + res.stderr


#: absolute paths that name one machine's folders (a checkout, a home, scratch space)
MACHINE_PATH = re.compile(r'(?<![\w.~$-])/(?:work|home|Users|root|mnt|media|srv|tmp|scratch)/')


def tracked_text_files():
    out = subprocess.run(['git', 'ls-files', '-z'], cwd=ROOT, capture_output=True,
                         check=True).stdout.decode().split('\0')
    for rel in filter(None, out):
        p = ROOT / rel
        if p.is_file() and p.suffix not in ('.npz', '.png', '.jpg', '.mcap', '.db3'):
            try:
                yield rel, p.read_text(encoding='utf-8')
            except UnicodeDecodeError:
                continue


def test_no_machine_path_in_the_tree():
    """No file of the tree names a folder of one machine (code, config, docs, models)."""
    hits = []
    for rel, text in tracked_text_files():
        for n, line in enumerate(text.splitlines(), 1):
            if MACHINE_PATH.search(line):
                hits.append(f'{rel}:{n}: {line.strip()[:100]}')
    assert not hits, 'absolute paths of one machine:\n' + '\n'.join(hits)


def test_machine_path_pattern():
    slash = '/'         # kept apart so that this file does not hold the paths it tests
    for bad in (f"root = '{slash}work/main/config'", f'see {slash}home/ana/pp',
                f'out: {slash}tmp/x.csv', f'"file": "{slash}tmp/train.csv"'):
        assert MACHINE_PATH.search(bad), bad
    for good in ('/opt/ros/jazzy/setup.bash', "'/dev/shm'", 'src/pp_sim/work/x', '~/tmp/x',
                 '$TMPDIR/x', 'http://example.org/home/', '/usr/bin/env'):
        assert not MACHINE_PATH.search(good), good


#: past this many lines a module is usually two (shared/STYLE.md)
MAX_MODULE_LINES = 500


def test_modules_hold_one_concept():
    """No module of src/ over MAX_MODULE_LINES unless its docstring says why it is one."""
    long = []
    for f in sorted((ROOT / 'src').glob('pp_*/**/*.py')):
        text = f.read_text(encoding='utf-8')
        n = text.count('\n')
        doc = ast.get_docstring(ast.parse(text)) or ''
        if n > MAX_MODULE_LINES and 'one module because' not in doc:
            long.append(f'{f.relative_to(ROOT)}: {n} lines')
    assert not long, ('modules over %d lines whose docstring does not say why they are '
                      '"one module because ...":\n' % MAX_MODULE_LINES) + '\n'.join(long)
