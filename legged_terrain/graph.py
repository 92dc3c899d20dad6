"""The graph of nodes, in one place: which nodes run for which robot, and how they are built.

Every way of running the graph uses this module, so that they cannot drift apart:
``launch/terrain_graph.launch.py`` (one process per node, on a robot with ROS 2 installed),
the ``terrain_graph`` executable (all nodes on one executor in one process), and the in-process
bus of ``legged-terrain demo`` and ``legged-terrain process``.

Node names are ``<robot>_<node>`` (``hade_contact_detector``, ``frog_gait_adapter``, ...), so
that one parameters file, ``config/graph.yaml``, holds both robots' graphs.
"""

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import importlib
import os
from pathlib import Path
from typing import Any

from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from legged_terrain.ros.node_main import check_params_file

PACKAGE = 'legged_terrain'
SOURCE_TREE = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: its executable name and where its class lives."""

    name: str
    module: str
    class_name: str

    def load(self) -> type[Node]:
        """Import and return the node class."""
        return getattr(importlib.import_module(self.module), self.class_name)


NODES: dict[str, NodeSpec] = {spec.name: spec for spec in (
    NodeSpec('hade_simulator', 'hade_impedance.nodes.hade_simulator', 'HadeSimulatorNode'),
    NodeSpec('frog_simulator', 'frog_terrain.nodes.frog_simulator', 'FrogSimulatorNode'),
    NodeSpec('bag_replay', 'legged_terrain.sources.bag_replay', 'BagReplay'),
    NodeSpec('hardware_driver', 'legged_terrain.sources.hardware_driver', 'HardwareDriver'),
    NodeSpec('contact_detector', 'hade_impedance.nodes.contact_detector',
             'ContactDetectorNode'),
    NodeSpec('impedance_estimator', 'hade_impedance.nodes.impedance_estimator',
             'ImpedanceEstimatorNode'),
    NodeSpec('feature_extractor', 'frog_terrain.nodes.feature_extractor',
             'FeatureExtractorNode'),
    NodeSpec('substrate_classifier', 'frog_terrain.nodes.substrate_classifier',
             'SubstrateClassifierNode'),
    NodeSpec('gait_adapter', 'legged_terrain.gait.nodes.gait_adapter', 'GaitAdapter'),
)}


@dataclass(frozen=True)
class RobotGraph:
    """The nodes that process one robot's data, and its simulator.

    Attributes:
        robot: 'hade' or 'frog'.
        legs: the robot's leg names.
        simulator: the executable of its simulator source.
        processing: the processing nodes, upstream first.
        reads_commands: whether the processing reads ``joint_commands`` (FROG-I's position
            errors); HADE's does not.
    """

    robot: str
    legs: tuple[str, ...]
    simulator: str
    processing: tuple[str, ...]
    reads_commands: bool = False

    def source_topics(self) -> tuple[str, ...]:
        """Return the source topics the processing nodes read (absolute names)."""
        commands = ('/joint_commands',) if self.reads_commands else ()
        return ('/joint_states', *commands, *(f'/{leg}/foot_wrench' for leg in self.legs))


ROBOTS: dict[str, RobotGraph] = {
    'hade': RobotGraph('hade', ('hade',), 'hade_simulator',
                       ('contact_detector', 'impedance_estimator', 'gait_adapter')),
    'frog': RobotGraph('frog', ('rf', 'lf', 'rh', 'lh'), 'frog_simulator',
                       ('contact_detector', 'feature_extractor', 'substrate_classifier',
                        'gait_adapter'), reads_commands=True),
}

SOURCES = ('simulator', 'bag', 'hardware', 'none')


def robot_graph(robot: str) -> RobotGraph:
    """Return the graph of ``robot``, or raise ValueError naming the known robots."""
    try:
        return ROBOTS[robot]
    except KeyError:
        raise ValueError(f'unknown robot {robot!r}: expected one of {sorted(ROBOTS)}') from None


def node_name(robot: str, executable: str) -> str:
    """Return the graph's name of a node: ``<robot>_<executable>`` (simulators keep theirs)."""
    if executable.startswith(f'{robot}_'):
        return executable
    return f'{robot}_{executable}'


def default_params_file() -> Path:
    """Return config/graph.yaml: the installed copy when the package is installed, else ours."""
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
        try:
            installed = Path(get_package_share_directory(PACKAGE)) / 'config' / 'graph.yaml'
            if installed.is_file():
                return installed
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return SOURCE_TREE / 'config' / 'graph.yaml'


