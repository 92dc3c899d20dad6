"""The graph of nodes, in one place: which nodes run for which robot, and how they are built.

Every way of running the graph uses this module, so that they cannot drift apart:
``launch/terrain_graph.launch.py`` (one process per node, on a robot with ROS 2 installed),
the ``terrain_graph`` executable (all nodes on one executor in one process), and the in-process
bus of ``legged-terrain demo`` and ``legged-terrain process``.

Which robots exist is told by their description files (:mod:`legged_terrain.description`,
``robots/*.yaml``): a robot is a shipped name or a path to a description. Node names are
``<robot>_<node>`` (``frog_gait_adapter``, ``generic_quadruped_contact_detector``, ...), so that
one parameters file, ``config/graph.yaml``, holds several robots' graphs. A node's parameters
combine, lowest first: the description's (:func:`legged_terrain.description.node_parameters`),
the parameters file, then explicit overrides (``-p`` or ``overrides``).
"""

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
import importlib
import os
from pathlib import Path
import tempfile
from typing import Any

from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
import yaml

from legged_terrain import description as descriptions
from legged_terrain.description import RobotDescription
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
    """The nodes that process one robot's data, and its simulator, from its description.

    Attributes:
        robot: the robot's name (its description's ``name``).
        legs: the robot's leg names.
        simulator: the executable of its simulator source, '' when it has none.
        processing: the processing nodes, upstream first.
        reads_commands: whether the processing reads ``joint_commands`` (FROG-I's position
            errors); a robot without commands does not.
        description: the validated description the graph was made from.
    """

    robot: str
    legs: tuple[str, ...]
    simulator: str
    processing: tuple[str, ...]
    reads_commands: bool = False
    description: RobotDescription | None = None

    def source_topics(self) -> tuple[str, ...]:
        """Return the source topics the processing nodes read (absolute names)."""
        if self.description is not None:
            d = self.description
            commands = (d.joint_commands,) if self.reads_commands else ()
            positions = tuple(leg.penetration.topic for leg in d.legs if leg.penetration.topic)
            return (d.joint_states, *commands, *(leg.force.topic for leg in d.legs), *positions)
        commands = ('/joint_commands',) if self.reads_commands else ()
        return ('/joint_states', *commands, *(f'/{leg}/foot_wrench' for leg in self.legs))

    def parameters(self, executable: str) -> dict[str, Any]:
        """Return the description's parameters of one node (the lowest layer)."""
        if self.description is None:
            return {}
        return descriptions.node_parameters(self.description).get(executable, {})

    def remappings(self) -> list[tuple[str, str]]:
        """Return the (node topic, robot topic) remappings of the processing nodes."""
        return [] if self.description is None else descriptions.remappings(self.description)


SIMULATED_LEGS = {'hade_simulator': ('hade',), 'frog_simulator': ('rf', 'lf', 'rh', 'lh')}
"""The legs whose topics each simulator publishes (``<leg>/foot_wrench``, its joints)."""


def graph_of(description: RobotDescription) -> RobotGraph:
    """Return the graph that runs a description's robot.

    Raises:
        DescriptionError: a field names a simulator that does not exist, or a sensor this
            version's nodes cannot read.
    """
    if description.simulator and description.simulator not in NODES:
        raise description.error('simulator', f'unknown executable {description.simulator!r}')
    simulated = SIMULATED_LEGS.get(description.simulator)
    if simulated is not None and set(simulated) != set(description.leg_names):
        # The graph would wait on topics the simulator never publishes.
        raise description.error('simulator', f'{description.simulator} simulates the legs '
                                f'{", ".join(simulated)}, the description has '
                                f'{", ".join(description.leg_names)}')
    problems = descriptions.unsupported(description)
    if problems:
        raise description.error(*problems[0].split(': ', 1))
    processing = descriptions.processing_nodes(description)
    return RobotGraph(description.name, description.leg_names, description.simulator,
                      processing, reads_commands=bool(description.joint_commands)
                      and 'feature_extractor' in processing, description=description)


