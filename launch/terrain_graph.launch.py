"""Launch the terrain graph of one robot, every node in its own process (ROS 2 Jazzy).

    ros2 launch legged_terrain terrain_graph.launch.py robot:=frog source:=simulator
    ros2 launch legged_terrain terrain_graph.launch.py robot:=hade source:=bag bag:=/path/bag
    ros2 launch legged_terrain terrain_graph.launch.py robot:=hade source:=hardware
    ros2 launch legged_terrain terrain_graph.launch.py robot:=/path/my_robot.yaml source:=none

Arguments: ``robot`` (a shipped robot's name: see ``robots/``, or the path of a robot
description file, docs/robot_description.md), ``source`` (simulator, bag, hardware, none),
``bag`` (with source:=bag), ``params_file`` (default: the installed config/graph.yaml).
Which processes start is decided by ``legged_terrain.graph.launch_plan``, the same description
of the graph that ``terrain_graph`` and ``legged-terrain process`` use. Each processing node
gets, lowest first, the robot description's parameters, the parameters file, then the launch
plan's own.

When the source process exits (the bag replayed to its end, a simulator's run over, a hardware
driver that failed), the whole launch shuts down: the processing nodes are stopped too instead
of waiting for data that will not come. The bag replay is started with ``exit_when_done``.
"""

from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from legged_terrain import graph


def _processes(context):
    robot = LaunchConfiguration('robot').perform(context)
    source = LaunchConfiguration('source').perform(context)
    bag = LaunchConfiguration('bag').perform(context)
    params_file = LaunchConfiguration('params_file').perform(context) or str(
        graph.default_params_file())
    spec = graph.robot_graph(robot)  # a name or a description file; one-line error otherwise
    source_executable = graph.source_executable(spec, source)
    nodes = []
    for process in graph.launch_plan(robot, source, bag):
        parameters = [params_file, process.parameters]
        if process.description_parameters:
            parameters.insert(0, process.description_parameters)
        on_exit = None
        if process.executable == source_executable:
            # The source's exit ends the launch (issue 19): Shutdown stops every process.
            on_exit = [Shutdown(reason=f'source {process.name} exited')]
            if source_executable == 'bag_replay':
                parameters.append({'exit_when_done': True})
        nodes.append(Node(package='legged_terrain', executable=process.executable,
                          name=process.name, parameters=parameters,
                          remappings=list(process.remappings), output='screen',
                          emulate_tty=True, on_exit=on_exit))
    return nodes


def generate_launch_description():
    """Declare the arguments and start the processes of the chosen robot and source."""
    return LaunchDescription([
        DeclareLaunchArgument('robot', default_value=graph.DEFAULT_ROBOT,
                              description='robot whose graph runs: a shipped name '
                                          f'({", ".join(sorted(graph.ROBOTS))}) or the path of '
                                          'a robot description .yaml'),
        DeclareLaunchArgument('source', default_value='simulator', choices=list(graph.SOURCES),
                              description='what feeds the graph'),
        DeclareLaunchArgument('bag', default_value='', description='bag for source:=bag'),
        DeclareLaunchArgument('params_file', default_value='',
                              description='ROS parameters file (default config/graph.yaml)'),
        OpaqueFunction(function=_processes),
    ])
