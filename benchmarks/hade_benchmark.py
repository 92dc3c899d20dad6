"""Measure and print the targets of issue #3 (hade_impedance); not a test, nothing is asserted.

    python benchmarks/hade_benchmark.py [--experiments N] [--skip-node] [--node-seconds S]

1. Accuracy on the simulated rigid ground and box with the paper's quantization: mean
   stiffness error against the theoretical combined stiffness, step-to-step std (% of mean),
   convergence time at 200 Hz (targets: <= 2 %, <= 2 %, <= 0.10 s).
2. RLS at lift-off against batch least squares on the same regression samples (<= 1 %).
3. Core throughput on one core (>= 200,000 samples/s): RLS updates alone (U-D and covariance
   forms), and the whole per-leg pipeline (contact detection, resampling, RLS) over a 2 kHz
   control-loop stream.
4. The impedance_estimator node against the hade_simulator node at 2 kHz in real time (needs
   the ROS environment: ``source env.sh``): samples processed, drops, CPU per sample, with
   rclpy's SingleThreadedExecutor (as ``rclpy.spin``) and with its EventsExecutor.
"""

import argparse
import math
import os
import subprocess
import sys
import time

import numpy as np
import perfpage

from hade_impedance.identification import STATUS_FINAL, LegIdentifier
from hade_impedance.reproduce import hade_config
from hade_impedance.rls import CovarianceRls, RlsConfig, UdRls, batch_least_squares
from hade_impedance.simulator import (
    GROUNDS,
    LegConfig,
    simulate_experiment,
    theoretical_impedance,
)


def accuracy(n_experiments: int) -> list:
    print(f'== 1-2. accuracy: {n_experiments} experiments of Sec. 4 per ground (2 contacts '
          'each), 200 Hz, lambda 0.996, encoder quantization 50.8e-6 m, 224e-6 m (0.69 N)')
    leg = LegConfig()
    streams = []
    worst_w, worst_p = 0.0, 0.0
    for ground in ('rigid', 'box'):
        k_th, _ = theoretical_impedance(leg, GROUNDS[ground])
        ks, conv = [], []
        for i in range(n_experiments):
            sim = simulate_experiment(ground, seed=100 + i)
            if ground == 'rigid' and i == 0:
                streams.append(sim)
            ident = LegIdentifier(hade_config())
            ident.push_arrays(sim.t, sim.force, sim.delta_measured())
            ident.finish()
            for e in ident.results:
                if e.status != STATUS_FINAL:
                    continue
                ks.append(e.stiffness)
                conv.append(e.convergence_time)
                tr = e.trace
                bw = batch_least_squares(tr.phi, tr.y, 0.996)
                bp = batch_least_squares(tr.phi, tr.y, 1.0)
                worst_w = max(worst_w, abs(e.theta[1] - bw[1]) / abs(bw[1]))
                worst_p = max(worst_p, abs(e.theta[1] - bp[1]) / abs(bp[1]))
        ks_a = np.array(ks)
        err = np.mean(np.abs(ks_a - k_th)) / k_th * 100
        std = np.std(ks_a, ddof=1) / np.mean(ks_a) * 100 if len(ks_a) > 1 else math.nan
        print(f'{ground:6s}: theory {k_th:8.1f} N/m, mean {np.mean(ks_a):8.1f} N/m over '
              f'{len(ks_a)} steps; mean |error| {err:.3f} % (target <= 2, paper '
              f'{"6.16" if ground == "rigid" else "9.35"}); std {std:.3f} % of mean '
              f'(target <= 2); convergence mean {np.nanmean(conv):.4f} s, max '
              f'{np.nanmax(conv):.4f} s (target <= 0.10, paper 0.15)')
    print(f'RLS at lift-off vs batch LS on the same samples: max relative difference of 1/k '
          f'{100 * worst_w:.2e} % (exponentially weighted, lambda 0.996), {100 * worst_p:.3f} % '
          '(unweighted); target <= 1 %')
    return streams


def throughput(stream) -> None:
    print('== 3. core throughput, one core (time.perf_counter over the whole run)')
    rng = np.random.default_rng(0)
    n = 200_000
    phi = rng.normal(size=(n, 2)).tolist()
    y = rng.normal(size=n).tolist()
    for name, cls in (('UdRls (Bierman U-D, n=2)', UdRls), ('CovarianceRls (n=2)',
                                                             CovarianceRls)):
        rls = cls(RlsConfig())
        m = n if cls is UdRls else n // 10
        update = rls.update
        t0 = time.perf_counter()
        for i in range(m):
            update(phi[i], y[i])
        dt = time.perf_counter() - t0
        print(f'{name:28s}: {m / dt:12,.0f} updates/s')
    t = np.concatenate([stream.t + k * (stream.t[-1] + 0.0005) for k in range(10)])
    f = np.tile(stream.force, 10)
    d = np.tile(stream.delta_measured(), 10)
    for label, kw in (('pipeline, 2 kHz in, 200 Hz RLS', {}),
                      ('pipeline + provisional out', {'emit_provisional': True})):
        ident = LegIdentifier(hade_config(keep_trace=False, **kw))
        t0 = time.perf_counter()
        ident.push_arrays(t, f, d)
        dt = time.perf_counter() - t0
        print(f'{label:28s}: {len(t) / dt:12,.0f} input samples/s ({len(t)} samples, '
              f'{len(ident.results)} contacts)')