def shipped_robots() -> dict[str, RobotGraph]:
    """Return the graphs of the shipped descriptions (``robots/*.yaml``), by name."""
    graphs = {}
    for name in descriptions.shipped_names():
        spec = graph_of(descriptions.load_description(name))
        graphs[spec.robot] = spec
    return graphs


ROBOTS: dict[str, RobotGraph] = shipped_robots()

SOURCES = ('simulator', 'bag', 'hardware', 'none')
# A default must name one shipped description: the one the nodes' own defaults describe.
DEFAULT_ROBOT = 'hade'
"""The robot of ``terrain_graph`` and the launch file when none is given (as before)."""


def robot_graph(robot: 'str | os.PathLike[str] | RobotGraph') -> RobotGraph:
    """Return the graph of ``robot``: a shipped name, a description file, or a graph.

    Raises:
        ValueError (DescriptionError): an unknown name, a missing file or a bad field, in one
            line naming the file and the field.
    """
    if isinstance(robot, RobotGraph):
        return robot
    text = os.fspath(robot)
    if not descriptions.is_path(text) and text in ROBOTS:
        return ROBOTS[text]
    return graph_of(descriptions.load_description(text))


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


def source_executable(robot: 'str | RobotGraph', source: str) -> str | None:
    """Return the executable that feeds ``robot``'s graph for ``source``, None for 'none'."""
    if source not in SOURCES:
        raise ValueError(f'unknown source {source!r}: expected one of {", ".join(SOURCES)}')
    spec = robot_graph(robot)
    if source == 'simulator' and not spec.simulator:
        raise ValueError(f'robot {spec.robot} has no simulator (its description has no '
                         "'simulator' field): use source bag, hardware or none")
    if source == 'hardware':
        from legged_terrain.sources.telemetry import LAYOUTS
        if spec.robot not in LAYOUTS:
            raise ValueError(f'robot {spec.robot} has no telemetry layout for the hardware '
                             'driver (docs/telemetry_protocol.md): run its own ROS driver and '
                             'use source none')
    return {'simulator': spec.simulator, 'bag': 'bag_replay',
            'hardware': 'hardware_driver', 'none': None}[source]


def build_node(robot: 'str | RobotGraph', executable: str, *, context: Context | None = None,
               params_file: str | os.PathLike[str] | None = None,
               overrides: Mapping[str, Any] | None = None,
               name: str | None = None) -> Node:
    """Construct one node of ``robot``'s graph, named ``<robot>_<executable>``.

    Args:
        robot: a shipped robot's name, a description file, or a :class:`RobotGraph`.
        executable: a key of :data:`NODES`.
        context: the rclpy context (default: the global one).
        params_file: a ROS parameters file (default: :func:`default_params_file`); its
            section for the node's name applies over the description's parameters.
        overrides: parameter values that take precedence over the file.
        name: the node's name, when not ``<robot>_<executable>``.

    Raises:
        ValueError: for an unknown robot or node, a missing parameters file, or a node whose
            parameters are invalid (the node's own error).
    """
    spec = robot_graph(robot)
    if executable not in NODES:
        raise ValueError(f'unknown node {executable!r}: expected one of {sorted(NODES)}')
    params = Path(params_file) if params_file is not None else default_params_file()
    if not params.is_file():
        raise ValueError(f'parameters file {params} does not exist')
    check_params_file(params)  # rcl would raise on a file that is not YAML, or ignore it
    full_name = name or node_name(spec.robot, executable)
    cli_args = ['--ros-args', '-r', f'__node:={full_name}']
    if executable in spec.processing:
        for topic, target in spec.remappings():
            cli_args += ['-r', f'{topic}:={target}']
    parameter_overrides = [Parameter(key, value=value) for key, value in (overrides or {}).items()]
    base = spec.parameters(executable)
    with tempfile.TemporaryDirectory(prefix='legged_terrain_robot_') as folder:
        if base:  # the description's parameters, below the parameters file (read first)
            base_file = Path(folder) / 'description.yaml'
            base_file.write_text(yaml.safe_dump({full_name: {'ros__parameters': base}}),
                                 encoding='utf-8')
            cli_args += ['--params-file', str(base_file)]
        cli_args += ['--params-file', str(params)]
        try:
            return NODES[executable].load()(context=context, cli_args=cli_args,
                                            parameter_overrides=parameter_overrides)
        except ParameterException as error:
            # rclpy's own (a value of the wrong type for a parameter rclpy declares itself,
            # such as use_sim_time), which derives from no ValueError
            raise ValueError(f'node {full_name}: invalid parameter: '
                             f'{" ".join(str(error).split())}') from None


