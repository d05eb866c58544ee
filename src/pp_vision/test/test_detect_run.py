"""`pp detect`'s core on a generated folder: white balls among white and coloured clutter.

Each frame is textured grey with a white wall, a white line and coloured boxes (kept off
the ball), and one white ball, still or motion-blurred, at a known centre. The run must find
each ball within 2 px, the scoring must count in-box, missed and false detections, and bad
input (an unreadable image, an empty folder, labels naming missing images) must give a clear
error while the run goes on over the rest.
"""

import csv
import math

import cv2
import numpy as np
import pytest

from pp_vision.search import detect_run as dr
from pp_vision.search.candidates import BallSearch, chi2_3_tail, unmixed_colour
from pp_vision.detector import Detection
from pp_vision.search.presets import preset

#: (u, v, streak vector) of the generated balls [px]
BALLS = [(400.0, 260.0, (0.0, 0.0)), (470.0, 330.0, (24.0, 8.0)),
         (520.0, 390.0, (-16.0, 16.0)), (330.0, 380.0, (0.0, 20.0))]


def scene(seed, u, v, streak=(0.0, 0.0), radius=12, ball_bgr=(222.0, 230.0, 236.0)):
    """A 640x480 cluttered frame with a ball (coverage-blended, blurred) at (u, v)."""
    rng = np.random.default_rng(seed)
    img = rng.normal(120, 10, (480, 640, 3)).clip(0, 255).astype(np.uint8)
    cv2.rectangle(img, (0, 0), (220, 180), (236, 238, 240), -1)          # a white wall
    cv2.line(img, (0, 470), (250, 300), (240, 240, 240), 3)               # a white line
    for _ in range(6):                                                   # coloured boxes
        x, y = int(rng.integers(240, 600)), int(rng.integers(0, 120))
        col = tuple(int(c) for c in rng.integers(0, 255, 3))
        cv2.rectangle(img, (x, y), (x + 40, y + 60), col, -1)
    cover = np.zeros((480, 640), np.float32)
    for s in np.linspace(-0.5, 0.5, 7):
        one = np.zeros_like(cover)
        cv2.circle(one, (int(round(u + s * streak[0])), int(round(v + s * streak[1]))),
                   radius, 1.0, -1, cv2.LINE_AA)
        cover += one / 7.0
    cover = cv2.GaussianBlur(cover, (0, 0), 1.5)[..., None]
    out = img * (1.0 - cover) + np.array(ball_bgr, np.float32) * cover
    return out.clip(0, 255).astype(np.uint8)


@pytest.fixture
def folder(tmp_path):
    """A folder of generated frames and their labels CSV (boxes 40x40 around the balls)."""
    d = tmp_path / 'images'
    d.mkdir()
    rows = []
    for k, (u, v, st) in enumerate(BALLS):
        cv2.imwrite(str(d / f'f{k}.png'), scene(k, u, v, st))
        rows.append((f'images/f{k}.png', u, v, 40.0, 40.0))
    labels = tmp_path / 'labels.csv'
    with open(labels, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['image', 'u_px', 'v_px', 'box_w_px', 'box_h_px'])
        w.writerows(rows)
    return d, labels


def test_chi2_tail():
    assert chi2_3_tail(0.0) == pytest.approx(1.0)
    assert chi2_3_tail(7.815) == pytest.approx(0.05, abs=1e-3)


def test_finds_each_ball_among_clutter(folder):
    d, labels = folder
    result = dr.run(dr.folder_frames(dr.list_images(d)), preset('white'))
    assert [fr.frame for fr in result.frames] == [f'f{k}.png' for k in range(len(BALLS))]
    for fr, (u, v, _) in zip(result.frames, BALLS):
        det = fr.detection
        assert det.found, fr.frame
        assert math.hypot(det.u - u, det.v - v) < 2.0, (fr.frame, det)
    boxes, unmatched = dr.match_labels(dr.read_labels(labels), [f.frame for f in result.frames])
    assert unmatched == []
    fig = dr.score(result, boxes)
    assert fig['recall_in_box'] == 1.0 and fig['false_detections'] == 0
    assert fig['median_error_px'] < 2.0


def test_orange_preset_finds_an_orange_ball_and_not_a_white_one():
    orange = BallSearch(preset('orange'))
    for k, (u, v, st) in enumerate(BALLS):
        det = orange.detect(scene(k, u, v, st, ball_bgr=(0.0, 115.0, 250.0)))
        assert det.found and math.hypot(det.u - u, det.v - v) < 2.0
        assert not orange.detect(scene(k, u, v, st)).found


