"""terrain_graph: the whole graph of one robot in one process, every node on one executor.

For small computers, and to try the graph without a launch system::

    ros2 run legged_terrain terrain_graph --robot frog --source simulator
    ros2 run legged_terrain terrain_graph --robot hade --source bag --bag bags/hade_box
    ros2 run legged_terrain terrain_graph --robot hade --source none   # another process feeds it

Options (before ``--ros-args``): ``--robot {hade,frog}`` (default hade), ``--source
{simulator,bag,hardware,none}`` (default simulator), ``--bag PATH`` (with ``--source bag``),
``--params-file FILE`` (default: the installed ``config/graph.yaml``). The nodes are those of
:mod:`legged_terrain.graph`, named ``<robot>_<node>``, and talk over DDS as separate processes
would (intra-process in rclpy is not used, so what this process publishes is seen by others).
A hardware driver configures and activates itself at start (its ``autostart`` parameter).
"""

import argparse
import sys

from rclpy.utilities import remove_ros_args

from legged_terrain import graph
from legged_terrain.ros import node_main


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='terrain_graph', description=__doc__.split('\n')[0])
    parser.add_argument('--robot', choices=sorted(graph.ROBOTS), default='hade')
    parser.add_argument('--source', choices=graph.SOURCES, default='simulator')
    parser.add_argument('--bag', help='bag to replay with --source bag')
    parser.add_argument('--params-file', help='ROS parameters file (default: config/graph.yaml)')
    args = parser.parse_args(argv)
    if args.source == 'bag' and not args.bag:
        parser.error('--source bag needs --bag PATH')
    return args


def build(args: argparse.Namespace, context=None) -> list:
    """Build the source (if any) and the processing nodes; return them, source first."""
    nodes = []
    source = graph.source_executable(args.robot, args.source)
    if source is not None:
        overrides = {'bag': args.bag} if source == 'bag_replay' else None
        if source == 'hardware_driver':
            overrides = {'robot': args.robot}
        nodes.append(graph.build_node(args.robot, source, context=context,
                                      params_file=args.params_file, overrides=overrides))
    try:
        nodes += graph.build_processing(args.robot, context=context,
                                        params_file=args.params_file)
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
        nodes[-1].get_logger().info(f'graph of {options.robot} running: {names}')
        return nodes

    return node_main.run_node(factory, args)


if __name__ == '__main__':
    sys.exit(main())