def build_processing(robot: 'str | RobotGraph', *, context: Context | None = None,
                     params_file: str | os.PathLike[str] | None = None,
                     overrides: Mapping[str, Mapping[str, Any]] | None = None,
                     only: Iterable[str] | None = None) -> list[Node]:
    """Construct the processing nodes of ``robot``'s graph (upstream first).

    ``overrides`` maps an executable name to parameter values for that node; ``only`` limits
    the nodes built. A node that fails to build destroys the ones built before it.
    """
    wanted = set(only) if only is not None else None
    spec = robot_graph(robot)
    nodes: list[Node] = []
    try:
        for executable in spec.processing:
            if wanted is not None and executable not in wanted:
                continue
            nodes.append(build_node(spec, executable, context=context, params_file=params_file,
                                    overrides=(overrides or {}).get(executable)))
    except BaseException:
        for node in nodes:
            node.destroy_node()
        raise
    return nodes


def check_params_used(nodes: Sequence[Node], params_file: str | os.PathLike[str]) -> None:
    """Raise ValueError unless every value of ``params_file`` meant for ``nodes`` applies.

    rcl silently skips a section that names no node and a parameter its node does not declare:
    a misspelt node or parameter name would leave the value the user set unused. And a node
    built with two parameters files (the description's, then this one: :func:`build_node`)
    keeps the first file's value where this one's is of another type (``threshold_sigma:
    abc``), without a word. Refused, in one line: a file none of whose sections names a node of
    ``nodes`` (wildcard sections such as ``/**`` and namespaced ones apply to nodes of every
    graph and are not judged), a parameter, in a node's own section, that the node does not
    declare, and one whose value the node does not hold.
    """
    document = descriptions.read_yaml(Path(params_file).read_text(encoding='utf-8')) or {}
    by_name = {node.get_name(): node for node in nodes}
    plain = {str(name).lstrip('/'): body for name, body in document.items()
             if isinstance(body, dict) and 'ros__parameters' in body and '*' not in str(name)
             and '/' not in str(name).lstrip('/')}
    if plain and len(plain) == len(document) and not set(plain) & set(by_name):
        raise ValueError(f'parameters file {params_file}: none of its sections '
                         f'({", ".join(sorted(plain))}) names a node of this graph '
                         f'({", ".join(by_name)}): none of its values would be used')
    for name, body in plain.items():
        node = by_name.get(name)
        if node is None:
            continue
        unknown = sorted(key for key in body['ros__parameters'] or {}
                         if not node.has_parameter(str(key)))
        if unknown:
            raise ValueError(f'parameters file {params_file}: node {name} has no parameter '
                             f'{", ".join(unknown)} (misspelt?): it would be ignored')
        for key, value in (body['ros__parameters'] or {}).items():
            held, wanted = _plain(node.get_parameter(str(key)).value), _plain(value)
            if _same_value(held, wanted):
                continue
            if wanted == []:
                why = 'an empty list has no type, rcl drops it'
            elif isinstance(held, type(wanted)):
                why = 'set again after the file: by the command line?'
            else:
                why = 'of the wrong type?'
            raise ValueError(f'parameters file {params_file}: {name}.{key}: {wanted!r} '
                             f'does not apply ({why}); the node has {held!r}')


