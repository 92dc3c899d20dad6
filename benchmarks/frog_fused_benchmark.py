"""The two seeds fused: FROG-I's held-out accuracy with and without HADE's impedance group.

Usage (with the environment sourced):

    python benchmarks/frog_fused_benchmark.py                    # the paper's counts, seed 0
    python benchmarks/frog_fused_benchmark.py --seed 3 --per-class 82
    python benchmarks/frog_fused_benchmark.py --format json

One simulated table (the FROG-I simulator, every window extracted by the feature extractor's
``StepWindowExtractor`` with the fused layout) is evaluated three times with the same folds
(cross-validation grouped by simulated robot, k = 2..10, the eq. 19 distance): the shipped
feature set (force, position error, current), the same plus the impedance group (k and b per
leg and step, from the leg kinematics and the foot force: ``frog_terrain.impedance_features``),
and the impedance group alone. It also prints the mean identified stiffness and damping of the
moving leg per substrate (what the group carries) against the substrate's Tab. 1 stiffness.
"""

import argparse
import json
import sys
import time

import numpy as np

from frog_terrain.dataset_sim import simulate_feature_table
from frog_terrain.evaluation import K_RANGE, cross_validate
from frog_terrain.features import ExtractorConfig, FeatureLayout
from frog_terrain.knn import DEFAULT_GROUP_WEIGHTS, KnnConfig, feature_group
from frog_terrain.substrates import SUBSTRATE_NAMES, SUBSTRATES

SETS: dict[str, tuple[str, ...]] = {
    'without impedance': ('force', 'error', 'current'),
    'with impedance': ('force', 'error', 'current', 'impedance'),
    'impedance only': ('impedance',),
}


def main(argv: list[str] | None = None) -> int:
    """Simulate, evaluate the three feature sets, print the figures; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--per-class', type=int, default=41,
                        help='windows per substrate (PS4 gets 23/41 of it, as in the paper)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--cv', type=int, default=5, help='folds, grouped by simulated robot')
    parser.add_argument('--weight', type=float, default=1.0,
                        help='eq. (19) weight of the impedance group (default 1, what KnnConfig '
                             'gives a group it does not list; error, current: 0.4)')
    parser.add_argument('--format', choices=('text', 'json'), default='text')
    args = parser.parse_args(argv)
    if args.per_class < 4 or not args.weight > 0.0 or args.cv < 2:
        print('error: --per-class must be >= 4, --weight > 0 and --cv >= 2', file=sys.stderr)
        return 1
    counts = {name: args.per_class for name in SUBSTRATE_NAMES}
    counts['PS4'] = max(int(round(args.per_class * 23 / 41)), 2)
    t0 = time.monotonic()
    extractor = ExtractorConfig(layout=FeatureLayout(impedance=True))
    table = simulate_feature_table(counts, seed=args.seed, extractor=extractor)
    sim_s = time.monotonic() - t0
    robots = {n: len({r for r, y in zip(table.robots, table.labels, strict=True) if y == n})
              for n in SUBSTRATE_NAMES}
    folds = min(args.cv, min(robots.values()))
    if folds < 2:
        print(f'error: --per-class {args.per_class} gives fewer than 2 simulated robots on a '
              'substrate: too few for cross-validation grouped by robot', file=sys.stderr)
        return 1
    config = KnnConfig(group_weights={**DEFAULT_GROUP_WEIGHTS, 'impedance': args.weight})
    groups = [feature_group(n) for n in table.names]
    results = {}
    for label, wanted in SETS.items():
        cols = [i for i, g in enumerate(groups) if g in wanted]
        ev = cross_validate([table.names[i] for i in cols], table.features[:, cols],
                            table.labels, config, K_RANGE, folds, args.seed,
                            groups=table.robots)
        k3 = ev.ks.index(3)
        recall = np.diag(ev.recall_matrix(3))
        results[label] = {
            'features': len(cols),
            'accuracy_by_k': {str(k): float(a) for k, a in zip(ev.ks, ev.mean_recall,
                                                               strict=True)},
            'k3': float(ev.mean_recall[k3]),
            'per_substrate_k3': {c: float(r) for c, r in zip(ev.classes, recall, strict=True)},
            'best_k': ev.best_k, 'best': float(ev.mean_recall[ev.best_index])}
    moving = {}
    for name in SUBSTRATE_NAMES:
        rows = [i for i, y in enumerate(table.labels) if y == name]
        k = [table.features[i, table.names.index(f'impedance_{table.legs[i]}_stiffness')]
             for i in rows]
        b = [table.features[i, table.names.index(f'impedance_{table.legs[i]}_damping')]
             for i in rows]
        moving[name] = {'stiffness_n_per_m': float(np.median(k)),
                        'stiffness_iqr': [float(np.percentile(k, 25)),
                                          float(np.percentile(k, 75))],
                        'damping_n_s_per_m': float(np.median(b)),
                        'ground_stiffness_n_per_m': SUBSTRATES[name].stiffness_n_per_m}
    figures = {'counts': counts, 'robots': robots, 'folds': folds, 'seed': args.seed,
               'impedance_weight': args.weight, 'simulate_s': sim_s,
               'total_s': time.monotonic() - t0, 'sets': results, 'moving_leg': moving}
    if args.format == 'json':
        print(json.dumps(figures, indent=2))
        return 0
    print(f'{len(table.labels)} windows {counts} from {sum(robots.values())} robots, seed '
          f'{args.seed}, {folds} folds grouped by robot, impedance weight {args.weight}; '
          f'simulated in {sim_s:.1f} s')
    print(f'{"feature set":20s} {"n":>3s}  k=3 mean  best (k)   ' + '  '.join(
        f'{c:>5s}' for c in SUBSTRATE_NAMES))
    for label, r in results.items():
        per = '  '.join(f'{100 * r["per_substrate_k3"][c]:5.1f}' for c in SUBSTRATE_NAMES)
        print(f'{label:20s} {r["features"]:3d}  {100 * r["k3"]:7.2f} %  {100 * r["best"]:5.1f} '
              f'({r["best_k"]:2d})  {per}')
    gain = results['with impedance']['k3'] - results['without impedance']['k3']
    print(f'the impedance group changes the k = 3 held-out mean accuracy by {100 * gain:+.2f} '
          'points')
    print('moving leg, median identified k (IQR) and b per substrate, vs the ground k of Tab. 1:')
    for name, m in moving.items():
        lo, hi = m['stiffness_iqr']
        print(f'  {name:5s} k = {m["stiffness_n_per_m"]:7.0f} N/m ({lo:.0f}..{hi:.0f}), '
              f'b = {m["damping_n_s_per_m"]:6.1f} N s/m; ground '
              f'{m["ground_stiffness_n_per_m"]:.0f} N/m')
    print(f'done in {time.monotonic() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