def _callback_cost(node) -> float:
    """Return the cost of the estimator's own callbacks per joined sample, us (no DDS)."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from hade_impedance.identification import LegIdentifier as _Ident
    from hade_impedance.simulator import HadeLegSimulator
    from legged_terrain.ros.time import ns_to_stamp

    out = HadeLegSimulator('rigid').run(4000)
    msgs = []
    for i in range(4000):
        stamp = ns_to_stamp(10_000_000_000 + i * 500_000)
        js = JointState()
        js.header.stamp = stamp
        js.name = ['hade_rail', 'hade_hip', 'hade_knee', 'hade_ankle']
        js.position = out.position[i].tolist()
        w = WrenchStamped()
        w.header.stamp = stamp
        w.wrench.force.z = float(out.force[i])
        # The node subscribes raw: its callbacks take CDR bytes, as DDS hands them.
        msgs.append((serialize_message(js), serialize_message(w)))
    saved = node.identifiers['hade'], node.joins['hade'], node._last_js_ns
    t0 = time.perf_counter()
    for js, w in msgs:
        node._on_joints(js)
        node._on_wrench('hade', w)
    dt = time.perf_counter() - t0
    # Back to a fresh state for the real run.
    node.identifiers['hade'] = _Ident(saved[0].config, leg='hade')
    node.joins['hade'] = type(saved[1])(saved[1].window_ns)
    node._last_js_ns = -1
    node.samples['hade'] = 0
    node.clock.now_ns = None   # the real run's stamps start again: no restart to report
    return 1e6 * dt / len(msgs)


def node_benchmark(seconds: float, executor_kind: str) -> None:
    print(f'== 4. impedance_estimator node vs hade_simulator node, {seconds:.0f} s of message '
          f'time at 2 kHz, real time, {executor_kind} executor')
    try:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from hade_impedance.nodes.impedance_estimator import ImpedanceEstimatorNode
    except ImportError as error:
        print(f'skipped: ROS environment not available ({error}); run `source env.sh` first')
        return
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    sim = subprocess.Popen(
        [sys.executable, '-m', 'hade_impedance.nodes.hade_simulator', '--ros-args', '-p',
         'start_delay_s:=3.0', '-p', f'duration_s:={seconds}', '-p', 'ground:=rigid'],
        cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = ImpedanceEstimatorNode()
    # The node itself: its callbacks without DDS or executor.
    per_sample = _callback_cost(node)
    if executor_kind == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    else:
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    finals = []
    node.create_subscription(
        __import__('legged_terrain_msgs.msg', fromlist=['ImpedanceEstimate']).ImpedanceEstimate,
        'hade/impedance', lambda m: finals.append(m) if m.status == 1 else None, 10)
    expected = int(seconds * 2000)
    cpu0 = time.process_time()
    wall0 = time.monotonic()
    try:
        while time.monotonic() - wall0 < seconds + 15.0 and node.samples['hade'] < expected:
            executor.spin_once(timeout_sec=0.05)
        cpu = time.process_time() - cpu0
    finally:
        sim.terminate()
        sim.wait(timeout=10)
    got = node.samples['hade']
    print(f'samples processed {got} of {expected} published; drops {node.drops.counts or "{}"};'
          f' estimator CPU {cpu:.2f} s for {seconds:.0f} s of stream = '
          f'{1e6 * cpu / max(got, 1):.1f} us per joined sample (2 messages) -> keeps up to '
          f'about {max(got, 1) / max(cpu, 1e-9):,.0f} samples/s on this machine; '
          f"FINAL estimates: {[round(m.stiffness_n_per_m, 1) for m in finals]}; the node's own "
          f'callbacks cost {per_sample:.1f} us per joined sample (the rest is rclpy and DDS)')
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--experiments', type=int, default=10)
    parser.add_argument('--skip-node', action='store_true')
    parser.add_argument('--node-seconds', type=float, default=10.0)
    parser.add_argument('--executor', choices=('single', 'events', 'both'), default='both',
                        help='rclpy executor of the node benchmark: SingleThreadedExecutor '
                             '(what rclpy.spin and run_node use) and/or EventsExecutor')
    args = parser.parse_args()
    streams = accuracy(args.experiments)
    throughput(streams[0])
    if not args.skip_node:
        kinds = ('single', 'events') if args.executor == 'both' else (args.executor,)
        for kind in kinds:
            node_benchmark(args.node_seconds, kind)
    return 0


if __name__ == '__main__':
    with perfpage.recorded('hade', 'HADE estimator (`benchmarks/hade_benchmark.py`)'):
        sys.exit(main())
