"""``legged-terrain reproduce frog``: the FROG-I paper's Tab. 2 and Tab. 3 from the simulator.

Simulates labelled steps on the five Tab. 1 substrates (class sizes in the paper's 41:23 ratio),
extracts the eq. (15)-(18) features, and evaluates the multilevel weighted kNN for k = 2..10 in
three variants (force signals only, single leg rf, whole body), both held out (stratified
cross-validation) and train = test as the paper did. Writes ``report.md``, the plots, the feature
table and a JSON of every figure into ``--out``.
"""

import argparse
import json
import os
from pathlib import Path
import sys
import time

import numpy as np
import numpy.typing as npt

from frog_terrain.dataset import write_feature_csv
from frog_terrain.dataset_sim import simulate_feature_table
from frog_terrain.evaluation import K_RANGE, Evaluation, cross_validate, train_equals_test
from frog_terrain.knn import KnnConfig, WeightedKnn
from frog_terrain.substrates import SUBSTRATE_NAMES, SUBSTRATES

# The paper's Tab. 2 (average correct rate, %, k = 2..10) and Tab. 3 (k = 3, whole body, %).
PAPER_TAB2: dict[str, tuple[float, ...]] = {
    'force': (76.61, 72.66, 72.39, 71.30, 65.56, 65.28, 64.31, 63.82, 63.82),
    'single_leg': (85.58, 86.07, 82.86, 81.78, 80.42, 78.47, 77.50, 78.47, 77.99),
    'whole_body': (91.71, 93.17, 88.40, 88.29, 88.29, 86.83, 85.85, 85.85, 84.39),
}
PAPER_TAB3: tuple[tuple[float, ...], ...] = (
    (95.1, 2.4, 0.0, 2.4, 0.0),
    (0.0, 92.6, 7.3, 0.0, 0.0),
    (7.3, 7.3, 85.3, 0.0, 0.0),
    (0.0, 7.3, 0.0, 92.7, 0.0),
    (0.0, 0.0, 0.0, 0.0, 100.0),
)
VARIANTS: dict[str, str] = {
    'force': 'force signals of the four feet only',
    'single_leg': 'the rf leg only (its force, position errors and currents)',
    'whole_body': 'all legs and joints (force, position errors, currents)',
}
SINGLE_LEG = 'rf'


def variant_columns(names: tuple[str, ...], variant: str) -> list[int]:
    """Return the columns of a variant: 'force', 'single_leg' (leg rf) or 'whole_body'."""
    if variant == 'force':
        return [i for i, n in enumerate(names) if n.startswith('force_')]
    if variant == 'single_leg':
        return [i for i, n in enumerate(names) if n.split('_')[1] == SINGLE_LEG]
    if variant == 'whole_body':
        return list(range(len(names)))
    raise ValueError(f'unknown variant {variant!r}; expected one of {tuple(VARIANTS)}')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the reproduction's options."""
    parser.add_argument('--out', default='out/reproduce_frog', help='output folder')
    parser.add_argument('--quick', action='store_true',
                        help='a fast smoke run with few samples (for tests)')
    parser.add_argument('--per-class', type=int, default=164,
                        help='steps per substrate ESBR..PS3 (PS4 gets 23/41 of it, as in the '
                             'paper); default 164 = 41 per leg')
    parser.add_argument('--cv', type=int, default=5, help='cross-validation folds (default 5)')
    parser.add_argument('--seed', type=int, default=1, help='simulation and fold seed')
    parser.add_argument('--write-model', default=None, metavar='PATH',
                        help='also train the whole-body model (k = 3) on all rows and write it')


def _fmt(values: npt.ArrayLike) -> list[str]:
    """Format accuracies as percentages."""
    return [f'{100 * v:.2f}' for v in np.asarray(values)]