def test_the_wall_and_line_alone_are_no_ball():
    img = scene(7, 400.0, 260.0, radius=0)      # a 0-radius ball: nothing drawn
    search = BallSearch(preset('white'))
    assert not search.detect(img).found


def test_scoring_counts_misses_and_false_detections():
    frames = [dr.FrameResult('a', Detection(True, 10.0, 10.0, 5.0, 0.9)),      # in box
              dr.FrameResult('b', Detection(True, 100.0, 10.0, 5.0, 0.9)),     # outside
              dr.FrameResult('c', Detection()),                                 # missed
              dr.FrameResult('d', Detection(True, 1.0, 1.0, 5.0, 0.9))]        # unlabelled
    boxes = {'a': (13.0, 14.0, 20.0, 20.0), 'b': (10.0, 10.0, 20.0, 20.0),
             'c': (10.0, 10.0, 20.0, 20.0)}
    fig = dr.score(dr.RunResult(frames), boxes)
    assert fig['frames'] == 4 and fig['found'] == 3 and fig['labelled'] == 3
    assert fig['in_box'] == 1 and fig['false_detections'] == 1
    assert fig['recall_in_box'] == pytest.approx(1 / 3)
    assert fig['median_error_px'] == pytest.approx(5.0)


def test_csv_and_annotation(folder, tmp_path):
    d, labels = folder
    boxes, _ = dr.match_labels(dr.read_labels(labels), [p.name for p in dr.list_images(d)])
    ann = tmp_path / 'ann'
    result = dr.run(dr.folder_frames(dr.list_images(d)), preset('white'), ann, boxes)
    out = tmp_path / 'det.csv'
    dr.write_csv(out, result)
    rows = list(csv.DictReader(open(out)))
    assert list(rows[0]) == list(dr.CSV_COLUMNS)
    assert [r['found'] for r in rows] == ['1'] * len(BALLS)
    assert float(rows[0]['u']) == pytest.approx(BALLS[0][0], abs=2.0)
    assert (ann / dr.CONTACT_SHEET).is_file()
    assert cv2.imread(str(ann / 'f0.png')).shape == (480, 640, 3)


def test_the_report_names_the_cue_and_what_failed(folder, tmp_path):
    d, labels = folder
    boxes, _ = dr.match_labels(dr.read_labels(labels), [p.name for p in dr.list_images(d)])
    boxes['f1.png'] = (20.0, 460.0, 30.0, 30.0)        # a box where no ball is: a miss
    ann = tmp_path / 'ann'
    dr.run(dr.folder_frames(dr.list_images(d)), preset('white'), ann, boxes)
    rows = {r['frame']: r for r in csv.DictReader(open(ann / dr.REPORT))}
    assert list(next(iter(rows.values()))) == list(dr.REPORT_COLUMNS)
    assert set(rows) == {f'f{k}.png' for k in range(len(BALLS))}
    good = rows['f0.png']
    assert good['in_box'] == '1' and good['why'] == ''
    assert good['cue'] in ('hand', 'hand+learned', 'learned')
    assert good['hand_in_box'] == '1'
    bad = rows['f1.png']
    assert bad['in_box'] == '0' and bad['hand_in_box'] == '0'
    assert 'hand: no candidate in the box' in bad['why']
    assert bad['why'].startswith('lost to a ') or bad['why'].startswith('nothing scored')
    assert ('learned: not run' in bad['why']) == (bad['learned_ran'] == '0')


def test_unreadable_image_is_reported_and_the_run_goes_on(folder):
    d, _ = folder
    (d / 'broken.jpg').write_bytes(b'not a jpeg')
    result = dr.run(dr.folder_frames(dr.list_images(d)), preset('white'))
    assert len(result.frames) == len(BALLS) + 1
    assert result.errors == ['broken.jpg: not a readable colour image, skipped']
    assert sum(fr.detection.found for fr in result.frames) == len(BALLS)
    assert dr.score(result, {})['unreadable'] == 1


def test_empty_folder_and_missing_labels(tmp_path):
    with pytest.raises(ValueError, match='no image files'):
        dr.list_images(tmp_path)
    with pytest.raises(ValueError, match='not a folder'):
        dr.list_images(tmp_path / 'nope')
    with pytest.raises(ValueError, match='no such file'):
        dr.read_labels(tmp_path / 'nope.csv')
    bad = tmp_path / 'bad.csv'
    bad.write_text('image,u_px,v_px,box_w_px,box_h_px\nx.png,1,2,abc,4\n')
    with pytest.raises(ValueError, match=r'bad\.csv:2: expected numbers'):
        dr.read_labels(bad)