def source_executable(robot: str, source: str) -> str | None:
    """Return the executable that feeds ``robot``'s graph for ``source``, None for 'none'."""
    if source not in SOURCES:
        raise ValueError(f'unknown source {source!r}: expected one of {", ".join(SOURCES)}')
    return {'simulator': robot_graph(robot).simulator, 'bag': 'bag_replay',
            'hardware': 'hardware_driver', 'none': None}[source]


def build_node(robot: str, executable: str, *, context: Context | None = None,
               params_file: str | os.PathLike[str] | None = None,
               overrides: Mapping[str, Any] | None = None,
               name: str | None = None) -> Node:
    """Construct one node of ``robot``'s graph, named ``<robot>_<executable>``.

    Args:
        robot: 'hade' or 'frog'.
        executable: a key of :data:`NODES`.
        context: the rclpy context (default: the global one).
        params_file: a ROS parameters file (default: :func:`default_params_file`); its
            section for the node's name applies.
        overrides: parameter values that take precedence over the file.
        name: the node's name, when not ``<robot>_<executable>``.

    Raises:
        ValueError: for an unknown robot or node, a missing parameters file, or a node whose
            parameters are invalid (the node's own error).
    """
    robot_graph(robot)
    if executable not in NODES:
        raise ValueError(f'unknown node {executable!r}: expected one of {sorted(NODES)}')
    params = Path(params_file) if params_file is not None else default_params_file()
    if not params.is_file():
        raise ValueError(f'parameters file {params} does not exist')
    check_params_file(params)  # rcl would raise on a file that is not YAML, or ignore it
    cli_args = ['--ros-args', '-r', f'__node:={name or node_name(robot, executable)}',
                '--params-file', str(params)]
    parameter_overrides = [Parameter(key, value=value) for key, value in (overrides or {}).items()]
    return NODES[executable].load()(context=context, cli_args=cli_args,
                                    parameter_overrides=parameter_overrides)


def build_processing(robot: str, *, context: Context | None = None,
                     params_file: str | os.PathLike[str] | None = None,
                     overrides: Mapping[str, Mapping[str, Any]] | None = None,
                     only: Iterable[str] | None = None) -> list[Node]:
    """Construct the processing nodes of ``robot``'s graph (upstream first).

    ``overrides`` maps an executable name to parameter values for that node; ``only`` limits
    the nodes built. A node that fails to build destroys the ones built before it.
    """
    wanted = set(only) if only is not None else None
    nodes: list[Node] = []
    try:
        for executable in robot_graph(robot).processing:
            if wanted is not None and executable not in wanted:
                continue
            nodes.append(build_node(robot, executable, context=context, params_file=params_file,
                                    overrides=(overrides or {}).get(executable)))
    except BaseException:
        for node in nodes:
            node.destroy_node()
        raise
    return nodes


@dataclass(frozen=True)
class PlannedProcess:
    """One process of the graph as the launch file starts it."""

    executable: str
    name: str
    parameters: dict[str, Any]

    def ros_args(self, params_file: str | os.PathLike[str]) -> list[str]:
        """Return the command-line ROS arguments that start this process like the launch file."""
        args = ['--ros-args', '-r', f'__node:={self.name}', '--params-file', str(params_file)]
        for key, value in self.parameters.items():
            args += ['-p', f'{key}:={value}']
        return args


def launch_plan(robot: str, source: str, bag: str = '') -> list[PlannedProcess]:
    """Return the processes of ``robot``'s graph fed by ``source``, source first.

    The launch file starts exactly these, one process each, with the parameters file and the
    extra parameters given here (the bag to replay, the robot of the hardware driver).
    """
    plan: list[PlannedProcess] = []
    executable = source_executable(robot, source)
    if executable is not None:
        extra: dict[str, Any] = {}
        if executable == 'bag_replay':
            if not bag:
                raise ValueError('source bag needs a bag path')
            # Wait only for the topics this graph reads (a HADE bag's joint_commands has no
            # reader here, and would hold the start for subscriber_timeout_s).
            extra = {'bag': bag, 'wait_topics': list(robot_graph(robot).source_topics())}
        elif executable == 'hardware_driver':
            extra = {'robot': robot}
        plan.append(PlannedProcess(executable, node_name(robot, executable), extra))
    for executable in robot_graph(robot).processing:
        plan.append(PlannedProcess(executable, node_name(robot, executable), {}))
    return plan


def destroy(nodes: Sequence[Node]) -> None:
    """Destroy nodes, downstream first."""
    for node in reversed(nodes):
        node.destroy_node()


__all__ = ['NODES', 'ROBOTS', 'SOURCES', 'NodeSpec', 'PlannedProcess', 'RobotGraph',
           'build_node', 'build_processing', 'default_params_file', 'destroy', 'launch_plan',
           'node_name', 'robot_graph', 'source_executable']
