"""Live under load: contacts estimated / contacts made by the HADE graph at 2 kHz, idle and busy.

In one run, twice: the HADE graph as the launch file starts it (``graph.launch_plan('hade',
'simulator')``: the simulator at 2 kHz, real time, and every processing node in its own
process, with config/graph.yaml), first alone, then with ``--hogs`` (2) CPU-bound processes
beside it (``python -c 'while True: pass'``, killed at the end). The simulator runs
``--seconds`` of message time (default 25 s) on the ``--ground`` (rigid), with the same seed
both times, so both runs make the same contacts. This process listens to ``hade/contact`` and
``hade/impedance`` and counts:

- contacts made: touchdowns (colliding) the contact detector reported, with their lift-off (the
  rest the leg starts in has no touchdown, so no displacement reference: never identified; a
  contact still open when the run ends is listed apart, with what the estimator published for
  it when the graph got Ctrl-C);
- contacts estimated: of those, the ones with a FINAL impedance estimate; the others are
  listed with their status and reason (e.g. the estimator's "input gaps").

It also prints the message time the simulator published against the wall time it took (a
machine too busy for real time slows the simulator: it never skips a tick), each process's CPU
share and CPU per control tick, and the drops the nodes counted on /diagnostics.

Run: ``source env.sh && python benchmarks/live_load_benchmark.py [--seconds 25] [--hogs 2]``
(about 2 x (25 + 15) s). Prints the figures, and writes them as the section ``live-load`` of
docs/performance.md; exits 0 whatever they are (nothing is asserted).
"""

import argparse
from collections import defaultdict
import os
from pathlib import Path
import subprocess
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
import perfpage  # noqa: E402

from legged_terrain.ros.domain import claim_domain_id  # noqa: E402

HOG = 'while True: pass'


def _executable(name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix('legged_terrain')) / 'lib' / 'legged_terrain' / name)


