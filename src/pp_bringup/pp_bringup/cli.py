"""The `pp` command line: `./pp COMMAND ...` (the root script sets up the workspace first).

Commands:
  test                  run every test (extra arguments go to pytest)
  launch GRAPH.yaml     start a node graph (config/graphs/) until Ctrl-C or SIGTERM
  demo                  run the simulated table-tennis graph and report each ball
  bench sim             speed of the simulated world
  bench vision          detector speed and accuracy, triangulation error
  bench predict         every predictor on held-out simulated trajectories, in and out
                        of model
  bench racket          every racket planner on paper 004's landing protocol
  bench e2e             the closed loop through DDS: latency from exposure to strike goal
  bench calibration     the rig calibration against simulated cameras of known parameters
  bench reliability     a fuzz per node, the planner's safety property, bad command lines
  bench msgs            rclpy's serialize + deserialize of every pp_msgs type
  bench auth            the cost of signing and verifying a strike goal
  train dual-ann        train the dual network predictor (writes config/models/)
  train uncertainty     fit the strike covariance of papers 000/002/003 on validation flights
  train cascade         distil the physics planner into the cascade network (also
                        cascade-paper, cascade-free, cascade-spin, lwr, lwr-free)
  train detector        train the learned ball cue (ONNX, run with cv2.dnn by the search)
  eval-predict FILE     score predictors on a trajectory CSV
  detect --images DIR   run the ball detector on images or a video (--labels: score it)
  calibrate ball        learn a ball's colour and size from labelled images
  calibrate intrinsics|extrinsics|stereo
                        calibrate a real camera rig into the rig YAML
  calibrate import|export
                        a camera's calibration from / to ROS's camera_calibration YAML
  viz serve             the live graph to Foxglove (WebSocket on 127.0.0.1:8765)
  auth keygen|id        a strike-goal signing key (0600) and its key id
  sim generate          write a simulated trajectory data set
  sim stats             launcher calibration against figures from real play
  sim calibrate-real FILE
                        fit drag, lift, rebound and noise to real recorded flights
  bag info|export|compare|play|reindex
                        rosbag2 (MCAP) sessions: inspect, export to CSV, compare, replay
"""

import argparse
import importlib.metadata
import os
import signal
import subprocess
import sys

from pp_bringup.paths import repo_root
from pp_common.cli_errors import one_line, one_line_parsers

#: the entry-point group of the `pp` commands: each entry adds its parser to the `pp`
#: subparsers and sets its `handler` (pp_bringup, pp_bag and pp_bench each declare theirs in
#: setup.py, so `pp bench` exists where pp_bench is installed and pp_bringup imports none of it)
COMMAND_GROUP = 'pp.commands'
#: the order of `pp --help`'s commands; an entry not named here comes after them
ORDER = ('demo', 'launch', 'bench', 'eval-predict', 'bag', 'train', 'detect', 'calibrate', 'sim',
         'viz', 'auth')


def command_entry_points():
    """The installed `pp.commands` entry points, in :data:`ORDER`."""
    eps = importlib.metadata.entry_points(group=COMMAND_GROUP)
    return sorted(eps, key=lambda e: (ORDER.index(e.name) if e.name in ORDER else len(ORDER),
                                      e.name))


def cmd_test(extra):
    """Run the whole test suite (unit, graph and lint tests) with pytest."""
    return subprocess.call([sys.executable, '-m', 'pytest'] + extra, cwd=repo_root(),
                           env=dict(os.environ))


def build_parser():
    parser = argparse.ArgumentParser(prog='pp', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.add_parser('test', help='run every test (pytest arguments may follow)')
    for ep in command_entry_points():
        ep.load()(sub)
    return one_line_parsers(parser)


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    """Run one command; a user's mistake (bad value, missing or malformed file) is one
    line, exit 2; a failure of the work (a file that cannot be written), one line, exit 1.

    SIGTERM ends a command as Ctrl-C does: the node processes it started are stopped
    (`pp demo`, benchmarks), then it exits 130."""
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print('pp: interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:                  # `pp ... | head`: the reader has gone
        # Python's documented recipe: no error at the final flush of stdout
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (ValueError, FileNotFoundError) as exc:     # a bad argument or input file
        print(f'pp: error: {one_line(exc)}', file=sys.stderr)
        return 2
    except OSError as exc:                  # the work failed: a file could not be written
        print(f'pp: error: {one_line(exc)}', file=sys.stderr)
        return 1


def _main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ['test']:
        return cmd_test(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    return args.handler(args)


if __name__ == '__main__':
    sys.exit(main())
