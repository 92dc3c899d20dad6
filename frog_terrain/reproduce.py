"""``legged-terrain reproduce frog``: the FROG-I paper's Tab. 2 and Tab. 3 from the simulator.

Simulates labelled steps on the five Tab. 1 substrates (by default the paper's counts,
41/41/41/41/23; ``--per-class`` for more in the same ratio), extracts the eq. (15)-(18) features,
and evaluates the multilevel weighted kNN for k = 2..10 in three variants (force signals only,
the single leg that moved, whole body) under three protocols: held out by cross-validation
grouped by simulated robot (``cv``), train = test with the query excluded from its own neighbours
(``tt``, the paper's column: it can fall below k = 3 at k = 2, as the paper's does), and
train = test with the query among its own neighbours (``tt_self``, right at k = 2 by
construction). Writes ``report.md``, the plots, the feature table and a JSON of every figure into
``--out``; ``--format json`` prints that JSON.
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
from frog_terrain.knn import KnnConfig, WeightedKnn, rank_weights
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
    'single_leg': "the leg that moved only (its force, position errors and currents; the "
                  "window's own leg, whichever it is)",
    'whole_body': 'all legs and joints (force, position errors, currents)',
}
PROTOCOLS: dict[str, str] = {
    'cv': 'held out: cross-validation grouped by simulated robot (no robot in both training '
          'and test; standardisation fitted on the training folds)',
    'tt': "train = test, the query excluded from its own neighbours (the paper's protocol "
          'as we read it: its k = 2 result, below k = 3, is possible only this way)',
    'tt_self': 'train = test, the query among its own neighbours (its copy at distance 0 wins '
               'every vote at k = 2)',
}
LEGS = ('rf', 'lf', 'rh', 'lh')


def variant_columns(names: tuple[str, ...], variant: str) -> list[int]:
    """Return the columns of a variant 'force' or 'whole_body' (see ``variant_table``)."""
    if variant == 'force':
        return [i for i, n in enumerate(names) if n.startswith('force_')]
    if variant == 'whole_body':
        return list(range(len(names)))
    raise ValueError(f'variant {variant!r} has no fixed columns; expected force or whole_body')


def variant_table(names: tuple[str, ...], features: npt.NDArray[np.float64],
                  legs: tuple[str, ...], variant: str
                  ) -> tuple[tuple[str, ...], npt.NDArray[np.float64]]:
    """Return the feature names and values (n, d') of a variant.

    'single_leg' takes, for each row, the columns of the leg that moved (the window's own leg),
    renamed ``<group>_moving_<rest>`` so that all rows share one feature space.
    """
    if variant != 'single_leg':
        if variant not in VARIANTS:
            raise ValueError(f'unknown variant {variant!r}; expected one of {tuple(VARIANTS)}')
        cols = variant_columns(names, variant)
        return tuple(names[i] for i in cols), features[:, cols]
    per_leg = {leg: [i for i, n in enumerate(names) if n.split('_')[1] == leg] for leg in LEGS}
    generic = tuple(names[i].replace(f'_{LEGS[0]}_', '_moving_', 1) for i in per_leg[LEGS[0]])
    x = np.empty((features.shape[0], len(generic)))
    for r, leg in enumerate(legs):
        if leg not in per_leg:
            raise ValueError(f'row {r}: moving leg {leg!r} is not one of {LEGS}')
        x[r] = features[r, per_leg[leg]]
    return generic, x


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the reproduction's options."""
    parser.add_argument('--out', default='out/reproduce_frog', help='output folder')
    parser.add_argument('--quick', action='store_true',
                        help='a fast smoke run with few samples (for tests)')
    parser.add_argument('--per-class', type=int, default=41,
                        help="steps per substrate ESBR..PS3 (PS4 gets 23/41 of it, as in the "
                             "paper); default 41, the paper's counts")
    parser.add_argument('--cv', type=int, default=5,
                        help='cross-validation folds, grouped by simulated robot (default 5)')
    parser.add_argument('--format', choices=('text', 'json'), default='text',
                        help='json: print the figures (accuracy_by_k per variant and '
                             'protocol) on stdout, progress on stderr')
    parser.add_argument('--seed', type=int, default=1, help='simulation and fold seed')
    parser.add_argument('--write-model', default=None, metavar='PATH',
                        help='also train the whole-body model (k = 3) on all rows and write it')


RANK_WEIGHTS_TEXT = '(2k + 1 - j) / sum_i (2k + 1 - i), j = 1..k'
"""The vote weight of the j-th nearest neighbour as ``knn.rank_weights`` computes it."""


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
        ax.plot(ks, 100 * results[variant]['tt'].mean_recall, 's--',
                label='ours, train = test (query excluded)')
        ax.plot(ks, 100 * results[variant]['tt_self'].mean_recall, 'x-.',
                label='ours, train = test (query included)')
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
            (100 * results['whole_body']['tt'].recall_matrix(3),
             'ours, train = test (excluded), k = 3'),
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
        f'{v} {p}' for v in VARIANTS for p in (*PROTOCOLS, 'paper')) + ' |'
    lines = [head, '|' + '---|' * (1 + (len(PROTOCOLS) + 1) * len(VARIANTS))]
    for i, k in enumerate(K_RANGE):
        cells = []
        for v in VARIANTS:
            cells += [f'{100 * results[v][p].mean_recall[i]:.2f}' for p in PROTOCOLS]
            cells.append(f'{PAPER_TAB2[v][i]:.2f}')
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
    as_json = getattr(args, 'format', 'text') == 'json'
    log = sys.stderr if as_json else sys.stdout
    per_class = 24 if args.quick else int(args.per_class)
    counts = {name: per_class for name in SUBSTRATE_NAMES}
    counts['PS4'] = max(int(round(per_class * 23 / 41)), 2)
    t0 = time.monotonic()
    print(f'[1/4] simulating steps: {counts}', file=log, flush=True)
    table = simulate_feature_table(counts, seed=args.seed,
                                   progress=lambda m: print('      ' + m, file=log, flush=True))
    robots_per_class = {n: len({r for r, y in zip(table.robots, table.labels, strict=True)
                                if y == n}) for n in SUBSTRATE_NAMES}
    folds = min(int(args.cv), min(robots_per_class.values()))
    if folds < 2:
        print(f'error: --per-class {per_class} gives fewer than 2 simulated robots on a '
              'substrate: too few for cross-validation', file=sys.stderr)
        return 1
    print(f'      {len(table.labels)} windows from {len(set(table.robots))} robots '
          f'{robots_per_class}, {len(table.names)} features in {time.monotonic() - t0:.1f} s'
          + (f'; {folds} folds (a substrate has only {folds} robots)' if folds < args.cv
             else ''), file=log, flush=True)
    write_feature_csv(out / 'features.csv', table.names, table.features, table.labels)
    print('[2/4] evaluating k = 2..10 for three variants and three protocols', file=log,
          flush=True)
    config = KnnConfig()
    results: dict[str, dict[str, Evaluation]] = {}
    for variant in VARIANTS:
        names, x = variant_table(table.names, table.features, table.legs, variant)
        results[variant] = {
            'cv': cross_validate(names, x, table.labels, config, K_RANGE, folds, args.seed,
                                 groups=table.robots),
            'tt': train_equals_test(names, x, table.labels, config, K_RANGE,
                                    include_self=False),
            'tt_self': train_equals_test(names, x, table.labels, config, K_RANGE,
                                         include_self=True),
        }
        r = results[variant]
        print(f'      {variant:10s}: k = 3 held out {100 * r["cv"].mean_recall[1]:.2f} %, '
              f'train = test {100 * r["tt"].mean_recall[1]:.2f} % (query included '
              f'{100 * r["tt_self"].mean_recall[1]:.2f} %); paper {PAPER_TAB2[variant][1]:.2f} %',
              file=log, flush=True)
    print('[3/4] plotting', file=log, flush=True)
    plots = _plot(out, results)
    if args.write_model:
        model = WeightedKnn(table.names, table.features, list(table.labels), KnnConfig(k=3))
        from frog_terrain.model import save_model
        model_id = save_model(args.write_model, model)
        print(f'      wrote the whole-body model {args.write_model} ({model_id[:16]}); the '
              'shipped model is trained on walks instead: python -m frog_terrain.live_training',
              file=log)
    print('[4/4] writing the report', file=log, flush=True)
    figures: dict[str, object] = {
        v: {kind: {'accuracy_by_k': dict(zip(map(str, K_RANGE),
                                             map(float, r.mean_recall), strict=True)),
                   'overall_accuracy_by_k': dict(zip(map(str, K_RANGE),
                                                     map(float, r.accuracy), strict=True)),
                   'best_k': r.best_k, 'confusion_k3': r.confusion[1].tolist()}
            for kind, r in results[v].items()}
        for v in VARIANTS}
    figures['protocols'] = dict(PROTOCOLS)
    figures['counts'] = counts
    figures['robots'] = robots_per_class
    figures['folds'] = folds
    figures['classes'] = list(SUBSTRATE_NAMES)
    figures['rank_weights'] = RANK_WEIGHTS_TEXT
    text = json.dumps(figures, indent=2)
    (out / 'results.json').write_text(text, encoding='utf-8')
    _report(out, args, counts, results, plots, time.monotonic() - t0, folds)
    print(f'done in {time.monotonic() - t0:.1f} s: {out / "report.md"}', file=log, flush=True)
    if as_json:
        print(text)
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


def _close_pair() -> tuple[str, str, float]:
    """Return the two Tab. 1 substrates closest in compliance and their relative difference."""
    best = ('', '', np.inf)
    for i, a in enumerate(SUBSTRATE_NAMES):
        for b in SUBSTRATE_NAMES[i + 1:]:
            ca, cb = SUBSTRATES[a].compliance_m_per_n, SUBSTRATES[b].compliance_m_per_n
            rel = abs(ca - cb) / min(ca, cb)
            if rel < best[2]:
                best = (a, b, rel)
    return best


def _report(out: Path, args: argparse.Namespace, counts: dict[str, int],
            results: dict[str, dict[str, Evaluation]], plots: list[str],
            elapsed_s: float, folds: int) -> None:
    """Write report.md; every figure and every claim in it is computed from the results."""
    wb = results['whole_body']
    wb_cv = wb['cv']
    order = [all(results['force'][p].mean_recall[i] < results['single_leg'][p].mean_recall[i]
                 < wb[p].mean_recall[i] for i in range(len(K_RANGE))) for p in PROTOCOLS]
    paper_k2_below_k3 = PAPER_TAB2['whole_body'][0] < PAPER_TAB2['whole_body'][1]
    tt_k2, tt_k3 = wb['tt'].mean_recall[0], wb['tt'].mean_recall[1]
    self_k2 = wb['tt_self'].mean_recall[0]
    decline = [float(r) for r in 100 * wb_cv.mean_recall]
    falls = decline[1] >= decline[-1]
    a, b, rel = _close_pair()
    cv3 = 100 * wb_cv.recall_matrix(3)
    ia, ib = SUBSTRATE_NAMES.index(a), SUBSTRATE_NAMES.index(b)
    recalls = np.diag(cv3)
    easiest = SUBSTRATE_NAMES[int(np.argmax(recalls))]
    hardest = SUBSTRATE_NAMES[int(np.argmin(recalls))]
    w3 = rank_weights(3)
    command = (f'legged-terrain reproduce frog --out {args.out}'
               f'{" --quick" if args.quick else ""} --per-class {args.per_class} --cv {args.cv} '
               f'--seed {args.seed}')
    lines = [
        '# FROG-I substrate classification: reproduction of Tab. 2 and Tab. 3',
        '',
        f'Command: `{command}` ({elapsed_s:.0f} s).',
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
        sub = SUBSTRATES[name]
        lines.append(f'| {name} | {sub.compliance_m_per_n:.4g} | {sub.hunt_crossley_damping:g} | '
                     f'{sub.mu_kinetic:g} | {sub.mu_viscous:g} | {sub.mu_static:g} | '
                     f'{counts[name]} |')
    paper_counts = all(counts[n] == c for n, c in
                       {'ESBR': 41, 'PS1': 41, 'PS2': 41, 'PS3': 41, 'PS4': 23}.items())
    lines += [
        '',
        f'{sum(counts.values())} rows, '
        + ("the paper's counts (41 per substrate, 23 on PS4)" if paper_counts
           else "more than the paper's 41/23, in its ratio") + '. '
        'One row per touchdown of any leg: a 2.2 s window over its colliding and stance phases, '
        'features of eqs. (15)-(18) (force thresholds 3 V through the FSR calibration, position '
        "error thresholds +/-1 deg). Each simulated robot (own payload, centre of mass, FSR "
        'gains, noise) walks one gait cycle and gives one row per leg; the step-to-step '
        'variability (local ground height, local substrate parameters, stride, step height) is '
        "the simulator's `FrogConfig` (docs/frog_terrain.md says why these values).",
        '',
        '## Tab. 2: mean per-class correct rate (%) by k',
        '',
        'Protocols: ' + '; '.join(f'**{p}**: {d}' for p, d in PROTOCOLS.items())
        + f' ({folds} folds); **paper**: its Tab. 2. Variants: ' + '; '.join(
            f'**{v}**: {d}' for v, d in VARIANTS.items()) + '.',
        '',
        *_table2(results),
        '',
        f'![accuracy by k]({plots[0]})',
        '',
        'Ordering force < single leg < whole body at every k: '
        + ', '.join(f'{p} **{"yes" if ok else "no"}**' for p, ok in
                    zip(PROTOCOLS, order, strict=True)) + '. '
        f'Whole body, held out: best k = {wb_cv.best_k}, '
        f'{100 * wb_cv.mean_recall[wb_cv.best_index]:.2f} %; k = 3: {decline[1]:.2f} %, '
        f'k = 10: {decline[-1]:.2f} % (it {"falls" if falls else "rises"} with k; the paper\'s '
        f'from {PAPER_TAB2["whole_body"][1]:.2f} % to {PAPER_TAB2["whole_body"][-1]:.2f} %).',
        '',
        '## Tab. 3: confusion matrix, whole body, k = 3 (% of each true class)',
        '',
        'Ours, held out (cv):',
        '',
        *_matrix(cv3),
        '',
        'Ours, train = test, query excluded (tt):',
        '',
        *_matrix(100 * wb['tt'].recall_matrix(3)),
        '',
        'Paper (Tab. 3):',
        '',
        *_matrix(PAPER_TAB3),
        '',
        f'![confusion matrices]({plots[1]})',
        '',
        '## Where and why ours differ from the paper',
        '',
        f'- **Train = test.** With the query among its own neighbours its copy is the nearest '
        f'at distance 0 with the largest rank weight ({w3[0]:.3f} of 1 at k = 3), so k = 2 '
        f'gives {100 * self_k2:.2f} %. The paper\'s k = 2 ({PAPER_TAB2["whole_body"][0]:.2f} %) '
        f'is {"below" if paper_k2_below_k3 else "above"} its k = 3 '
        f'({PAPER_TAB2["whole_body"][1]:.2f} %), which is possible only with the query left '
        f'out of its own neighbours; done so, ours give k = 2 {100 * tt_k2:.2f} % and k = 3 '
        f'{100 * tt_k3:.2f} %. The other rows of the same robot (its other legs) still vote '
        f'there, so tt is {"above" if tt_k3 > wb_cv.mean_recall[1] else "not above"} the held-'
        f'out cv ({decline[1]:.2f} % at k = 3), the figure to trust for a new robot.',
        f'- **The closest pair of Tab. 1** in compliance is {a}/{b} ({100 * rel:.1f} % apart); '
        f'held out at k = 3 {a} -> {b} is {cv3[ia, ib]:.1f} % and {b} -> {a} {cv3[ib, ia]:.1f} % '
        f'(the paper: {PAPER_TAB3[ia][ib]:.1f} % and {PAPER_TAB3[ib][ia]:.1f} %). Our largest '
        f'held-out confusions at k = 3: {_top_confusions(wb_cv)}.',
        f'- **Per substrate**, held out at k = 3, the best recognised is {easiest} '
        f'({recalls.max():.1f} %) and the worst {hardest} ({recalls.min():.1f} %).',
        "- **The absolute level** depends on the simulator's step-to-step variability and "
        'sensor noise, chosen (docs/frog_terrain.md), not measured on the robot.',
        f'- **Eq. (20)**, the rank-weighted vote, is not printed in the paper (only "larger '
        'weights are assigned to smaller distances"); `frog_terrain.knn.rank_weights` uses '
        f'{RANK_WEIGHTS_TEXT}: at k = 3 {", ".join(f"{v:.3f}" for v in w3)}. With (k + 1 - j) '
        'the nearest alone would tie the two others at k = 3.',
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


__all__ = ['PAPER_TAB2', 'PAPER_TAB3', 'PROTOCOLS', 'RANK_WEIGHTS_TEXT', 'VARIANTS',
           'add_arguments', 'main', 'run', 'variant_columns', 'variant_table']