def _plot(out: Path, results: dict[str, dict[str, Evaluation]]) -> list[str]:
    """Draw accuracy-vs-k (ours held out, ours train = test, paper) and the confusion matrix."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    files = []
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    ks = list(K_RANGE)
    for ax, variant in zip(axes, VARIANTS, strict=True):
        ax.plot(ks, 100 * results[variant]['cv'].mean_recall, 'o-', label='ours, held out (CV)')
        ax.plot(ks, 100 * results[variant]['tt'].mean_recall, 's--', label='ours, train = test')
        ax.plot(ks, PAPER_TAB2[variant], '^:', label='paper (train = test)')
        ax.set_title(variant.replace('_', ' '))
        ax.set_xlabel('k')
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel('mean per-class correct rate, %')
    axes[0].legend(loc='lower left', fontsize=8)
    fig.suptitle('Tab. 2 / Fig. 6: average correct rate of the five substrates by k')
    fig.tight_layout()
    fig.savefig(out / 'tab2_accuracy_by_k.png', dpi=110)
    plt.close(fig)
    files.append('tab2_accuracy_by_k.png')
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    mats = [(100 * results['whole_body']['cv'].recall_matrix(3), 'ours, held out, k = 3'),
            (100 * results['whole_body']['tt'].recall_matrix(3), 'ours, train = test, k = 3'),
            (np.array(PAPER_TAB3), 'paper, Tab. 3')]
    for ax, (mat, title) in zip(axes, mats, strict=True):
        ax.imshow(mat, vmin=0, vmax=100, cmap='Blues')
        for i in range(5):
            for j in range(5):
                ax.text(j, i, f'{mat[i, j]:.1f}', ha='center', va='center', fontsize=8,
                        color='white' if mat[i, j] > 60 else 'black')
        ax.set_xticks(range(5), SUBSTRATE_NAMES)
        ax.set_yticks(range(5), SUBSTRATE_NAMES)
        ax.set_xlabel('predicted')
        ax.set_title(title)
    axes[0].set_ylabel('true')
    fig.tight_layout()
    fig.savefig(out / 'tab3_confusion.png', dpi=110)
    plt.close(fig)
    files.append('tab3_confusion.png')
    return files


def _table2(results: dict[str, dict[str, Evaluation]]) -> list[str]:
    """Return the markdown lines of Tab. 2, ours (held out, train = test) next to the paper."""
    head = '| k | ' + ' | '.join(
        f'{v} CV | {v} train=test | {v} paper' for v in VARIANTS) + ' |'
    lines = [head, '|' + '---|' * (1 + 3 * len(VARIANTS))]
    for i, k in enumerate(K_RANGE):
        cells = []
        for v in VARIANTS:
            cells += [f'{100 * results[v]["cv"].mean_recall[i]:.2f}',
                      f'{100 * results[v]["tt"].mean_recall[i]:.2f}', f'{PAPER_TAB2[v][i]:.2f}']
        lines.append(f'| {k} | ' + ' | '.join(cells) + ' |')
    return lines


def _matrix(mat: npt.ArrayLike) -> list[str]:
    """Return a confusion matrix (%) as markdown lines."""
    m = np.asarray(mat)
    lines = ['| true \\ predicted | ' + ' | '.join(SUBSTRATE_NAMES) + ' |',
             '|---|' + '---|' * len(SUBSTRATE_NAMES)]
    for name, row in zip(SUBSTRATE_NAMES, m, strict=True):
        lines.append(f'| {name} | ' + ' | '.join(f'{v:.1f}' for v in row) + ' |')
    return lines


def run(args: argparse.Namespace) -> int:
    """Run the reproduction; return the exit status."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    per_class = 24 if args.quick else int(args.per_class)
    if per_class < 2 * args.cv:
        print(f'error: --per-class {per_class} is too small for {args.cv} folds',
              file=sys.stderr)
        return 1
    counts = {name: per_class for name in SUBSTRATE_NAMES}
    counts['PS4'] = max(int(round(per_class * 23 / 41)), args.cv * 2)
    t0 = time.monotonic()
    print(f'[1/4] simulating steps: {counts}', flush=True)
    table = simulate_feature_table(counts, seed=args.seed,
                                   progress=lambda m: print('      ' + m, flush=True))
    print(f'      {len(table.labels)} windows, {len(table.names)} features in '
          f'{time.monotonic() - t0:.1f} s', flush=True)
    write_feature_csv(out / 'features.csv', table.names, table.features, table.labels)
    print('[2/4] evaluating k = 2..10 for three variants, held out and train = test',
          flush=True)
    config = KnnConfig()
    results: dict[str, dict[str, Evaluation]] = {}
    for variant in VARIANTS:
        cols = variant_columns(table.names, variant)
        names = tuple(table.names[i] for i in cols)
        x = table.features[:, cols]
        results[variant] = {
            'cv': cross_validate(names, x, table.labels, config, K_RANGE, args.cv, args.seed),
            'tt': train_equals_test(names, x, table.labels, config, K_RANGE),
        }
        best = results[variant]['cv']
        same = results[variant]['tt']
        print(f'      {variant:10s}: held out best k = {best.best_k}, '
              f'{100 * best.mean_recall[best.best_index]:.2f} %; k = 3: '
              f'{100 * best.mean_recall[1]:.2f} % '
              f'(train = test {100 * same.mean_recall[1]:.2f} %)',
              flush=True)
    print('[3/4] plotting', flush=True)
    plots = _plot(out, results)
    if args.write_model:
        model = WeightedKnn(table.names, table.features, list(table.labels), KnnConfig(k=3))
        from frog_terrain.model import save_model
        model_id = save_model(args.write_model, model)
        print(f'      wrote the whole-body model {args.write_model} ({model_id[:16]})')
    print('[4/4] writing the report', flush=True)
    figures = {
        v: {kind: {'accuracy_by_k': dict(zip(map(str, K_RANGE),
                                             map(float, r.mean_recall), strict=True)),
                   'overall_accuracy_by_k': dict(zip(map(str, K_RANGE),
                                                     map(float, r.accuracy), strict=True)),
                   'best_k': r.best_k, 'confusion_k3': r.confusion[1].tolist()}
            for kind, r in results[v].items()}
        for v in VARIANTS}
    figures['counts'] = counts
    figures['classes'] = list(SUBSTRATE_NAMES)
    (out / 'results.json').write_text(json.dumps(figures, indent=2), encoding='utf-8')
    _report(out, args, counts, results, plots, time.monotonic() - t0)
    print(f'done in {time.monotonic() - t0:.1f} s: {out / "report.md"}', flush=True)
    return 0


