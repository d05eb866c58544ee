"""Refuse a graph's configuration before any node starts: check every node's parameters
against the parameters its class DECLARES (type, float and integer ranges).

The declared descriptors live in the node classes, so the check builds each node class
once, in a separate Python process (`python -m pp_bringup.graph_check`), in a private
ROS domain with loopback-only discovery so that no user's graph sees it, with the first
node's command-line arguments (which also runs the class's own start-up checks: an
unknown predictor name, a camera not in the rig); a class whose construction acts beyond
its process (the recorder creates its bag) is built with its defaults instead
(`BUILD_WITH_DEFAULTS`). `declare_parameters` is wrapped to
record each declared name and descriptor. Every node of the module is then checked by a
bare probe node started with that node's `--ros-args` (rcl applies the parameter files
and `-p` values exactly as for the real node), which declares the recorded parameters
one by one so that rclpy's own descriptor check refuses a bad value. A parameter set for
a node (not through a `/**` section) that its class does not declare is refused too.

Cost: one interpreter with rclpy and the node modules imported, plus one build of each
node class: about 2-3 s for the demo graph (the simulated camera's build, which renders
its background, is most of it); see docs/LAUNCH.md.
"""

import importlib
import inspect
import json
import os
import subprocess
import sys
import tempfile
from typing import Dict, List, Tuple

from pp_bringup.launch import is_wildcard_origin
from pp_bringup.processes import NodeSpec
from pp_common.node_args import format_param
from pp_common.domains import another_domain