def _plain(value: Any) -> Any:
    """Return a parameter value as YAML gives it: an array as a list."""
    return value if isinstance(value, (str, bytes)) or not hasattr(value, '__len__') else (
        list(value))


def _same_value(held: Any, wanted: Any) -> bool:
    """Return True when a node's parameter value (:func:`_plain`) is the one a file set."""
    if isinstance(held, list) and isinstance(wanted, list):
        return len(held) == len(wanted) and all(map(_same_value, held, wanted))
    if isinstance(held, float) and isinstance(wanted, float) and held != held:
        return wanted != wanted          # NaN set, NaN held
    if held != wanted:
        return False
    # 1 == 1.0 == True in Python: the types must agree too (an integer may be a double's value)
    return type(held) is type(wanted) or (type(held) is float and type(wanted) is int)


@dataclass(frozen=True)
class PlannedProcess:
    """One process of the graph as the launch file starts it."""

    executable: str
    name: str
    parameters: dict[str, Any]
    description_parameters: dict[str, Any] = field(default_factory=dict)
    remappings: tuple[tuple[str, str], ...] = ()

    def description_file(self, folder: str | os.PathLike[str]) -> Path | None:
        """Write the description's parameters of this process into ``folder``; None if none."""
        if not self.description_parameters:
            return None
        path = Path(folder) / f'{self.name}.description.yaml'
        path.write_text(yaml.safe_dump({self.name: {
            'ros__parameters': self.description_parameters}}), encoding='utf-8')
        return path

    def ros_args(self, params_file: str | os.PathLike[str],
                 description_file: str | os.PathLike[str] | None = None) -> list[str]:
        """Return the command-line ROS arguments that start this process like the launch file.

        ``description_file`` (from :meth:`description_file`) is read before ``params_file``.
        """
        args = ['--ros-args', '-r', f'__node:={self.name}']
        for topic, target in self.remappings:
            args += ['-r', f'{topic}:={target}']
        if description_file is not None:
            args += ['--params-file', str(description_file)]
        args += ['--params-file', str(params_file)]
        for key, value in self.parameters.items():
            args += ['-p', f'{key}:={value}']
        return args


def launch_plan(robot: 'str | RobotGraph', source: str, bag: str = '') -> list[PlannedProcess]:
    """Return the processes of ``robot``'s graph fed by ``source``, source first.

    The launch file starts exactly these, one process each, with the parameters file and the
    extra parameters given here (the bag to replay, the robot of the hardware driver).
    """
    plan: list[PlannedProcess] = []
    spec = robot_graph(robot)
    executable = source_executable(spec, source)
    if bag and executable != 'bag_replay':
        raise ValueError(f'bag {bag} is replayed only with source bag, not source {source}')
    if executable is not None:
        extra: dict[str, Any] = {}
        if executable == 'bag_replay':
            if not bag:
                raise ValueError('source bag needs a bag path')
            # Wait only for the topics this graph reads (a HADE bag's joint_commands has no
            # reader here, and would hold the start for subscriber_timeout_s).
            extra = {'bag': bag, 'wait_topics': list(spec.source_topics())}
        elif executable == 'hardware_driver':
            extra = {'robot': spec.robot}
        plan.append(PlannedProcess(executable, node_name(spec.robot, executable), extra))
    for executable in spec.processing:
        plan.append(PlannedProcess(executable, node_name(spec.robot, executable), {},
                                   spec.parameters(executable), tuple(spec.remappings())))
    return plan


def destroy(nodes: Sequence[Node]) -> None:
    """Destroy nodes, downstream first."""
    for node in reversed(nodes):
        node.destroy_node()


__all__ = ['DEFAULT_ROBOT', 'NODES', 'ROBOTS', 'SOURCES', 'NodeSpec', 'PlannedProcess',
           'RobotGraph',
           'build_node', 'build_processing', 'check_params_used', 'default_params_file', 'destroy',
           'graph_of',
           'launch_plan', 'node_name', 'robot_graph', 'shipped_robots', 'source_executable']
