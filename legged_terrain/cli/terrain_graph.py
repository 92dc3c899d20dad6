"""terrain_graph: the whole graph of one robot in one process, every node on one executor.

For small computers, and to try the graph without a launch system::

    ros2 run legged_terrain terrain_graph --robot frog --source simulator
    ros2 run legged_terrain terrain_graph --robot hade --source bag --bag bags/hade_box
    ros2 run legged_terrain terrain_graph --robot hade --source none   # another process feeds it
    ros2 run legged_terrain terrain_graph --robot my_robot.yaml --source bag --bag my_bag

Options (before ``--ros-args``): ``--robot NAME|PATH.yaml`` (a shipped robot of ``robots/`` or a
robot description file, docs/robot_description.md; default ``graph.DEFAULT_ROBOT``), ``--source
{simulator,bag,hardware,none}`` (default simulator; bag when ``--bag`` is given), ``--bag PATH``
(the bag to replay; with another ``--source`` it is refused, not ignored),
``--params-file FILE`` (default: the installed ``config/graph.yaml``). The nodes are those of
:mod:`legged_terrain.graph`, named ``<robot>_<node>``, and talk over DDS as separate processes
would (intra-process in rclpy is not used, so what this process publishes is seen by others).
A hardware driver configures and activates itself at start (its ``autostart`` parameter).
"""

import argparse
import sys

from rclpy.utilities import remove_ros_args

from legged_terrain import graph
from legged_terrain.cli.checks import load_robot, one_line
from legged_terrain.ros import node_main


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='terrain_graph', description=__doc__.split('\n')[0])
    parser.add_argument('--robot', default=graph.DEFAULT_ROBOT, metavar='NAME|PATH.yaml',
                        help=f'a shipped robot ({", ".join(sorted(graph.ROBOTS))}) or a robot '
                             f'description file (default {graph.DEFAULT_ROBOT})')
    parser.add_argument('--source', choices=graph.SOURCES,
                        help='where the data comes from (default: simulator, or bag with --bag)')
    parser.add_argument('--bag', help='bag to replay (implies --source bag)')
    parser.add_argument('--params-file', help='ROS parameters file (default: config/graph.yaml)')
    args = parser.parse_args(argv)
    if args.source is None:
        args.source = 'bag' if args.bag else 'simulator'
    if args.source == 'bag' and not args.bag:
        parser.error('--source bag needs --bag PATH')
    if args.bag and args.source != 'bag':
        # The graph would run on the other source while the user reads its output as the bag's.
        parser.error(f'--bag is replayed only with --source bag, not --source {args.source}')
    try:
        args.graph = load_robot(args.robot, 'terrain_graph')
        graph.source_executable(args.graph, args.source)
    except ValueError as error:
        parser.exit(1, f'terrain_graph: error: {one_line(error)}\n')
    return args


def build(args: argparse.Namespace, context=None) -> list:
    """Build the source (if any) and the processing nodes; return them, source first."""
    nodes = []
    spec = getattr(args, 'graph', None) or graph.robot_graph(args.robot)
    source = graph.source_executable(spec, args.source)
    if source is not None:
        overrides = {'bag': args.bag} if source == 'bag_replay' else None
        if source == 'hardware_driver':
            overrides = {'robot': spec.robot}
        nodes.append(graph.build_node(spec, source, context=context,
                                      params_file=args.params_file, overrides=overrides))
    try:
        feet = [t for t in spec.source_topics() if t.endswith('/foot_wrench')]
        if source == 'bag_replay' and feet and not set(feet) & set(nodes[0].bag_topics):
            # a bag of another robot: every sample would be a dropped one, as in process
            raise ValueError(f"the bag has none of robot {spec.robot}'s foot force topics "
                             f'({", ".join(feet)}): is it the right --robot?')
        nodes += graph.build_processing(spec, context=context, params_file=args.params_file)
        if args.params_file is not None:   # the user's file: a value it sets must apply
            graph.check_params_used(nodes, args.params_file)
    except BaseException:
        graph.destroy(nodes)
        raise
    return nodes


def main(args=None) -> int:
    """Run the whole graph of one robot in this process until interrupted."""
    argv = remove_ros_args(args if args is not None else sys.argv)[1:]
    options = _parse(argv)

    def factory() -> list:
        nodes = build(options)
        names = ', '.join(node.get_name() for node in nodes)
        nodes[-1].get_logger().info(f'graph of {options.graph.robot} running: {names}')
        return nodes

    return node_main.run_node(factory, args)


if __name__ == '__main__':
    sys.exit(main())
