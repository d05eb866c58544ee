"""`pp detect` and `pp calibrate ball`: the cluttered-frame ball search on a user's images.

`pp detect --images DIR | --video FILE [--preset white|orange | --config FILE]
[--labels CSV] [--annotate OUT_DIR] [--out CSV] [--json PATH] [--background]` searches every
frame on its own (pp_vision.search.candidates; `--background`: against a fixed camera's median
frame), prints a table (and, with labels, recall inside the label box,
median centre error and false detections); `pp calibrate ball --images DIR --labels CSV
[--max-images 5] --out FILE` learns the ball's colour and radius range from labelled images
(pp_vision.search.ball_calibration) into the file `--config` reads. docs/VISION.md ("Real frames").
"""

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from pp_common.cli_errors import one_line_errors
from pp_common.jsonio import write_json


def _one_line(parser):
    """Usage errors as one line `pp: error: ...` on stderr, exit 2."""
    return one_line_errors(parser, prefix='pp')


def add_detect_parser(sub):
    """Add `detect` to the `pp` parser's subparsers."""
    p = _one_line(sub.add_parser('detect', help='find the ball in a folder of images or a '
                                                'video (real frames; presets or a calibration)'))
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument('--images', metavar='DIR', help='folder of images (jpg, png, ...)')
    src.add_argument('--video', metavar='FILE', help='video file (anything OpenCV reads)')
    app = p.add_mutually_exclusive_group()
    app.add_argument('--preset', choices=('white', 'orange'), default=None,
                     help='ball appearance preset (default white)')
    app.add_argument('--config', metavar='FILE', help='ball config from pp calibrate ball')
    p.add_argument('--labels', metavar='CSV',
                   help='label boxes (image,u_px,v_px,box_w_px,box_h_px): score the run')
    p.add_argument('--annotate', metavar='OUT_DIR',
                   help='write annotated frames, contact_sheet.png and report.csv (per '
                        'frame: the cue that found the ball, or which one failed) there')
    p.add_argument('--background', action='store_true',
                   help='the camera is fixed: the median of up to 31 of its frames is the '
                        'background, and static look-alikes drop out (default: each frame '
                        'on its own)')
    p.add_argument('--no-learned', action='store_true',
                   help='hand-made cues only: leave the learned cue out')
    p.add_argument('--out', metavar='CSV', help='detections CSV (frame,found,u,v,radius,score)')
    p.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    p.set_defaults(handler=cmd_detect)
    return p


def add_calibrate_ball_parser(calibrate_sub):
    """Add `ball` to the subparsers of `pp calibrate`."""
    p = _one_line(calibrate_sub.add_parser(
        'ball', help="learn the ball's colour and radius range from labelled images"))
    p.add_argument('--images', required=True, metavar='DIR', help='folder of the images')
    p.add_argument('--labels', required=True, metavar='CSV',
                   help='label boxes (image,u_px,v_px,box_w_px,box_h_px)')
    p.add_argument('--max-images', type=int, default=5, metavar='N',
                   help='labelled images used, spread over the list (default 5)')
    p.add_argument('--preset', choices=('white', 'orange'), default='white',
                   help='starting appearance (default white)')
    p.add_argument('--out', required=True, metavar='FILE',
                   help="config file to write (YAML): pp detect's --config, and the `ball` "
                        "parameter of the camera's detector node")
    p.add_argument('--camera', metavar='NAME', default='',
                   help='the camera the images come from (kept in the file)')
    p.set_defaults(handler=cmd_calibrate_ball)
    return p


def _appearance(args):
    from pp_vision.search.ball_calibration import load_config
    from pp_vision.search.presets import preset
    if getattr(args, 'config', None):
        return load_config(args.config)
    return preset(args.preset or 'white')


def _warn(msg):
    print(f'pp detect: {msg}', file=sys.stderr)


