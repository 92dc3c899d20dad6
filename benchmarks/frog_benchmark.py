"""FROG-I benchmark: held-out accuracy by variant, and classification latency through DDS.

Usage (with the environment sourced):

    python benchmarks/frog_benchmark.py                  # simulate the table, then both parts
    python benchmarks/frog_benchmark.py --features F.csv # accuracy on an existing table
    python benchmarks/frog_benchmark.py --skip-latency   # accuracy only

Targets (issue #4): whole body held out >= 97 % mean per-class accuracy, ordering force-only <
single-leg < whole-body; a terrain estimate <= 5 ms after the sample that closes the step window
was published (wall time, measured through DDS between processes).
"""

import argparse
from collections import Counter
import os
import signal
import subprocess
import sys
import time

import numpy as np
import perfpage

TARGET_ACCURACY = 0.97
TARGET_LATENCY_S = 0.005

_LISTENER = """
import signal, sys, time
import rclpy
from rclpy.executors import ExternalShutdownException
from geometry_msgs.msg import WrenchStamped
from legged_terrain_msgs.msg import StepFeatures, TerrainEstimate
from legged_terrain.ros import qos
rclpy.init()
node = rclpy.create_node('frog_latency_listener')
rows = []
def on_estimate(msg):
    rows.append((time.monotonic_ns(), msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                 msg.label or '-', msg.status))
node.create_subscription(TerrainEstimate, 'terrain/estimate', on_estimate, qos.LATCHED)
hops = []
def on_wrench(msg):
    hops.append((time.monotonic_ns(), msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec))
node.create_subscription(WrenchStamped, 'lh/foot_wrench', on_wrench, qos.SENSOR)
steps = []
def on_step(msg):
    steps.append((time.monotonic_ns(), msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec))
node.create_subscription(StepFeatures, 'step_features', on_step, qos.EVENTS)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
for row in rows:
    print(*row)
for t, stamp in hops:
    print('hop', t, stamp)
for t, stamp in steps:
    print('step', t, stamp)
sys.stdout.flush()
"""


def accuracy(args: argparse.Namespace) -> bool:
    from frog_terrain.dataset import read_feature_csv
    from frog_terrain.dataset_sim import PAPER_COUNTS, simulate_feature_table
    from frog_terrain.evaluation import cross_validate
    from frog_terrain.reproduce import VARIANTS, variant_table

    legs = None  # the moving leg of each row: known for simulated tables only
    if args.features:
        t = read_feature_csv(args.features)
        names, x, y = t.names, t.features, list(t.labels)
        print(f'table {args.features}: {len(y)} rows (no moving leg per row: the single-leg '
              'variant is skipped)')
    else:
        counts = {k: v * 4 for k, v in PAPER_COUNTS.items()}
        t0 = time.monotonic()
        table = simulate_feature_table(counts, seed=args.seed)
        names, x, y = table.names, table.features, list(table.labels)
        legs = table.legs
        print(f'simulated {len(y)} step windows {counts} in {time.monotonic() - t0:.1f} s '
              f'(seed {args.seed})')
    best = {}
    print(f'held-out ({args.cv}-fold stratified CV) mean per-class accuracy, %:')
    print('  variant       ' + ''.join(f'  k={k:<4d}' for k in range(2, 11)))
    curves = {}
    for variant in VARIANTS:
        if variant == 'single_leg' and legs is None:
            continue
        vnames, vx = variant_table(tuple(names), x, legs or ('rf',) * len(y), variant)
        ev = cross_validate(vnames, vx, y, n_folds=args.cv, seed=args.seed)
        curves[variant] = ev.mean_recall
        best[variant] = (ev.best_k, float(ev.mean_recall[ev.best_index]),
                         float(ev.mean_recall[1]))
        print(f'  {variant:12s}' + ''.join(f'  {100 * a:6.2f}' for a in ev.mean_recall))
    for variant, (k, a, a3) in best.items():
        print(f'  {variant:12s} best k = {k}: {100 * a:.2f} %   (k = 3: {100 * a3:.2f} %)')
    if not args.features:
        # The shipped model (trained on crossing walks, frog_terrain.live_training) on this table
        # of independently simulated robots (seed 7): data it has never seen.
        from frog_terrain.classifier_frame import to_moving_frame
        from frog_terrain.evaluation import score_predictions
        from frog_terrain.model import align_features, load_model_file
        from frog_terrain.nodes.substrate_classifier import DEFAULT_MODEL
        loaded = load_model_file(DEFAULT_MODEL)
        model = loaded.model
        xs = align_features(model.names, names, x)
        if loaded.leg_frame:  # the shipped model classifies in the moving leg's frame
            xs = to_moving_frame(model.names, xs, legs, loaded.leg_frame)
        pred = model.predict(xs).labels
        classes = model.classes
        ev = score_predictions(classes, y, pred, model.config.k)
        print(f'shipped model (k = {model.config.k}) on this independent table: '
              f'{100 * ev.mean_recall[0]:.2f} % mean per-class accuracy; per class '
              + ', '.join(f'{c} {100 * r:.1f} %' for c, r in zip(
                  classes, np.diag(ev.recall_matrix(model.config.k)), strict=True)))
    ordering = 'single_leg' in curves and bool(np.all(
        (curves['force'] < curves['single_leg']) & (curves['single_leg'] < curves['whole_body'])))
    ok = best['whole_body'][1] >= TARGET_ACCURACY
    print(f'TARGET whole body held out >= {100 * TARGET_ACCURACY:.0f} %: '
          f'{"PASS" if ok else "FAIL"} ({100 * best["whole_body"][1]:.2f} % at k = '
          f'{best["whole_body"][0]}; {100 * best["whole_body"][2]:.2f} % at k = 3)')
    print(f'TARGET ordering force < single leg < whole body at every k: '
          f'{"PASS" if ordering else "FAIL"}')
    return ok and ordering


