"""`pp detect` and `pp calibrate ball` end to end on a generated folder
(pp_bringup.commands.detect):
the table, the CSV and JSON, the calibration file read back by `--config`, and one-line
errors with exit 2 for bad arguments (exit 1 when an image could not be read)."""

import csv
import importlib.util
import json
from pathlib import Path

import cv2
import pytest

from pp_bringup.cli import main

_spec = importlib.util.spec_from_file_location(
    'pp_vision_test_scenes',
    Path(__file__).resolve().parents[2] / 'src' / 'pp_vision' / 'test' / 'test_detect_run.py')
scenes = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(scenes)


@pytest.fixture
def folder(tmp_path):
    d = tmp_path / 'images'
    d.mkdir()
    labels = tmp_path / 'labels.csv'
    with open(labels, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['image', 'u_px', 'v_px', 'box_w_px', 'box_h_px'])
        for k, (u, v, st) in enumerate(scenes.BALLS):
            cv2.imwrite(str(d / f'f{k}.png'), scenes.scene(k, u, v, st))
            w.writerow([f'images/f{k}.png', u, v, 40, 40])
    return d, labels


def test_detect_with_labels(folder, tmp_path, capsys):
    d, labels = folder
    out, js, ann = tmp_path / 'det.csv', tmp_path / 'det.json', tmp_path / 'ann'
    rc = main(['detect', '--images', str(d), '--labels', str(labels), '--preset', 'white',
               '--out', str(out), '--json', str(js), '--annotate', str(ann)])
    assert rc == 0
    text = capsys.readouterr().out
    assert 'recall in box 1.000' in text and 'false detections 0' in text
    fig = json.loads(js.read_text())
    for key in ('frames', 'found', 'recall_in_box', 'median_error_px', 'false_detections'):
        assert key in fig
    assert fig['frames'] == fig['found'] == len(scenes.BALLS)
    assert fig['recall_in_box'] == 1.0 and fig['false_detections'] == 0
    rows = list(csv.DictReader(open(out)))
    assert [r['frame'] for r in rows] == [f'f{k}.png' for k in range(len(scenes.BALLS))]
    assert (ann / 'contact_sheet.png').is_file()


def test_calibrate_then_detect_with_the_config(folder, tmp_path, capsys):
    d, labels = folder
    cfg = tmp_path / 'ball.yaml'
    assert main(['calibrate', 'ball', '--images', str(d), '--labels', str(labels),
                 '--max-images', '3', '--out', str(cfg)]) == 0
    assert 'wrote' in capsys.readouterr().out
    js = tmp_path / 'det.json'
    assert main(['detect', '--images', str(d), '--labels', str(labels), '--config', str(cfg),
                 '--json', str(js)]) == 0
    fig = json.loads(js.read_text())
    assert fig['preset'] == 'calibrated' and fig['recall_in_box'] == 1.0


def test_unreadable_image_and_missing_label(folder, capsys):
    d, labels = folder
    (d / 'broken.jpg').write_bytes(b'not a jpeg')
    with open(labels, 'a') as f:
        f.write('images/gone.png,1,1,10,10\n')
    assert main(['detect', '--images', str(d), '--labels', str(labels)]) == 1
    err = capsys.readouterr().err
    assert 'broken.jpg: not a readable colour image, skipped' in err
    assert "label 'images/gone.png' names no frame" in err


@pytest.mark.parametrize('args, match', [
    (['detect'], 'one of the arguments --images --video is required'),
    (['detect', '--images', 'IMG', '--preset', 'blue'], 'invalid choice'),
    (['detect', '--images', 'IMG', '--preset', 'white', '--config', 'x.yaml'],
     'not allowed with argument'),
    (['detect', '--images', 'EMPTY'], 'no image files'),
    (['detect', '--images', 'IMG', '--config', 'none.yaml'], 'no such config file'),
    (['detect', '--video', 'none.mp4'], 'no such file'),
    (['calibrate', 'ball', '--images', 'IMG', '--labels', 'LAB', '--out', 'o.yaml',
      '--max-images', '1'], 'need at least 2'),
])
def test_bad_arguments_one_line_exit_2(folder, tmp_path, capsys, args, match):
    d, labels = folder
    empty = tmp_path / 'empty'
    empty.mkdir()
    subst = {'IMG': str(d), 'EMPTY': str(empty), 'LAB': str(labels)}
    assert exit_code([subst.get(a, a) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('pp: error: ') and match in err[0], err
    assert 'Traceback' not in err[0]


def exit_code(argv):
    """main's exit status, returned or raised (argparse's usage errors exit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code
