"""The pp graph for a stock ROS 2 Jazzy: `ros2 launch pp_bringup pp.launch.py`.

The twin of `pp launch GRAPH.yaml`: it reads the same graph file at launch time through
`pp_bringup.launch.load_graph` (so the two name the same nodes, parameters and
remappings; a test checks it) and turns each node into a launch_ros `Node` running the
package's console_scripts entry point::

    ros2 launch pp_bringup pp.launch.py graph:=graphs/demo.yaml sim:=false \\
        predictor:=dual_ann rig:=/path/to/my_rig.yaml params_file:=/path/to/mine.yaml

Arguments: `graph` (a path, or relative to config/), `sim` (true/false; empty: as the
graph says), `rig`, `predictor`, `planner`, `params_file`, `record` (a bag folder: adds
the recorder), `check` (true: refuse bad parameters against the nodes' declarations
before starting, as `pp launch` does), `stop_timeout` (seconds from SIGINT to SIGTERM).
Differences from `pp launch` (docs/LAUNCH.md): ros2 launch stops every node at once
(the recorder closes its bag on its SIGINT all the same), and a required node without
respawn shuts the launch down when it exits.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch_ros.actions import Node

from pp_bringup.launch import entry_point, GraphOptions, load_graph

ARGUMENTS = [
    ('graph', 'graphs/demo.yaml', 'graph file (a path, or relative to config/)'),
    ('sim', '', 'true/false: include or drop the simulated world (empty: as the graph)'),
    ('rig', '', 'camera rig file (empty: as the graph)'),
    ('predictor', '', 'predictor.predictor (empty: as the graph)'),
    ('planner', '', 'planner.planner (empty: as the graph)'),
    ('params_file', '', "a ROS 2 parameter file applied after the graph's"),
    ('record', '', 'record a rosbag2 bag into this folder (empty: no recorder)'),
    ('check', 'true', "check the parameters against the nodes' declarations first"),
    ('stop_timeout', '5.0', 'seconds from SIGINT to SIGTERM at shutdown'),
]


def _flag(text: str):
    text = text.strip().lower()
    if text in ('', 'none'):
        return None
    if text not in ('true', 'false', '1', '0'):
        raise ValueError(f'expected true or false, not {text!r}')
    return text in ('true', '1')


def graph_nodes(context, *args, **kwargs):
    """The graph file read at launch time: one launch_ros Node per node spec."""
    conf = context.launch_configurations
    options = GraphOptions(
        sim=_flag(conf.get('sim', '')), rig=conf.get('rig') or None,
        predictor=conf.get('predictor') or None, planner=conf.get('planner') or None,
        params_files=[conf['params_file']] if conf.get('params_file') else [],
        record=conf.get('record') or None)
    specs = load_graph(conf.get('graph', 'graphs/demo.yaml'), None, options)
    if _flag(conf.get('check', 'true')):
        from pp_bringup.graph_check import check_specs
        problems = check_specs(specs, conf.get('graph', ''))
        if problems:
            raise RuntimeError('\n'.join(problems))
    stop_timeout = conf.get('stop_timeout', '5.0')
    nodes = []
    for spec in specs:
        package, executable = entry_point(spec.module)
        extra = {}
        if spec.respawn:
            extra = dict(respawn=True, respawn_delay=spec.respawn_delay,
                         respawn_max_retries=spec.max_respawns)
        elif spec.required:
            extra = dict(on_exit=Shutdown(reason=f'required node {spec.name} exited'))
        nodes.append(Node(
            package=package, executable=executable, name=spec.name,
            namespace=spec.namespace or '',
            parameters=list(spec.params_files) + [dict(spec.parameters)],
            remappings=list(spec.remappings.items()), arguments=list(spec.args),
            output='screen', sigterm_timeout=stop_timeout, sigkill_timeout='3.0', **extra))
    return nodes


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=graph_nodes)])