def cmd_detect(args):
    """Run `pp detect`; 0 when every frame was read, 1 when some were not."""
    from pp_vision.search import detect_run as dr
    app = _appearance(args)
    if args.no_learned:
        app = replace(app, learned_model='')
    labels = None
    if args.labels:
        labels = dr.read_labels(args.labels)
    if args.images:
        files = dr.list_images(args.images)
        names = [f.name for f in files]
        frames = dr.folder_frames(files)
    else:
        names = None
        frames = dr.video_frames(args.video)
    boxes = None
    unmatched = []
    if labels is not None and names is not None:
        boxes, unmatched = dr.match_labels(labels, names)
    elif labels is not None:
        boxes = {Path(k).stem: v for k, v in labels.items()}
    background = None
    if args.background:
        if names is not None:
            every = max(1, len(files) // dr.BACKGROUND_FRAMES)
            background = dr.background_frames(dr.folder_frames(files), dr.BACKGROUND_FRAMES,
                                              every)
        else:
            background = dr.background_frames(dr.video_frames(args.video),
                                              dr.BACKGROUND_FRAMES)
        if len(background) < 3:
            raise ValueError(f'--background: {len(background)} readable frames, need 3')
    result = dr.run(frames, app, args.annotate, boxes, background)
    if labels is not None and names is None:
        boxes, unmatched = dr.match_labels(
            {Path(k).stem: v for k, v in labels.items()}, [fr.frame for fr in result.frames])
    for msg in result.errors:
        _warn(msg)
    for key in unmatched:
        _warn(f'{args.labels}: label {key!r} names no frame of the run, not scored')
    figures = dr.score(result, boxes or {})
    n_read = len(result.frames) - figures['unreadable']
    figures['preset'] = app.name
    figures['mode'] = 'background' if args.background else 'single-frame'
    figures['frames_per_s'] = n_read / result.seconds if result.seconds > 0 else None
    figures['labels_unmatched'] = len(unmatched)
    figures['learned_model'] = app.learned_model or None
    figures['learned_runs'] = result.learned_calls
    figures['learned_ms_per_run'] = (1e3 * result.learned_seconds / result.learned_calls
                                     if result.learned_calls else None)
    if not labels:
        for key in ('labelled', 'in_box', 'recall_in_box', 'median_error_px',
                    'false_detections'):
            figures[key] = None
    _print_table(result, boxes or {}, figures)
    if args.out:
        dr.write_csv(args.out, result)
    if args.json:
        write_json(args.json, figures, indent=2)
    return 1 if figures['unreadable'] else 0


def _print_table(result, boxes, figures):
    print(f'{"frame":<28} {"found":>5} {"u":>8} {"v":>8} {"radius":>6} {"score":>6}  label')
    for fr in result.frames:
        d = fr.detection
        box = boxes.get(fr.frame)
        mark = ''
        if box is not None:
            inside = d.found and abs(d.u - box[0]) <= 0.5 * box[2] and \
                abs(d.v - box[1]) <= 0.5 * box[3]
            mark = 'in box' if inside else ('FALSE' if d.found else 'missed')
        if not fr.readable:
            mark = 'unreadable'
        print(f'{fr.frame[-28:]:<28} {int(d.found):>5} {d.u:8.1f} {d.v:8.1f} {d.radius:6.1f} '
              f'{d.score:6.3f}  {mark}')
    fps = figures['frames_per_s']
    line = (f'{figures["frames"]} frames, {figures["found"]} found, '
            f'preset {figures["preset"]}, {figures["mode"]}'
            + (f', {fps:.1f} frames/s' if fps else ''))
    if figures['learned_runs']:
        line += (f'; learned cue run on {figures["learned_runs"]} frames, '
                 f'{figures["learned_ms_per_run"]:.1f} ms each')
    print(line)
    if figures['recall_in_box'] is not None:
        med = figures['median_error_px']
        print(f'labelled {figures["labelled"]}: recall in box {figures["recall_in_box"]:.3f} '
              f'({figures["in_box"]}), median error '
              + (f'{med:.1f} px' if med is not None else '-')
              + f', false detections {figures["false_detections"]}')


def cmd_calibrate_ball(args):
    """Run `pp calibrate ball`."""
    import cv2
    from pp_vision.search import detect_run as dr
    from pp_vision.search.ball_calibration import calibrate, save_config
    from pp_vision.search.presets import preset
    if args.max_images < 2:
        raise ValueError(f'--max-images {args.max_images}: need at least 2')
    files = {f.name: f for f in dr.list_images(args.images)}
    labels = dr.read_labels(args.labels)
    matched, unmatched = dr.match_labels(labels, list(files))
    for key in unmatched:
        print(f'pp calibrate ball: {args.labels}: label {key!r} names no image in '
              f'{args.images}, skipped', file=sys.stderr)
    names = sorted(matched)
    if len(names) < 2:
        raise ValueError(f'--labels {args.labels}: fewer than 2 labels name images of '
                         f'{args.images}')
    pick = np.unique(np.linspace(0, len(names) - 1, min(args.max_images, len(names)))
                     .round().astype(int))
    chosen, items = [], []
    for k in pick:
        img = cv2.imread(str(files[names[k]]), cv2.IMREAD_COLOR)
        if img is None:
            print(f'pp calibrate ball: {names[k]}: not a readable image, skipped',
                  file=sys.stderr)
            continue
        chosen.append(names[k])
        items.append((img, matched[names[k]]))
    res = calibrate(items, preset(args.preset))
    for k in res.skipped:
        print(f'pp calibrate ball: {chosen[k]}: no ball candidate inside the label box, '
              'skipped', file=sys.stderr)
    used = [chosen[k] for k in res.used]
    info = {'images': used, 'samples': len(used), 'base_preset': args.preset}
    if args.camera:
        info['camera'] = args.camera
    save_config(args.out, res.appearance, info)
    a = res.appearance
    print(f'{"image":<28} {"u":>8} {"v":>8} {"radius":>6} {"L":>6} {"a":>6} {"b":>6}')
    for name, c in zip(used, res.samples):
        print(f'{name[-28:]:<28} {c.u:8.1f} {c.v:8.1f} {c.radius:6.1f} {c.lab[0]:6.1f} '
              f'{c.lab[1]:6.1f} {c.lab[2]:6.1f}')
    print(f'wrote {args.out}: colour Lab {tuple(round(x, 1) for x in a.lab_mean)}, '
          f'radius {a.min_radius:.1f}-{a.max_radius:.1f} px, coarse factor '
          f'{a.coarse_factor}, from {len(used)} images')
    who = f"camera {args.camera}'s" if args.camera else "the camera's"
    print(f'use it: pp detect --config {args.out}; {who} detector node: parameter '
          f'ball: {args.out}')
    return 0
