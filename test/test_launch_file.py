"""launch/terrain_graph.launch.py, run against stand-ins of launch and launch_ros.

The launch packages are not on PyPI, so the file is executed with small recording stand-ins of
the four names it imports: the processes it starts, their parameters and what happens when one
exits are then checked as the launch system would receive them.
"""

import importlib.util
from pathlib import Path
import sys
import types

import pytest
import yaml

from legged_terrain import graph

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / 'launch' / 'terrain_graph.launch.py'


class _Recorded:
    """Stand-in of a launch action: keeps its arguments."""

    def __init__(self, *args, **kwargs) -> None:
        self.args = args
        self.kwargs = kwargs


class _LaunchConfiguration(_Recorded):
    def perform(self, context: dict) -> str:
        return context[self.args[0]]


@pytest.fixture()
def launch_module(monkeypatch):
    """Import the launch file with stand-ins of launch, launch.actions, ... in sys.modules."""
    actions = types.SimpleNamespace(DeclareLaunchArgument=_Recorded, OpaqueFunction=_Recorded,
                                    Shutdown=_Recorded)
    fakes = {
        'launch': types.SimpleNamespace(LaunchDescription=_Recorded),
        'launch.actions': actions,
        'launch.substitutions': types.SimpleNamespace(LaunchConfiguration=_LaunchConfiguration),
        'launch_ros': types.SimpleNamespace(),
        'launch_ros.actions': types.SimpleNamespace(Node=_Recorded),
    }
    for name, module in fakes.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('terrain_graph_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _processes(module, **arguments: str) -> list[_Recorded]:
    description = module.generate_launch_description()
    declared = {action.args[0]: action.kwargs['default_value']
                for action in description.args[0] if action.args}
    opaque = [action for action in description.args[0] if 'function' in action.kwargs]
    assert set(declared) == {'robot', 'source', 'bag', 'params_file'}
    return opaque[0].kwargs['function']({**declared, **arguments})


@pytest.mark.parametrize(('robot', 'source'), [('hade', 'simulator'), ('frog', 'simulator'),
                                               ('hade', 'bag'), ('hade', 'hardware')])
def test_the_source_exiting_shuts_the_whole_launch_down(launch_module, robot, source):
    bag = '/some/bag' if source == 'bag' else ''   # a bag with another source is refused
    nodes = _processes(launch_module, robot=robot, source=source, bag=bag)
    plan = graph.launch_plan(robot, source, bag)
    assert [node.kwargs['executable'] for node in nodes] == [p.executable for p in plan]
    source_node, *processing = nodes
    assert source_node.kwargs['executable'] == graph.source_executable(robot, source)
    (shutdown,) = source_node.kwargs['on_exit']
    assert isinstance(shutdown, _Recorded)
    assert 'exited' in shutdown.kwargs['reason']
    assert all(node.kwargs['on_exit'] is None for node in processing)


def test_a_replayed_bag_ends_its_process_and_so_the_launch(launch_module):
    nodes = _processes(launch_module, robot='hade', source='bag', bag='/some/bag')
    assert {'exit_when_done': True} in nodes[0].kwargs['parameters']
    # the bag, and the topics of the HADE graph, the only ones whose readers the replay awaits
    assert {'bag': '/some/bag', 'wait_topics': ['/joint_states', '/hade/foot_wrench']} in (
        nodes[0].kwargs['parameters'])


def test_without_a_source_nothing_ends_the_launch(launch_module):
    nodes = _processes(launch_module, robot='hade', source='none')
    assert nodes and all(node.kwargs['on_exit'] is None for node in nodes)
    assert [node.kwargs['name'] for node in nodes] == [
        p.name for p in graph.launch_plan('hade', 'none')]


def test_robot_takes_a_description_file_whose_parameters_come_first(launch_module, tmp_path):
    data = yaml.safe_load((ROOT / 'robots' / 'generic_quadruped.yaml').read_text())
    data['legs']['FR']['force']['topic'] = '/sensors/FR/force'
    mine = tmp_path / 'my_quadruped.yaml'
    mine.write_text(yaml.safe_dump(data, sort_keys=False))
    nodes = _processes(launch_module, robot=str(mine), source='bag', bag='/some/bag',
                       params_file='/my/params.yaml')
    replay, detector, estimator, gait = nodes
    assert replay.kwargs['executable'] == 'bag_replay'
    assert {'bag': '/some/bag', 'wait_topics': [
        '/joint_states', '/sensors/FR/force', '/FL/foot_wrench', '/RR/foot_wrench',
        '/RL/foot_wrench']} in replay.kwargs['parameters']
    assert detector.kwargs['name'] == 'generic_quadruped_contact_detector'
    # description < parameters file < the plan's own
    first, params_file, own = detector.kwargs['parameters']
    assert first['legs'] == ['FR', 'FL', 'RR', 'RL'] and params_file == '/my/params.yaml'
    assert own == {}
    assert detector.kwargs['remappings'] == [('FR/foot_wrench', '/sensors/FR/force')]
    assert estimator.kwargs['parameters'][0]['FR.displacement_link_lengths_m'] == [0.213, 0.213]
    assert gait.kwargs['executable'] == 'gait_adapter'


def test_a_bad_robot_argument_is_one_line(launch_module, tmp_path):
    with pytest.raises(ValueError, match="unknown robot 'spot': expected one of"):
        _processes(launch_module, robot='spot', source='none')
    with pytest.raises(ValueError, match='robot generic_quadruped has no simulator'):
        _processes(launch_module, robot='generic_quadruped', source='simulator')