def core_cost() -> None:
    from frog_terrain.features import NS_PER_S, ExtractorConfig, StepWindowExtractor
    from frog_terrain.simulator import FrogSimulator
    sim = FrogSimulator(['PS2'], seed=3)
    s = sim.run(500 * 12)
    ex = StepWindowExtractor(ExtractorConfig())
    t0 = time.perf_counter()
    windows = 0
    for i in range(len(s.time_s)):
        windows += len(ex.add_sample(int(round(s.time_s[i] * NS_PER_S)), s.force_n[i, 0],
                                     s.position_rad[i, 0], s.command_rad[i, 0],
                                     s.current_a[i, 0]))
    per = (time.perf_counter() - t0) / len(s.time_s)
    print(f'extractor core: {1e6 * per:.1f} us per 500 Hz sample ({windows} windows), '
          f'{100 * per * 500:.1f} % of one core at 500 Hz')


def latency(args: argparse.Namespace) -> bool:
    from geometry_msgs.msg import WrenchStamped
    import rclpy
    from sensor_msgs.msg import JointState

    from frog_terrain.nodes.sensor_msgs_frog import foot_wrench_msg, joint_state_msg
    from frog_terrain.simulator import JOINT_NAMES, LEGS, FrogSimulator
    from legged_terrain.ros import qos

    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 70))
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    procs = []
    for module in ('feature_extractor', 'substrate_classifier'):
        code = f'import sys; from frog_terrain.nodes.{module} import main; sys.exit(main())'
        procs.append(subprocess.Popen([sys.executable, '-c', code], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    # The listener runs in its own process (no GIL shared with the publisher); both sides use
    # CLOCK_MONOTONIC (time.monotonic_ns), which is system-wide on Linux.
    listener = subprocess.Popen([sys.executable, '-c', _LISTENER], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    seconds = args.latency_s
    sim = FrogSimulator(['PS2'], seed=11)
    s = sim.run(int(seconds * 500))
    rclpy.init()
    node = rclpy.create_node('frog_latency_benchmark')
    states = node.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
    commands = node.create_publisher(JointState, 'joint_commands', qos.SENSOR_PUB)
    wrenches = [node.create_publisher(WrenchStamped, f'{leg}/foot_wrench', qos.SENSOR_PUB)
                for leg in LEGS]
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and not (
            states.get_subscription_count() and commands.get_subscription_count()
            and all(w.get_subscription_count() for w in wrenches)
            and node.count_subscribers('terrain/estimate')
            and node.count_publishers('terrain/estimate')):
        time.sleep(0.05)
    time.sleep(1.0)
    published = {}
    start = time.perf_counter()
    for i in range(len(s.time_s)):
        target = start + i / 500.0
        while time.perf_counter() < target:
            time.sleep(0.0002)
        stamp = 10**9 + i * 2_000_000
        states.publish(joint_state_msg(stamp, JOINT_NAMES, s.position_rad[i, 0],
                                       s.velocity_rad_s[i, 0], s.current_a[i, 0]))
        commands.publish(joint_state_msg(stamp, JOINT_NAMES, s.command_rad[i, 0]))
        for j, pub in enumerate(wrenches):
            pub.publish(foot_wrench_msg(stamp, LEGS[j], s.force_n[i, 0, j]))
        published[stamp] = time.monotonic_ns()
    lag = time.perf_counter() - (start + len(s.time_s) / 500.0)
    time.sleep(1.0)
    for p in [*procs, listener]:
        p.send_signal(signal.SIGINT)
    out, _ = listener.communicate(timeout=15)
    received = []
    hop = {}
    step_at = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4:
            received.append((int(parts[0]), int(parts[1]), parts[2], int(parts[3])))
        elif len(parts) == 3 and parts[0] == 'hop':
            hop[int(parts[2])] = int(parts[1])
        elif len(parts) == 3 and parts[0] == 'step':
            step_at[int(parts[2])] = int(parts[1])
    got = [r for r in received if r[1] in published]
    lat = np.array([(t - published[stamp]) * 1e-9 for t, stamp, _, _ in got])
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
    node.destroy_node()
    rclpy.try_shutdown()
    expected = 4 * int((seconds - 2.0 - 2.4) / 3.2)
    labels = [label for _, _, label, _ in got]
    print(f'published {len(s.time_s)} samples x 6 topics at 500 Hz in {seconds:.0f} s '
          f'(publisher finished {1000 * lag:.1f} ms behind schedule)')
    print(f'received {len(got)} estimates for step windows (about {expected} expected); '
          f'labels {dict(Counter(labels))} (truth PS2)')
    if len(lat) == 0:
        print('TARGET latency <= 5 ms: FAIL (no estimate received)')
        return False
    print(f'latency from publishing the closing sample to receiving terrain/estimate: median '
          f'{1000 * np.median(lat):.2f} ms, p95 {1000 * np.percentile(lat, 95):.2f} ms, max '
          f'{1000 * lat.max():.2f} ms over {len(lat)} steps')
    # One DDS hop of a sensor message (publisher -> another process), measured on the last
    # message of every tick (lh/foot_wrench): the extractor receives the closing sample about
    # this late, so "end to end minus the closing sample's hop" estimates the time from the
    # window closing (in the extractor) to the estimate arriving.
    hops = np.array([(hop[st] - published[st]) * 1e-9 for st in published if st in hop])
    after_close = np.array([(t - hop[stamp]) * 1e-9 for t, stamp, _, _ in got if stamp in hop])
    if len(hops):
        print(f'one sensor hop (source -> listener process): median '
              f'{1000 * np.median(hops):.2f} ms, p95 {1000 * np.percentile(hops, 95):.2f} ms '
              f'over {len(hops)} samples')
    if len(after_close):
        print(f'from the closing sample reaching another process to the estimate: median '
              f'{1000 * np.median(after_close):.2f} ms, p95 '
              f'{1000 * np.percentile(after_close, 95):.2f} ms')
    to_step = np.array([(step_at[st] - published[st]) * 1e-9 for st in step_at
                        if st in published])
    if len(to_step):
        print(f'closing sample published -> step_features received: median '
              f'{1000 * np.median(to_step):.2f} ms, p95 {1000 * np.percentile(to_step, 95):.2f} '
              'ms (feature_extractor + one hop)')
    load = os.getloadavg()
    print(f'machine load average (1, 5, 15 min): {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f} '
          f'on {os.cpu_count()} cores')
    ok = float(np.percentile(lat, 95)) <= TARGET_LATENCY_S
    print(f'TARGET latency <= 5 ms (p95): {"PASS" if ok else "FAIL"}')
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--features', help='evaluate this labelled CSV instead of simulating')
    parser.add_argument('--cv', type=int, default=5)
    parser.add_argument('--seed', type=int, default=7)
    parser.add_argument('--latency-s', type=float, default=25.0,
                        help='seconds of walking streamed for the latency test')
    parser.add_argument('--skip-latency', action='store_true')
    parser.add_argument('--skip-accuracy', action='store_true')
    args = parser.parse_args()
    ok = True
    if not args.skip_accuracy:
        ok &= accuracy(args)
    core_cost()
    if not args.skip_latency:
        ok &= latency(args)
    return 0 if ok else 1


if __name__ == '__main__':
    with perfpage.recorded('frog', 'FROG-I classifier (`benchmarks/frog_benchmark.py`)'):
        sys.exit(main())
