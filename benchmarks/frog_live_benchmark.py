"""FROG-I live accuracy against the number of crossing walks the model learns from; no assert.

Usage (with the environment sourced):

    python benchmarks/frog_live_benchmark.py            # 512, 2,048, 4,096 walks; about 15 min
    python benchmarks/frog_live_benchmark.py --quick    # 256 walks, one test seed; about 2 min

The shipped model (``frog_terrain/data/frog_default_model.npz``) is trained by
``frog_terrain.live_training`` on 512 walks that change substrate every 3.5 to 6 s (seeds 21
and 22, 256 walks each). This benchmark runs the same code path on more walks of the same
design (``training_walks(256, seed)`` for each of ``--train-seeds`` in order; a model of N
walks takes the first N / 256 seeds) and scores each model, at each k of ``--ks``, on the
demo's walks (``demo_walks()``: a change every 4 s, every ordered pair of substrates)
simulated at each of ``--test-seeds`` (none of them a training seed), exactly as
``python -m frog_terrain.live_training --evaluate`` does for one model. It prints the mean
per-substrate accuracy over the test seeds and the changes recognised within 2 windows, then,
for ``--subsets`` random choices of as many walks as the smallest model out of the largest set,
the same mean (how much one model's figure depends on which simulated robots it learnt from),
and the query time of each model's kNN. A run of the defaults writes its output into
docs/performance.md (section ``frog-live-walks``).
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import perfpage  # noqa: E402

from frog_terrain.classifier_frame import to_moving_frame  # noqa: E402
from frog_terrain.dataset_sim import WalkWindows, simulate_walks  # noqa: E402
from frog_terrain.knn import KnnConfig  # noqa: E402
from frog_terrain.live_training import (  # noqa: E402
    LEG_FRAME,
    concatenate_windows,
    demo_walks,
    evaluate_live,
    train_live_model,
    training_walks,
)

WALKS_PER_SEED = 256
DEFAULT_TRAIN_SEEDS = (21, 22, 23, 24, 25, 26, 27, 28, 121, 122, 123, 124, 125, 126, 127, 128)


def simulate_training_seed(seed: int) -> WalkWindows:
    """Simulate the 256 training walks of one seed (worker)."""
    return simulate_walks(training_walks(WALKS_PER_SEED, seed), seed=seed, max_batch=128)


def simulate_test_seed(seed: int) -> WalkWindows:
    """Simulate the demo's walks at one test seed (worker)."""
    return simulate_walks(demo_walks(), seed=seed)


def subset(windows: WalkWindows, n_walks: int, rng: np.random.Generator) -> WalkWindows:
    """Return the windows of ``n_walks`` walks of ``windows`` chosen at random."""
    chosen = rng.choice(np.unique(windows.walk), size=n_walks, replace=False)
    keep = np.isin(windows.walk, chosen)
    pick = np.flatnonzero(keep)
    return WalkWindows(windows.names, windows.features[pick],
                       tuple(windows.labels[i] for i in pick),
                       tuple(windows.legs[i] for i in pick), windows.walk[pick],
                       windows.touchdown_s[pick], windows.since_change[pick])


def score(windows: WalkWindows, k: int, tests: list[WalkWindows]) -> tuple[float, int, int,
                                                                          float, int]:
    """Train on ``windows`` with k neighbours; return (mean accuracy over the test seeds,
    changes within 2 windows, changes, kNN query ms, training windows)."""
    model = train_live_model(windows, KnnConfig(k=k))
    walks = demo_walks()
    means, within, changes = [], 0, 0
    for test in tests:
        figures = evaluate_live(model, walks, test, LEG_FRAME)
        means.append(figures['mean_accuracy'])
        within += figures['changes_within_2']
        changes += figures['changes']
    probe = tests[0]
    rows = to_moving_frame(probe.names, probe.features, probe.legs, LEG_FRAME)[:100]
    t0 = time.perf_counter()
    for row in rows:
        model.predict(row[None, :])
    query_ms = (time.perf_counter() - t0) / len(rows) * 1000.0
    return float(np.mean(means)), within, changes, query_ms, model.n_samples


def main(argv: list[str] | None = None) -> int:
    """Simulate, train, score and print; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--train-seeds', type=int, nargs='+', default=list(DEFAULT_TRAIN_SEEDS))
    parser.add_argument('--walks', type=int, nargs='+', default=[512, 2048, 4096],
                        help='training walks of each model, multiples of 256')
    parser.add_argument('--ks', type=int, nargs='+', default=[3, 7])
    parser.add_argument('--test-seeds', type=int, nargs='+', default=[31, 41, 61, 71, 81, 91])
    parser.add_argument('--subsets', type=int, default=4)
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--quick', action='store_true',
                        help='one model of 256 walks, k = 3, one test seed, no subsets')
    args = parser.parse_args(argv)
    if args.quick:
        args.walks, args.ks, args.test_seeds, args.subsets = [256], [3], [31], 0
        args.train_seeds = args.train_seeds[:1]
    if any(n <= 0 or n % WALKS_PER_SEED for n in args.walks):
        parser.error(f'--walks must be positive multiples of {WALKS_PER_SEED}')
    needed = max(args.walks) // WALKS_PER_SEED
    if needed > len(args.train_seeds):
        parser.error(f'{max(args.walks)} walks need {needed} --train-seeds')
    if set(args.train_seeds[:needed]) & set(args.test_seeds):
        parser.error('a test seed is also a training seed (the same simulated robots)')
    if args.jobs < 1 or args.subsets < 0 or any(k < 1 for k in args.ks):
        parser.error('--jobs and --ks must be >= 1, --subsets >= 0')
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:   # every simulation at once
        training = [pool.submit(simulate_training_seed, s) for s in args.train_seeds[:needed]]
        testing = [pool.submit(simulate_test_seed, s) for s in args.test_seeds]
        parts = [f.result() for f in training]
        tests = [f.result() for f in testing]
    print(f"== FROG-I live accuracy on the demo's walks (a change every 4 s, every ordered pair) "
          f'at test seeds {", ".join(map(str, args.test_seeds))}: mean per-substrate accuracy '
          f'over them; training walks of training_walks(256, seed) for seeds '
          f'{", ".join(map(str, args.train_seeds[:needed]))} (simulated in '
          f'{time.perf_counter() - t0:.0f} s on {args.jobs} processes)', flush=True)
    for n in args.walks:
        windows = concatenate_windows(parts[:n // WALKS_PER_SEED])
        for k in args.ks:
            mean, within, changes, query_ms, rows = score(windows, k, tests)
            print(f'{n:5d} walks, k = {k}: mean {100 * mean:5.1f} %, changes within 2 windows '
                  f'{within} of {changes}; {rows} training windows, kNN query {query_ms:.1f} ms',
                  flush=True)
    if args.subsets:
        largest = concatenate_windows(parts)
        n = min(args.walks)
        rng = np.random.default_rng(0)
        means = [score(subset(largest, n, rng), min(args.ks), tests)[0]
                 for _ in range(args.subsets)]
        print(f'{args.subsets} random choices of {n} of the {len(parts) * WALKS_PER_SEED} walks, '
              f'k = {min(args.ks)}: mean ' + ', '.join(f'{100 * m:.1f}' for m in means)
              + ' %', flush=True)
    return 0


if __name__ == '__main__':
    if len(sys.argv) > 1:          # only a run of the defaults writes the performance page
        sys.exit(main())
    with perfpage.recorded('frog-live-walks', 'FROG-I live accuracy against the training '
                                              'walks (`benchmarks/frog_live_benchmark.py`)'):
        sys.exit(main())
