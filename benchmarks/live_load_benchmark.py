"""Live under load: contacts estimated / contacts made by the HADE graph at 2 kHz, idle and busy.

In one run, twice: the HADE graph as the launch file starts it (``graph.launch_plan('hade',
'simulator')``: the simulator at 2 kHz, real time, and every processing node in its own
process, with config/graph.yaml), first alone, then with ``--hogs`` (2) CPU-bound processes
beside it (``python -c 'while True: pass'``, killed at the end). The simulator runs
``--seconds`` of message time (default 25 s) on the ``--ground`` (rigid), with the same seed
both times, so both runs make the same contacts. This process listens to ``hade/contact`` and
``hade/impedance`` and counts:

- contacts made: steps the contact detector reported in contact (colliding or stance);
- contacts estimated: steps with a FINAL impedance estimate; the others are listed with their
  status and reason (e.g. the estimator's "input gaps").

Run: ``source env.sh && python benchmarks/live_load_benchmark.py [--seconds 25] [--hogs 2]``
(about 80 s). Prints the figures; exits 0 whatever they are (nothing is asserted).
"""

import argparse
from collections import defaultdict
import os
from pathlib import Path
import subprocess
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
from legged_terrain.ros.domain import claim_domain_id  # noqa: E402

HOG = 'while True: pass'


def _executable(name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix('legged_terrain')) / 'lib' / 'legged_terrain' / name)


def run_graph(seconds: float, ground: str, hogs: int, settle_s: float) -> dict[str, object]:
    """Run the HADE graph once with ``hogs`` busy processes beside it; return the counts."""
    from legged_terrain_msgs.msg import ContactState, ImpedanceEstimate
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from legged_terrain import graph
    from legged_terrain.ros import qos

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('live_load_listener', context=context)
    in_contact: set[int] = set()
    estimates: dict[int, tuple[int, str]] = {}

    def on_contact(message: ContactState) -> None:
        if message.phase in (ContactState.PHASE_COLLIDING, ContactState.PHASE_STANCE):
            in_contact.add(int(message.step_index))

    def on_impedance(message: ImpedanceEstimate) -> None:
        if message.status != ImpedanceEstimate.STATUS_IDENTIFYING:
            estimates[int(message.step_index)] = (message.status, message.reason)

    node.create_subscription(ContactState, 'hade/contact', on_contact, qos.EVENTS)
    node.create_subscription(ImpedanceEstimate, 'hade/impedance', on_impedance, qos.EVENTS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    params = str(graph.default_params_file())
    busy = [subprocess.Popen([sys.executable, '-c', HOG]) for _ in range(hogs)]
    processes = []
    try:
        for planned in graph.launch_plan('hade', 'simulator'):
            extra = []
            if planned.executable == 'hade_simulator':
                extra = ['-p', f'duration_s:={seconds}', '-p', f'ground:={ground}',
                         '-p', f'start_delay_s:={settle_s}']
            processes.append(subprocess.Popen(
                [_executable(planned.executable), *planned.ros_args(params), *extra],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        source = processes[0]
        deadline = time.monotonic() + seconds + settle_s + 60.0
        while source.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        drain = time.monotonic() + 3.0
        while time.monotonic() < drain:
            executor.spin_once(timeout_sec=0.1)
    finally:
        for process in busy:
            process.kill()
            process.wait()
        for process in processes:
            if process.poll() is None:
                process.send_signal(2)
        errors = []
        for process in processes:
            try:
                _, err = process.communicate(timeout=15)
            except subprocess.TimeoutExpired:
                process.kill()
                _, err = process.communicate()
            errors += [line for line in err.splitlines() if 'gap' in line][-3:]
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    final = {s for s, (status, _) in estimates.items() if status == ImpedanceEstimate.STATUS_FINAL}
    missed = defaultdict(list)
    for step in sorted(in_contact - final):
        status, reason = estimates.get(step, (None, 'no final or rejected estimate'))
        missed[reason or f'status {status}'].append(step)
    return {'made': len(in_contact), 'estimated': len(in_contact & final),
            'missed': dict(missed), 'log': errors}


def main(argv=None) -> int:
    """Run the graph idle, then under load; print contacts estimated / made for both."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--seconds', type=float, default=25.0, help='message time, s')
    parser.add_argument('--hogs', type=int, default=2, help='CPU-bound processes beside it')
    parser.add_argument('--ground', default='rigid', choices=('rigid', 'box', 'sand', 'rocks'))
    parser.add_argument('--settle-s', type=float, default=3.0,
                        help='wall time before the simulator publishes (discovery), s')
    args = parser.parse_args(argv)
    if not 1.0 <= args.seconds <= 300.0 or not 0 <= args.hogs <= 16:
        parser.error('--seconds must be in 1..300 and --hogs in 0..16')
    claim_domain_id()
    print(f'HADE graph live at 2 kHz, {args.seconds:.0f} s on {args.ground}, '
          f'{os.cpu_count()} cores, ROS domain {os.environ["ROS_DOMAIN_ID"]}')
    for hogs in (0, args.hogs):
        began = time.monotonic()
        result = run_graph(args.seconds, args.ground, hogs, args.settle_s)
        print(f'  {hogs} CPU-bound processes beside it: contacts estimated / contacts made = '
              f"{result['estimated']} / {result['made']}  ({time.monotonic() - began:.0f} s)")
        for reason, steps in result['missed'].items():
            print(f'    not estimated ({reason}): steps {steps}')
        for line in result['log']:
            print(f'    log: {line[:160]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