def test_labels_naming_missing_images(folder):
    d, labels = folder
    with open(labels, 'a') as f:
        f.write('images/gone.png,10,10,20,20\n')
    boxes, unmatched = dr.match_labels(dr.read_labels(labels),
                                       [p.name for p in dr.list_images(d)])
    assert unmatched == ['images/gone.png'] and len(boxes) == len(BALLS)


def test_video_input(tmp_path):
    path = tmp_path / 'clip.avi'
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'MJPG'), 10, (640, 480))
    if not writer.isOpened():
        pytest.skip('no MJPG writer in this OpenCV')
    for k, (u, v, st) in enumerate(BALLS[:2]):
        writer.write(scene(k, u, v, st))
    writer.release()
    result = dr.run(dr.video_frames(path), preset('white'))
    assert [fr.frame for fr in result.frames] == ['frame_000000', 'frame_000001']
    for fr, (u, v, _) in zip(result.frames, BALLS):
        assert fr.detection.found and math.hypot(fr.detection.u - u, fr.detection.v - v) < 3
    with pytest.raises(ValueError, match='no such file'):
        list(dr.video_frames(tmp_path / 'none.avi'))


def test_fixed_camera_background_drops_a_static_look_alike():
    """A white disc fixed in every frame, as ball-like as the ball: against the median of
    the frames it does not move, so only the moving ball is found."""
    def frame(k, u, v):
        img = scene(0, u, v)                     # the same clutter in every frame
        cv2.circle(img, (560, 420), 12, (222, 230, 236), -1, cv2.LINE_AA)
        return cv2.GaussianBlur(img, (0, 0), 0.8)
    moving = [(400.0, 260.0), (470.0, 330.0), (330.0, 380.0), (450.0, 250.0)]
    frames = [frame(k, u, v) for k, (u, v) in enumerate(moving)]
    single = BallSearch(preset('white'))
    single.detect(frames[0])
    static_scores = [c.score for c in single.candidates if math.hypot(c.u - 560, c.v - 420) < 3]
    assert static_scores and static_scores[0] > 0.5       # on its own, it looks like a ball
    search = BallSearch(preset('white'))
    search.set_background(frames)
    for img, (u, v) in zip(frames, moving):
        det = search.detect(img)
        assert det.found and math.hypot(det.u - u, det.v - v) < 2.0
        assert all(c.score < 0.05 for c in search.candidates
                   if math.hypot(c.u - 560, c.v - 420) < 3)
    result = dr.run(((f'f{k}', f) for k, f in enumerate(frames)), preset('white'),
                    background=frames)
    assert all(fr.detection.found for fr in result.frames)


def test_background_needs_three_frames_of_one_size():
    search = BallSearch(preset('white'))
    img = scene(0, 400.0, 260.0)
    with pytest.raises(ValueError, match='at least 3 frames'):
        search.set_background([img, img])
    with pytest.raises(ValueError, match='differ in size'):
        search.set_background([img, img, img[:200]])
    search.set_background([img] * 3)
    search.set_background(None)
    assert search.detect(img).found


def test_unmixed_colour_takes_the_background_out():
    """Core pixels mixing the ball colour with a red racket behind: the ball's own colour."""
    ball = np.array([238.0, 236.0, 230.0])
    bg = np.array([[40.0, 30.0, 200.0], [60.0, 50.0, 180.0], [40.0, 30.0, 200.0]])
    cover = np.array([0.7, 0.85, 1.0])
    pixels = bg + cover[:, None] * (ball - bg)
    assert unmixed_colour(pixels, bg, cover) == pytest.approx(ball, abs=1e-6)
    assert pixels.mean(axis=0)[0] < ball[0] - 20.0         # the plain mean is mixed with red


def test_full_resolution_fit_tells_a_ball_from_a_triangle():
    """A white triangle the size of the ball passes the coarse size, shape, contrast and
    isolation terms; the blurred-ball fit at full resolution scores it lower."""
    img = scene(3, 400.0, 260.0)
    cv2.fillPoly(img, [np.array([[300, 400], [330, 400], [300, 370]], np.int32)],
                 (222, 230, 236), cv2.LINE_AA)
    search = BallSearch(preset('white'))
    det = search.detect(cv2.GaussianBlur(img, (0, 0), 0.8))
    assert det.found and math.hypot(det.u - 400.0, det.v - 260.0) < 1.0
    ball, tri = search.candidates[0], search.candidates[1]
    assert math.hypot(tri.u - 310.0, tri.v - 390.0) < 5.0
    assert min(tri.terms[1:]) == 1.0                    # coarse terms: ball-like
    assert ball.fit > 0.9 and tri.fit < 0.8
