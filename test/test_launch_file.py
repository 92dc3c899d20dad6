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
    nodes = _processes(launch_module, robot=robot, source=source, bag='/some/bag')
    plan = graph.launch_plan(robot, source, '/some/bag')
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
