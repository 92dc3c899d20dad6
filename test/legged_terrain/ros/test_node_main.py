"""The common main(): clean exit on SIGINT/SIGTERM, a node ending itself, failure in one line."""

from pathlib import Path
import signal
import subprocess
import threading
import time

import pytest
from rclpy.node import Node

from legged_terrain.ros.node_main import end_spin, run_node

pytestmark = pytest.mark.ros


def _executable(name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix('legged_terrain')) / 'lib' / 'legged_terrain' / name)


def _stderr_after(process: subprocess.Popen, sig: signal.Signals, timeout_s: float) -> str:
    """Send ``sig`` to a running node process; return its stderr once it ended (killed and
    failed when it does not end within ``timeout_s``)."""
    try:
        process.send_signal(sig)
        _, stderr = process.communicate(timeout=timeout_s)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
            pytest.fail(f'the node did not end on {sig.name}')
    return stderr


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_a_node_process_with_status_0(sig):
    process = subprocess.Popen([_executable('contact_detector')], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    started = ''
    while 'detecting contacts' not in started and process.poll() is None:
        started = process.stderr.readline()  # the node's first log line: it is spinning
    assert process.poll() is None, process.communicate()[1]
    stderr = _stderr_after(process, sig, timeout_s=20)
    assert process.returncode == 0, stderr
    assert 'Traceback' not in stderr


class _Ending(Node):
    """End the spin after ``ticks`` timer callbacks, from the callback or from a thread."""

    def __init__(self, ticks: int, from_thread: bool) -> None:
        super().__init__('ending')
        self.ticks = 0
        self._limit = ticks
        self._from_thread = from_thread
        self.create_timer(0.01, self._tick)

    def _tick(self) -> None:
        self.ticks += 1
        if self.ticks == self._limit:
            if self._from_thread:
                threading.Thread(target=end_spin, args=(self,)).start()
            else:
                end_spin(self)


@pytest.mark.parametrize('from_thread', [False, True])
def test_a_node_ends_its_own_spin_with_status_0(from_thread):
    nodes: list[_Ending] = []

    def build() -> list[_Ending]:
        nodes.extend([_Ending(5, from_thread), _Ending(10**6, False)])
        return nodes

    began = time.monotonic()
    assert run_node(build, []) == 0
    assert time.monotonic() - began < 10.0
    assert nodes[0].ticks >= 5
    assert nodes[1].ticks >= 1  # both nodes spun on the one executor


def test_a_node_ending_before_it_spins_ends_at_once():
    def build() -> Node:
        node = Node('ends_early')
        end_spin(node)
        return node

    assert run_node(build, []) == 0


def test_a_node_that_cannot_be_built_exits_1_with_one_line(capsys):
    def build() -> Node:
        raise ValueError('port 0 is out of range 1..65535')

    assert run_node(build, []) == 1
    err = capsys.readouterr().err
    assert err.strip() == '[FATAL] port 0 is out of range 1..65535'


_SILENT_NODE = r"""
from rclpy.node import Node
from legged_terrain.ros.node_main import run_node
class Silent(Node):
    def __init__(self):
        super().__init__('lt_silent_node')
        print('spinning', flush=True)
raise SystemExit(run_node(Silent, []))
"""


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_node_that_nothing_wakes_still_ends_on_a_signal(sig):
    # No timer, no subscription: the executor waits with nothing to wake it (a relay whose
    # input stopped). The signal must still end it, and with status 0.
    import sys
    process = subprocess.Popen([sys.executable, '-c', _SILENT_NODE], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    assert process.stdout.readline().strip() == 'spinning', process.communicate()[1]
    time.sleep(0.5)                              # inside the executor's wait by now
    stderr = _stderr_after(process, sig, timeout_s=10)
    assert process.returncode == 0, stderr
    assert 'Traceback' not in stderr


_STUCK_TEARDOWN = r"""
import time
from rclpy.node import Node
from legged_terrain.ros.node_main import end_spin, run_node
class Stuck(Node):
    # Ends its own spin, then never finishes being destroyed (the Fast DDS busy wait).
    def __init__(self):
        super().__init__('lt_stuck_teardown')
        self.create_timer(0.05, lambda: end_spin(self))
    def destroy_node(self):
        print('destroying', flush=True)
        time.sleep(3600)
raise SystemExit(run_node(Stuck, [], teardown_timeout_s=1.0))
"""


def test_a_teardown_that_never_ends_is_abandoned_with_the_exit_status():
    import sys
    began = time.monotonic()
    result = subprocess.run([sys.executable, '-c', _STUCK_TEARDOWN], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'destroying'
    assert '[WARN] the ROS teardown (nodes, DDS participant) did not finish within 1 s' in (
        result.stderr)
    assert 'Traceback' not in result.stderr
    assert time.monotonic() - began < 30.0