def run_graph(seconds: float, ground: str, hogs: int, settle_s: float) -> dict[str, object]:
    """Run the HADE graph once with ``hogs`` busy processes beside it; return the counts."""
    from diagnostic_msgs.msg import DiagnosticArray
    from legged_terrain_msgs.msg import ContactState, ImpedanceEstimate
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from legged_terrain import graph
    from legged_terrain.ros import qos

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('live_load_listener', context=context)
    touched: list[int] = []        # steps with a touchdown (colliding), in order
    lifted: set[int] = set()       # of those, the ones whose lift-off was seen
    estimates: dict[int, tuple[int, str]] = {}
    diagnostics: dict[str, dict[str, str]] = {}

    def on_contact(message: ContactState) -> None:
        step = int(message.step_index)
        if message.phase == ContactState.PHASE_COLLIDING:
            touched.append(step)
        elif message.phase == ContactState.PHASE_SWING and touched:
            lifted.add(touched[-1])

    def on_impedance(message: ImpedanceEstimate) -> None:
        if message.status != ImpedanceEstimate.STATUS_IDENTIFYING:
            estimates[int(message.step_index)] = (message.status, message.reason)

    def on_diagnostics(message: DiagnosticArray) -> None:
        for status in message.status:
            diagnostics[status.name] = {kv.key: kv.value for kv in status.values}

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, qos.DIAGNOSTICS)
    node.create_subscription(ContactState, 'hade/contact', on_contact, qos.EVENTS)
    node.create_subscription(ImpedanceEstimate, 'hade/impedance', on_impedance, qos.EVENTS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin_for(wall_s: float) -> None:
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)

    def ticks() -> int:
        return int(diagnostics.get('/hade_simulator', {}).get('ticks', 0))

    params = str(graph.default_params_file())
    busy = [subprocess.Popen([sys.executable, '-c', HOG]) for _ in range(hogs)]
    processes = []
    plan = graph.launch_plan('hade', 'simulator')
    target = int(seconds * 2000)
    cpu: dict[str, float] = {}
    errors: list[str] = []
    try:
        for planned in plan:
            extra = []
            if planned.executable == 'hade_simulator':
                extra = ['-p', f'duration_s:={seconds}', '-p', f'ground:={ground}',
                         '-p', f'start_delay_s:={settle_s}']
            processes.append(subprocess.Popen(
                [_executable(planned.executable), *planned.ros_args(params), *extra],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        started = time.monotonic()
        first_tick = None
        # The simulator publishes ``seconds`` of message time, then idles (duration_s).
        deadline = started + settle_s + 30.0 + 10.0 * seconds
        while ticks() < target and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if first_tick is None and ticks():
                first_tick = time.monotonic()
        wall = time.monotonic() - (first_tick or started)
        for planned, process in zip(plan, processes, strict=True):
            cpu[planned.executable] = cpu_seconds(process.pid) or 0.0
        # The last samples through the graph: until the estimator took them all (it may lag
        # on a busy machine: its queue holds them), then a second for its last messages.
        def estimator_samples() -> int:
            values = diagnostics.get('/hade_impedance_estimator', {})
            return int(values.get('hade.samples', 0))

        catch_up = time.monotonic() + 30.0
        while estimator_samples() < ticks() - 10 and time.monotonic() < catch_up:
            executor.spin_once(timeout_sec=0.05)
        spin_for(1.5)
    finally:
        for process in busy:
            process.kill()
            process.wait()
        # Ctrl-C to the graph: an estimator with a contact open publishes it TRUNCATED.
        for process in processes:
            if process.poll() is None:
                process.send_signal(2)
        stop_began = time.monotonic()
        while any(p.poll() is None for p in processes) and time.monotonic() < stop_began + 15:
            executor.spin_once(timeout_sec=0.05)
        stop_s = time.monotonic() - stop_began
        spin_for(0.5)
        for process in processes:
            if process.poll() is None:
                process.kill()
            _, err = process.communicate()
            errors += [line for line in err.splitlines() if 'gap' in line][-3:]
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    made = [step for step in touched if step in lifted]
    final = {s for s, (status, _) in estimates.items() if status == ImpedanceEstimate.STATUS_FINAL}
    missed = defaultdict(list)
    for step in made:
        if step not in final:
            status, reason = estimates.get(step, (None, 'no final or rejected estimate'))
            missed[reason or f'status {status}'].append(step)
    cut = {step: estimates.get(step, (None, 'nothing published'))
           for step in touched if step not in lifted}
    return {'made': len(made), 'estimated': len(final & set(made)), 'missed': dict(missed),
            'cut': cut, 'log': errors, 'wall_s': wall, 'stop_s': stop_s, 'ticks': ticks(),
            'cpu': {name: seconds / wall for name, seconds in cpu.items()}, 'cpu_s': cpu,
            'behind_s': diagnostics.get('/hade_simulator', {}).get('behind_real_time_s', '?'),
            'drops': {name.split('/')[-1]: {k[len('dropped.'):]: v for k, v in values.items()
                                             if k.startswith('dropped.') and v != '0'}
                      for name, values in diagnostics.items()}}


def cpu_seconds(pid: int) -> float | None:
    """Return the CPU time (user + system, s) of process ``pid`` so far, None once it ended."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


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
        for step, (status, reason) in result['cut'].items():
            print(f'    step {step} still in contact at the end (not counted): status {status}'
                  f' ({reason})')
        print(f"    {result['ticks'] / 2000:.1f} s of message time in {result['wall_s']:.1f} s "
              f"of wall time (real-time factor {result['ticks'] / 2000 / result['wall_s']:.2f})"
              f"; graph stopped by Ctrl-C in {result['stop_s']:.1f} s")
        print('    CPU share of one core: ' + ', '.join(
            f'{name} {share:.0%}' for name, share in result['cpu'].items()))
        if result['ticks']:
            print(f"    CPU per control tick ({result['ticks']} ticks published): " + ', '.join(
                f'{name} {1e6 * seconds / result["ticks"]:.0f} us'
                for name, seconds in result['cpu_s'].items()))
        for name, drops in result['drops'].items():
            if drops:
                print(f'    /diagnostics {name} dropped: {drops}')
        for line in result['log']:
            print(f'    log: {line[:160]}')
    return 0


if __name__ == '__main__':
    with perfpage.recorded('live-load',
                           'HADE graph under load (`benchmarks/live_load_benchmark.py`)'):
        sys.exit(main())
