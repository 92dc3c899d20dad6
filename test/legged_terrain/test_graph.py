"""The graph runs both ways: one process per node (as the launch file starts it) and all nodes
in one process (terrain_graph), with one parameters file; both give impedance estimates over
real DDS."""

import ast
import os
from pathlib import Path
import subprocess
import time

import pytest
from support.processes import stop_processes
import yaml

from legged_terrain import graph
from legged_terrain.sources.telemetry import LAYOUTS

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
PARAMS = ROOT / 'config' / 'graph.yaml'


def _executable(name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix('legged_terrain')) / 'lib' / 'legged_terrain' / name)


@pytest.mark.parametrize('robot', sorted(graph.ROBOTS))
@pytest.mark.parametrize('source', graph.SOURCES)
def test_launch_plan_names_known_executables_with_parameter_sections(robot, source):
    sections = yaml.safe_load(PARAMS.read_text())
    if source == 'simulator' and not graph.ROBOTS[robot].simulator:
        with pytest.raises(ValueError, match='has no simulator'):
            graph.launch_plan(robot, source)
        return
    if source == 'hardware' and robot not in LAYOUTS:
        with pytest.raises(ValueError, match='has no telemetry layout for the hardware driver'):
            graph.launch_plan(robot, source)
        return
    plan = graph.launch_plan(robot, source, bag='/some/bag' if source == 'bag' else '')
    executables = [process.executable for process in plan]
    assert executables[-len(graph.ROBOTS[robot].processing):] == list(
        graph.ROBOTS[robot].processing)
    for process in plan:
        assert Path(_executable(process.executable)).is_file(), process.executable
        if process.executable not in ('bag_replay', 'hardware_driver'):
            # parameters from config/graph.yaml or from the robot's description
            assert process.name in sections or process.description_parameters, process.name
    if source == 'bag':   # the replay waits for readers only on the topics this graph reads
        legs = [f'/{leg}/foot_wrench' for leg in graph.ROBOTS[robot].legs]
        commands = ['/joint_commands'] if graph.ROBOTS[robot].reads_commands else []
        assert plan[0].parameters == {'bag': '/some/bag',
                                      'wait_topics': ['/joint_states', *commands, *legs]}
    with pytest.raises(ValueError):
        graph.launch_plan(robot, 'bag', bag='')
    if source != 'bag':   # issue 19: the bag was ignored, the graph ran on the other source
        with pytest.raises(ValueError, match=f'only with source bag, not source {source}'):
            graph.launch_plan(robot, source, bag='/some/bag')


def test_unknown_robot_and_source_are_refused():
    with pytest.raises(ValueError, match='unknown robot'):
        graph.launch_plan('spot', 'simulator')
    with pytest.raises(ValueError, match='unknown source'):
        graph.launch_plan('hade', 'camera')


def test_launch_file_starts_the_plan():
    """No launch system on this machine: check the file's structure instead of running it."""
    source = (ROOT / 'launch' / 'terrain_graph.launch.py').read_text()
    tree = ast.parse(source)
    functions = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
    assert 'generate_launch_description' in functions
    assert 'graph.launch_plan(robot, source, bag)' in source
    for argument in ('robot', 'source', 'bag', 'params_file'):
        assert f"DeclareLaunchArgument('{argument}'" in source