def _top_confusions(ev: Evaluation, n: int = 3) -> str:
    """Return the n largest off-diagonal shares of the k = 3 confusion matrix as text."""
    m = 100 * ev.recall_matrix(3)
    cells = [(m[i, j], ev.classes[i], ev.classes[j]) for i in range(len(ev.classes))
             for j in range(len(ev.classes)) if i != j and m[i, j] > 0]
    cells.sort(reverse=True)
    if not cells:
        return 'none'
    return ', '.join(f'{t} -> {p} {v:.1f} %' for v, t, p in cells[:n])


def _report(out: Path, args: argparse.Namespace, counts: dict[str, int],
            results: dict[str, dict[str, Evaluation]], plots: list[str],
            elapsed_s: float) -> None:
    """Write report.md."""
    wb_cv = results['whole_body']['cv']
    order_ok = all(
        results['force']['cv'].mean_recall[i] < results['single_leg']['cv'].mean_recall[i]
        < wb_cv.mean_recall[i] for i in range(len(K_RANGE)))
    lines = [
        '# FROG-I substrate classification: reproduction of Tab. 2 and Tab. 3',
        '',
        f'Command: `legged-terrain reproduce frog --out {args.out}'
        f'{" --quick" if args.quick else ""} --seed {args.seed}` ({elapsed_s:.0f} s).',
        '',
        '## Data',
        '',
        'Steps simulated with `frog_terrain.simulator` (55 kg quadruped, pitch-pitch legs under '
        'PD position control, compliant prismatic toes with an FSR, Hunt-Crossley contact '
        'eq. (4), '
        'friction eqs. (11)-(14), crawl gait rf-lh-lf-rh at 0.06 m/s) on the Tab. 1 substrates:',
        '',
        '| substrate | c (m/N) | lambda (N s/m^2) | mu_c | mu_v | mu_s | steps |',
        '|---|---|---|---|---|---|---|',
    ]
    for name in SUBSTRATE_NAMES:
        s = SUBSTRATES[name]
        lines.append(f'| {name} | {s.compliance_m_per_n:.4g} | {s.hunt_crossley_damping:g} | '
                     f'{s.mu_kinetic:g} | {s.mu_viscous:g} | {s.mu_static:g} | {counts[name]} |')
    lines += [
        '',
        'One row per touchdown of any leg: a 2.2 s window over its colliding and stance phases, '
        'features of eqs. (15)-(18) (force thresholds 3 V through the FSR calibration, position '
        "error thresholds +/-1 deg). Each substrate's steps come from several independent "
        "simulated robots (own payload, centre of mass, FSR gains, noise), and the paper's "
        'class ratio 41:23 (PS4 smaller) is kept.',
        '',
        '## Tab. 2: mean per-class correct rate (%) by k',
        '',
        f'CV = stratified {args.cv}-fold cross-validation (standardisation fitted on the training '
        'folds only); train=test = trained and tested on the same rows, as the paper did; '
        "paper = the paper's Tab. 2. Variants: " + '; '.join(
            f'**{v}**: {d}' for v, d in VARIANTS.items()) + '.',
        '',
        *_table2(results),
        '',
        f'![accuracy by k]({plots[0]})',
        '',
        f'Ordering force < single leg < whole body, held out, at every k: '
        f'**{"yes" if order_ok else "no"}**. Whole body, held out: best k = {wb_cv.best_k}, '
        f'{100 * wb_cv.mean_recall[wb_cv.best_index]:.2f} % (k = 3: '
        f'{100 * wb_cv.mean_recall[1]:.2f} %).',
        '',
        '## Tab. 3: confusion matrix, whole body, k = 3 (% of each true class)',
        '',
        'Ours, held out:',
        '',
        *_matrix(100 * wb_cv.recall_matrix(3)),
        '',
        'Ours, train = test:',
        '',
        *_matrix(100 * results['whole_body']['tt'].recall_matrix(3)),
        '',
        'Paper (Tab. 3):',
        '',
        *_matrix(PAPER_TAB3),
        '',
        f'![confusion matrices]({plots[1]})',
        '',
        '## Where and why ours differ from the paper',
        '',
        '- **Train = test inflates accuracy.** With the test row inside the training set its '
        'own copy is the nearest neighbour at distance 0 and carries the largest rank weight, so '
        "k = 2 gives 100 % by construction and small k stay near it; the paper's 93.17 % at "
        'k = 3 is such a figure. The held-out columns are the ones to trust.',
        '- **PS1 and PS2 are close** (c 2.000e-5 vs 2.174e-5 m/N, lambda 5000 vs 6000, mu within '
        "0.02-0.05); the paper's Tab. 3 confuses them at 7.3 %. Our largest held-out "
        f'confusions at k = 3: {_top_confusions(wb_cv)}.',
        '- **PS4 is easy** for both: it sits at the end of Tab. 1 (7.5 times the compliance of '
        'PS3).',
        '- **The absolute level** depends on how much step-to-step variability and sensor noise '
        "the simulator injects (its `FrogConfig`), which we chose, not measured; the paper's "
        'variability is unknown. The shape (force < single leg < whole body, decline with k, '
        'PS1/PS2 confusion) is what this reproduction can claim.',
        '- **Eq. (20)** (the rank-weighted vote) is not printed in the paper; we use the linear '
        'rank weights (k + 1 - j) of `frog_terrain.knn`, so the decline with k may differ.',
        '',
    ]
    (out / 'report.md').write_text('\n'.join(lines), encoding='utf-8')


def main(argv: list[str] | None = None) -> int:
    """Run as ``python -m frog_terrain.reproduce``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == '__main__':
    os.environ.setdefault('MPLBACKEND', 'Agg')
    sys.exit(main())


__all__ = ['PAPER_TAB2', 'PAPER_TAB3', 'VARIANTS', 'add_arguments', 'main', 'run',
           'variant_columns']