def check_specs(specs: List[NodeSpec], label: str, timeout: float = 120.0) -> List[str]:
    """One line per problem (empty: every node may start); `label` names the graph.

    An integer given for a double parameter (`--set sim.rate=2`) is what the user meant:
    the spec gets it as a double (a `-p` value), and its range is checked as such.
    """
    jobs = [{'name': s.name, 'module': s.module, 'ros_args': s.ros_args(),
             'origins': s.origins} for s in specs]
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    # a domain of its own for the check, held by no pp process (not even this one's
    # running graph) while the check runs
    with another_domain() as domain, \
            tempfile.TemporaryDirectory(prefix='pp-check-') as tmp:
        env['ROS_DOMAIN_ID'] = str(domain)
        job_file, out_file = os.path.join(tmp, 'jobs.json'), os.path.join(tmp, 'out.json')
        with open(job_file, 'w') as f:
            json.dump(jobs, f)
        try:
            res = subprocess.run([sys.executable, '-m', 'pp_bringup.graph_check', job_file,
                                  out_file], env=env, stdin=subprocess.DEVNULL,
                                 capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return [f'graph {label}: the parameter check took over {timeout:g} s '
                    '(--no-check skips it)']
        if res.returncode != 0 or not os.path.exists(out_file):
            tail = '\n'.join((res.stdout + res.stderr).splitlines()[-15:])
            return [f'graph {label}: the parameter check failed (exit {res.returncode}):\n'
                    f'{tail}']
        with open(out_file) as f:
            problems = json.load(f)
    by_name = {s.name: s for s in specs}
    for p in problems:
        if 'coerce' in p:
            by_name[p['node']].parameters[p['coerce']] = p['value']
    return [f'graph {label}: node {p["node"]!r}: {p["text"]}' +
            (f'  (set by {p["origin"]})' if p.get('origin') else '')
            for p in problems if 'text' in p]


# --- the checking process -------------------------------------------------------------

def _node_class(module):
    from rclpy.node import Node
    found = [c for _, c in inspect.getmembers(module, inspect.isclass)
             if issubclass(c, Node) and c is not Node and c.__module__ == module.__name__]
    return found[0] if len(found) == 1 else None


def _declarations(cls, ros_args: List[str]) -> Tuple[Dict[str, object], str]:
    """Build `cls` with `ros_args`; (declared name -> descriptor, error text or '')."""
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    declared: Dict[str, object] = {}
    original = Node.declare_parameters

    def recording(self, namespace, parameters, ignore_override=False):
        result = original(self, namespace, parameters, ignore_override)
        for p in result:
            declared[p.name] = self.describe_parameter(p.name)
        return result

    Node.declare_parameters = recording
    rclpy.init(args=['pp_check'] + ros_args, signal_handler_options=SignalHandlerOptions.NO)
    error = ''
    try:
        node = cls()
        node.destroy_node()
    except SystemExit as exc:
        error = f'its class {cls.__name__} exited ({exc.code}) while starting'
    except Exception as exc:   # noqa: B902 - any start-up failure refuses the node
        error = f'{type(exc).__name__}: {exc}'.replace('\n', ' ')
    finally:
        Node.declare_parameters = original
        rclpy.try_shutdown()
    return declared, error


def _type_name(value) -> str:
    from rclpy.parameter import Parameter
    try:
        return Parameter.Type.from_parameter_value(value).name.lower()
    except TypeError:
        return type(value).__name__


def _describe(name, value, desc) -> str:
    """Why `value` does not fit the descriptor `desc` of parameter `name`."""
    from rclpy.parameter import Parameter
    expected = Parameter.Type(desc.type).name.lower()
    if _type_name(value) != expected:
        return (f'parameter {name} = {value!r} is of type {_type_name(value)}, '
                f'expected {expected}')
    for r in list(desc.floating_point_range) + list(desc.integer_range):
        return (f'parameter {name} = {value!r} out of range [{r.from_value}, '
                f'{r.to_value}]')
    return f'parameter {name} = {value!r} refused'


def _as_float(value, desc):
    """`value` as the double (array) that `desc` declares, if it is an integer (array)."""
    from rclpy.parameter import Parameter
    kind = Parameter.Type(desc.type)
    if kind == Parameter.Type.DOUBLE and isinstance(value, int) and \
            not isinstance(value, bool):
        return float(value)
    if kind == Parameter.Type.DOUBLE_ARRAY and isinstance(value, (list, tuple)) and \
            all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        return [float(v) for v in value]
    return None


def _probe(job, declared) -> List[dict]:
    """Check one node's parameter values against the declared descriptors."""
    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    problems = []
    rclpy.init(args=['pp_check'] + job['ros_args'],
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        try:
            probe = rclpy.create_node('pp_check_probe')
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            # use_sim_time, declared by every node as it is built
            return [{'text': str(exc), 'origin': job['origins'].get('use_sim_time', '')}]
        given = dict(getattr(probe, '_parameter_overrides', {}))
        for name, desc in declared.items():
            if name == 'use_sim_time' or name not in given:
                continue
            value = given[name].value
            try:
                try:
                    probe.declare_parameter(name, Parameter.Type(desc.type), desc)
                except InvalidParameterTypeException:
                    as_float = _as_float(value, desc)
                    if as_float is None:
                        raise
                    # an integer where a double is declared: the value the user meant,
                    # given to the node as a double
                    value = as_float
                    probe.declare_parameter(name, value, desc, ignore_override=True)
                    problems.append({'coerce': name, 'value': value})
            except (InvalidParameterTypeException, InvalidParameterValueException):
                problems.append({'text': _describe(name, value, desc),
                                 'origin': job['origins'].get(name, '')})
        for name, origin in job['origins'].items():
            if name not in declared and not is_wildcard_origin(origin):
                problems.append({'text': f'parameter {name} is not declared by '
                                         f'{job["module"]}', 'origin': origin})
        probe.destroy_node()
    finally:
        rclpy.try_shutdown()
    return problems


#: node modules whose construction has effects beyond the process: built with their
#: defaults (for the descriptors only; the build may fail), never with a node's values
BUILD_WITH_DEFAULTS = {
    'pp_bag.recorder_node': 'creates its bag directory',
}


def _load_class(module_name: str):
    """(the module's node class, None) or (None, why not)."""
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:   # noqa: B902 - a module that cannot load is refused
        return None, f'module {module_name} cannot be imported: {type(exc).__name__}: {exc}'
    cls = _node_class(module)
    if cls is None:
        return None, f'module {module_name} defines no single rclpy Node class'
    return cls, ''


def _with_values(ros_args: List[str], values: Dict[str, object]) -> List[str]:
    """`ros_args` with `-p name:=value` for `values`, replacing any given before (rcl
    does not let a later `-p rate:=2.0` replace an earlier `-p rate:=2`)."""
    out: List[str] = []
    i = 0
    while i < len(ros_args):
        if ros_args[i] == '-p' and i + 1 < len(ros_args) and \
                ros_args[i + 1].partition(':=')[0] in values:
            i += 2
            continue
        out.append(ros_args[i])
        i += 1
    for name, value in values.items():
        out += ['-p', f'{name}:={format_param(value)}']
    return out


def run_checks(jobs: List[dict]) -> List[dict]:
    """Problems of every node of `jobs` (the launcher's JSON), as {node, text, origin}."""
    problems: List[dict] = []
    declared_by: Dict[str, Dict[str, object]] = {}
    module_error: Dict[str, str] = {}
    for job in jobs:
        name, module_name = job['name'], job['module']
        if module_name not in declared_by and module_name not in module_error:
            cls, error = _load_class(module_name)
            if cls is None:
                module_error[module_name] = error
            elif module_name in BUILD_WITH_DEFAULTS:
                declared_by[module_name] = _declarations(
                    cls, ['--ros-args', '-r', f'__node:={name}'])[0]
            else:
                declared, error = _declarations(cls, job['ros_args'])
                if error:
                    # built with this node's values it failed: the descriptors of a build
                    # with the defaults tell whether one of the values is to blame
                    declared, _ = _declarations(cls, ['--ros-args', '-r', f'__node:={name}'])
                declared_by[module_name] = declared
                if error:
                    mine = [dict(p, node=name) for p in (_probe(job, declared)
                                                         if declared else [])]
                    if not any('text' in p for p in mine):
                        # no value is out of its declared type or range: build again with
                        # the integers given as doubles, for the class's own checks
                        if mine:
                            error = _declarations(cls, _with_values(job['ros_args'], {
                                p['coerce']: p['value'] for p in mine}))[1]
                        if error:
                            mine.append({'node': name, 'text': error, 'origin': ''})
                    problems += mine
                    continue
        if module_name in module_error:
            problems.append({'node': name, 'text': module_error[module_name], 'origin': ''})
            continue
        problems += [dict(p, node=name) for p in _probe(job, declared_by[module_name])]
    return problems


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    with open(argv[0]) as f:
        jobs = json.load(f)
    problems = run_checks(jobs)
    with open(argv[1], 'w') as f:
        json.dump(problems, f)
    return 0


if __name__ == '__main__':
    sys.exit(main())