def _wait_for_final_impedance(context, timeout_s: float) -> list:
    from legged_terrain_msgs.msg import ImpedanceEstimate
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from legged_terrain.ros import qos

    node = rclpy.create_node('lt_graph_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    finals = []
    node.create_subscription(ImpedanceEstimate, 'hade/impedance',
                             lambda m: finals.append(m) if m.status == m.STATUS_FINAL else None,
                             qos.EVENTS)
    deadline = time.monotonic() + timeout_s
    while not finals and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    executor.shutdown()
    node.destroy_node()
    return finals


def _stop(processes) -> list[tuple[str, int, str]]:
    results = stop_processes([process for _, process in processes])
    return [(name, code, stderr) for (name, _), (code, _, stderr)
            in zip(processes, results, strict=True)]


def test_terrain_graph_runs_every_node_in_one_process(rclpy_context, tmp_path):
    # One Python process cannot carry the 2 kHz stream through every node in real time on a
    # loaded 2-core machine (lost samples are rejected, never estimated): run message time at
    # 0.3 of wall time. Estimates do not depend on the rate.
    sections = yaml.safe_load(PARAMS.read_text())
    sections['hade_simulator']['ros__parameters'].update(
        ground='rigid', start_delay_s=3.0, real_time_factor=0.3)
    params = tmp_path / 'graph.yaml'
    params.write_text(yaml.safe_dump(sections))
    process = subprocess.Popen(
        [_executable('terrain_graph'), '--robot', 'hade', '--source', 'simulator',
         '--params-file', str(params)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        finals = _wait_for_final_impedance(rclpy_context, 60.0)
    finally:
        (_, code, stderr), = _stop([('terrain_graph', process)])
    assert finals, f'no FINAL impedance estimate from terrain_graph: {stderr}'
    assert finals[0].stiffness_n_per_m == pytest.approx(2918.4, rel=0.03)
    assert code == 0, stderr


def test_terrain_graph_refuses_bad_options():
    result = subprocess.run([_executable('terrain_graph'), '--source', 'bag'],
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 2
    assert '--source bag needs --bag' in result.stderr


def test_one_process_per_node_as_launched_identifies_the_box_and_a_node_restarts(
        rclpy_context):
    # One process per node as launched: its first FINAL estimate is the box's. Then the
    # impedance estimator is stopped and started again while the simulator, the contact
    # detector and the gait adapter keep running. The new process identifies the next
    # contacts as the first did, whatever phase of the step it started in; the others never
    # notice. (One launch for both claims: a launch costs a simulated step of 10 s.)
    from legged_terrain_msgs.msg import GaitParameters, ImpedanceEstimate
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from legged_terrain.ros import qos

    node = rclpy.create_node('lt_restart_probe', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    finals, gait = [], []
    node.create_subscription(ImpedanceEstimate, 'hade/impedance',
                             lambda m: finals.append(m) if m.status == m.STATUS_FINAL else None,
                             qos.EVENTS)
    node.create_subscription(GaitParameters, 'gait/parameters', gait.append, qos.LATCHED)

    def spin_until(condition, timeout_s):
        deadline = time.monotonic() + timeout_s
        while not condition() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        return condition()

    def start(process):
        args = process.ros_args(PARAMS)
        if process.executable == 'hade_simulator':
            # Message time at half wall time: at 2 kHz the simulator alone falls behind real
            # time on a loaded 2-core machine (its skipped ticks are gaps, every step rejected).
            args += ['-p', 'ground:=box', '-p', 'start_delay_s:=3.0',
                     '-p', 'real_time_factor:=0.5']
        return process.name, subprocess.Popen(
            [_executable(process.executable), *args], stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE, text=True, env=dict(os.environ))

    plan = {p.name: p for p in graph.launch_plan('hade', 'simulator')}
    processes = {name: start(p) for name, p in plan.items()}
    stopped = []
    try:
        assert spin_until(lambda: finals, 60.0), 'no FINAL impedance estimate from the graph'
        assert finals[0].stiffness_n_per_m == pytest.approx(2639.0, rel=0.03)
        name = 'hade_impedance_estimator'
        stopped = _stop([processes[name]])
        count = len(finals)
        processes[name] = start(plan[name])
        assert spin_until(lambda: len(finals) >= count + 2, 60.0), \
            'the restarted estimator gave no FINAL estimates'
        assert all(p.poll() is None for _, p in processes.values())
    finally:
        results = _stop(list(processes.values()))
        executor.shutdown()
        node.destroy_node()
    for estimate in finals:
        assert estimate.stiffness_n_per_m == pytest.approx(2639.0, rel=0.03)
    # The gait adapter went on: its leg set-point is adapted to the box (the HADE graph has no
    # classifier, so the trajectory part stays at its safe default).
    assert gait and gait[-1].ground_stiffness_n_per_m[0] == pytest.approx(17_400, rel=0.1)
    for name, code, stderr in stopped + results:
        assert code == 0, f'{name} exited with {code}: {stderr}'
