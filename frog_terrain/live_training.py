"""The shipped FROG-I model: trained on what the live graph sees, calibrated on held-out walks.

Why a model trained on the reproduction's table falls short live: that table holds one gait
cycle per robot, from the second half cycle of walking on (so that no two rows are twins), while
the live graph classifies every window of a walk: the first ones (the body sway still ramping
in), the ones long after (the walk's state drifts over the cycles) and the ones just after a
change of substrate. Those windows lie outside what the model saw, and PS1/PS2/ESBR, the close
substrates, are then confused (measured in docs/frog_terrain.md).

So the shipped model is trained on walks as the ``frog_simulator`` node runs them
(``dataset_sim.simulate_walks``): a fresh robot stands 2 s and walks, on one substrate or with
one change of substrate at a random time; every window whose whole span lies on one substrate is
a row (windows across a change are left out: they belong to no class). Its confidence is
calibrated (``knn.fit_calibration``) on cross-validation grouped by walk, and a window farther
from every training row than held-out windows ever are is 'unknown'. Every window is taken in its
moving leg's frame (``classifier_frame``): the demo's windows all lie within 4 s of a change,
where PS1 reached from PS2 or PS3 looks like them for seconds; pooling the four legs' windows
into one pattern per substrate gives four times the windows of such transitions (measured in
docs/frog_terrain.md).

``python -m frog_terrain.live_training PATH [--report DIR]`` writes such a model (by default
two seeds of 256 walks each, about 20 minutes on a loaded machine) and measures it on held-out
walks (new seed): per-substrate accuracy, the windows each change of substrate took, and the
reliability of the confidence per decile.
"""

import argparse
from collections.abc import Sequence
import sys
import time

import numpy as np
import numpy.typing as npt

from frog_terrain.classifier_frame import CRAWL_ORDER, to_moving_frame
from frog_terrain.dataset_sim import Walk, WalkWindows, simulate_walks
from frog_terrain.evaluation import held_out_votes
from frog_terrain.knn import KnnConfig, WeightedKnn, fit_calibration
from frog_terrain.substrates import SUBSTRATE_NAMES

DEMO_SEGMENT_S = 4.0
"""Message time on each substrate of a demo walk after the first, s (two windows fit in it)."""
LEG_FRAME = CRAWL_ORDER
"""Gait order of the moving leg's frame the shipped model classifies in (rf, lh, lf, rh)."""
STANDING_S = 2.0
"""Standing time of a fresh simulated robot before it walks, s (the node's default)."""


def training_walks(n_walks: int, seed: int, duration_s: float = 22.0) -> list[Walk]:
    """Return ``n_walks`` walks that change substrate every 3.5..6 s (uniform), at random.

    Walk r starts on substrate r mod 5 (every substrate starts as many walks) after the robot's
    standing time; each next substrate is drawn uniformly among the other four, so that every
    ordered pair of substrates is a change of many walks.
    """
    rng = np.random.default_rng(seed)
    n = len(SUBSTRATE_NAMES)
    walks = []
    for r in range(n_walks):
        current = r % n
        segments = [(SUBSTRATE_NAMES[current], 0.0)]
        t = STANDING_S + float(rng.uniform(3.5, 6.0))
        while t < duration_s - 2.0:
            current = (current + int(rng.integers(1, n))) % n
            segments.append((SUBSTRATE_NAMES[current], round(t, 3)))
            t += float(rng.uniform(3.5, 6.0))
        walks.append(Walk(tuple(segments), duration_s))
    return walks


def demo_walks(substrates: Sequence[str] = SUBSTRATE_NAMES,
               segment_s: float = DEMO_SEGMENT_S) -> list[Walk]:
    """Return one walk per substrate that together change once between every ordered pair.

    With n substrates, walk a starts on substrate a and changes by 1, 2, ..., n - 1 places in
    the given order (mod n): over the n walks each change of difference d starts once from
    every substrate, so the n (n - 1) changes are every ordered pair (20 for Tab. 1's five).
    Every segment lasts ``segment_s``; the first adds the robot's standing time.
    """
    names = list(substrates)
    n = len(names)
    walks = []
    for a in range(n):
        order = [a]
        for d in range(1, n):
            order.append((order[-1] + d) % n)
        first_s = STANDING_S + segment_s
        segments = [(names[order[0]], 0.0)]
        segments += [(names[v], first_s + i * segment_s) for i, v in enumerate(order[1:])]
        walks.append(Walk(tuple(segments), first_s + (n - 1) * segment_s))
    return walks


def train_live_model(windows: WalkWindows, config: KnnConfig | None = None, n_folds: int = 5,
                     seed: int = 0) -> WeightedKnn:
    """Return the calibrated whole-body model trained on the windows of one substrate each.

    The windows are taken in their moving leg's frame (``classifier_frame``, gait order
    :data:`LEG_FRAME`): the model is saved with it, and the classifier applies it.
    """
    config = config or KnnConfig()
    keep = np.array([label != '' for label in windows.labels])
    x = to_moving_frame(windows.names, windows.features, windows.legs, LEG_FRAME)[keep]
    y = [label for label, k in zip(windows.labels, keep, strict=True) if k]
    groups = windows.walk[keep]
    share, correct, nearest = held_out_votes(windows.names, x, y, groups, config, config.k,
                                             n_folds, seed)
    calibration = fit_calibration(share, correct, nearest)
    return WeightedKnn(windows.names, x, y, config, calibration=calibration)


def live_scores(walks: Sequence[Walk], walk: npt.ArrayLike, touchdown_s: npt.ArrayLike,
                labels: Sequence[str], predicted: Sequence[str],
                window_s: float = 2.2) -> dict[str, object]:
    """Return per-substrate accuracy, their mean and the windows each change took to be seen.

    Args:
        walks: the walks simulated.
        walk: (n,) index in ``walks`` of each classified window.
        touchdown_s: (n,) its touchdown, s from its walk's start.
        labels: (n,) substrate under the whole window ('' across a change: not scored).
        predicted: (n,) the label the graph published ('unknown' counts as wrong).
        window_s: window length, s.

    Returns:
        ``per_substrate`` (name -> share right, over the windows on one substrate),
        ``mean_accuracy`` (mean of those), ``switch_windows`` ('A->B' -> 1-based rank, among
        the windows that start after the change, of the first one classified B; None if none;
        a pair changed in several walks gets its worst rank, None if any was never seen),
        ``changes`` (number of changes) and ``changes_within_2`` (those seen within 2 windows).
    """
    w = np.asarray(walk, dtype=np.int64)
    t = np.asarray(touchdown_s, dtype=np.float64)
    y = np.asarray(labels, dtype=object)
    p = np.asarray(predicted, dtype=object)
    per = {}
    for name in SUBSTRATE_NAMES:
        sel = y == name
        if sel.any():
            per[name] = float(np.mean(p[sel] == name))
    switches: dict[str, int | None] = {}
    changes = within = 0
    for i, wk in enumerate(walks):
        for (old, _), (new, at) in zip(wk.segments, wk.segments[1:], strict=False):
            after = np.flatnonzero((w == i) & (t >= at - 1e-9))
            after = after[np.argsort(t[after], kind='stable')]
            rank = next((j + 1 for j, r in enumerate(after) if p[r] == new), None)
            key = f'{old}->{new}'
            worst = switches.get(key, 0)
            switches[key] = None if rank is None or worst is None else max(rank, worst)
            changes += 1
            within += rank is not None and rank <= 2
    mean = float(np.mean(list(per.values()))) if per else float('nan')
    return {'per_substrate': per, 'mean_accuracy': mean, 'switch_windows': switches,
            'changes': changes, 'changes_within_2': within}


def simulate_training(seeds: Sequence[int], walks_per_seed: int) -> WalkWindows:
    """Simulate ``training_walks(walks_per_seed, seed)`` for every seed; return all windows."""
    parts = [simulate_walks(training_walks(walks_per_seed, seed), seed=seed, max_batch=128)
             for seed in seeds]
    return concatenate_windows(parts)


def concatenate_windows(parts: Sequence[WalkWindows]) -> WalkWindows:
    """Return the windows of several simulations as one (walk ids kept distinct)."""
    offset = 0
    walks = []
    for part in parts:
        walks.append(part.walk + offset)
        offset += int(part.walk.max(initial=-1)) + 1
    return WalkWindows(parts[0].names, np.vstack([p.features for p in parts]),
                       tuple(y for p in parts for y in p.labels),
                       tuple(leg for p in parts for leg in p.legs), np.concatenate(walks),
                       np.concatenate([p.touchdown_s for p in parts]),
                       np.concatenate([p.since_change for p in parts]))


def reliability(confidence: npt.ArrayLike, correct: npt.ArrayLike,
                bins: int = 10) -> list[tuple[float, float, int, float, float]]:
    """Return per decile of confidence (lo, hi, windows, mean confidence, observed accuracy).

    Deciles without a window are left out; the last decile includes confidence 1.
    """
    c = np.asarray(confidence, dtype=np.float64)
    r = np.asarray(correct, dtype=np.float64)
    rows = []
    for i in range(bins):
        lo, hi = i / bins, (i + 1) / bins
        sel = (c >= lo) & ((c < hi) | ((i == bins - 1) & (c <= hi)))
        if sel.any():
            rows.append((lo, hi, int(sel.sum()), float(c[sel].mean()), float(r[sel].mean())))
    return rows


def evaluate_live(model: WeightedKnn, walks: Sequence[Walk], windows: WalkWindows,
                  leg_frame: Sequence[str] = LEG_FRAME) -> dict[str, object]:
    """Classify held-out walks as the live classifier does; return scores and reliability.

    ``leg_frame``: the model's (``ModelFile.leg_frame``; () for a fixed-frame model).
    """
    x = (to_moving_frame(windows.names, windows.features, windows.legs, leg_frame)
         if leg_frame else windows.features)
    pred = model.predict(x)
    known = pred.known if pred.known is not None else np.ones(len(pred.labels), dtype=bool)
    labels = [p if k else 'unknown' for p, k in zip(pred.labels, known, strict=True)]
    scores = live_scores(walks, windows.walk, windows.touchdown_s, windows.labels, labels)
    scored = np.array([y != '' for y in windows.labels])
    right = np.array([p == y for p, y in zip(labels, windows.labels, strict=True)])
    scores['reliability'] = reliability(pred.confidence[scored & known],
                                        right[scored & known])
    scores['unknown_windows'] = int((~known & scored).sum())
    scores['scored_windows'] = int(scored.sum())
    return scores


def write_report(out: str, figures: dict[str, object], source: str) -> None:
    """Write ``live_report.md`` and ``reliability.png`` of held-out walks into ``out``."""
    from pathlib import Path
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    rows = figures['reliability']
    worst = max((abs(c - a) for _, _, _, c, a in rows), default=float('nan'))
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(4.5, 4.2))
    ax.plot([0, 1], [0, 1], ':', color='grey', label='perfect calibration')
    ax.plot([r[3] for r in rows], [r[4] for r in rows], 'o-', label='held-out walks')
    for _, _, n, c, a in rows:
        ax.annotate(str(n), (c, a), textcoords='offset points', xytext=(4, -10), fontsize=7)
    ax.set_xlabel('reported confidence (mean per decile)')
    ax.set_ylabel('observed accuracy')
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax.legend(loc='upper left', fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / 'reliability.png', dpi=110)
    plt.close(fig)
    per = figures['per_substrate']
    switches = figures['switch_windows']
    pairs_within = sum(1 for r in switches.values() if r is not None and r <= 2)
    lines = ['# FROG-I shipped model on held-out walks', '', f'Data: {source}.', '',
             f'{figures["scored_windows"]} windows on one substrate each, '
             f'{figures["unknown_windows"]} of them unknown (no class matches).', '',
             '| substrate | share right |', '|---|---|']
    lines += [f'| {name} | {100 * v:.1f} % |' for name, v in per.items()]
    lines += ['', f'Mean over the substrates: {100 * figures["mean_accuracy"]:.1f} %. Changes of '
              f'substrate recognised within 2 windows: {figures["changes_within_2"]} of '
              f'{figures["changes"]}; ordered pairs whose every change was: {pairs_within} of '
              f'{len(switches)}.', '',
              '| change | windows to recognise it (worst) |', '|---|---|']
    lines += [f'| {pair} | {"never" if r is None else r} |' for pair, r in switches.items()]
    lines += ['',
              '## Reliability of the confidence', '',
              '| confidence decile | windows | mean confidence | observed accuracy | gap |',
              '|---|---|---|---|---|']
    lines += [f'| {lo:.1f}-{hi:.1f} | {n} | {c:.3f} | {a:.3f} | {100 * (c - a):+.1f} pt |'
              for lo, hi, n, c, a in rows]
    lines += ['', f'Largest gap between confidence and accuracy over the deciles: '
              f'{100 * worst:.1f} points.', '', '![reliability](reliability.png)', '']
    (folder / 'live_report.md').write_text('\n'.join(lines), encoding='utf-8')


def main(argv: list[str] | None = None) -> int:
    """Simulate the training walks, train and calibrate, write the model, test on new walks."""
    import json

    from frog_terrain.features import FROG_LAYOUT
    from frog_terrain.model import save_model
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('path', help='model file to write (.npz)')
    parser.add_argument('--walks-per-seed', type=int, default=256,
                        help='training walks per seed (default 256)')
    parser.add_argument('--seeds', type=int, nargs='+', default=[21, 22],
                        help='simulation seeds of the training walks (default 21 22)')
    parser.add_argument('--test-seed', type=int, default=101,
                        help='seed of the held-out test walks (default 101)')
    parser.add_argument('--report', default=None, metavar='DIR',
                        help='write live_report.md and reliability.png of the test walks')
    parser.add_argument('--evaluate', action='store_true',
                        help="only score the model at PATH on the demo's walks simulated at "
                             "--test-seed (the graph's figures in a fraction of its time)")
    args = parser.parse_args(argv)
    if args.evaluate:
        from frog_terrain.model import load_model_file
        loaded = load_model_file(args.path)
        walks = demo_walks()
        figures = evaluate_live(loaded.model, walks,
                                simulate_walks(walks, seed=args.test_seed), loaded.leg_frame)
        keys = ('per_substrate', 'mean_accuracy', 'switch_windows', 'changes_within_2')
        print(json.dumps({key: figures[key] for key in keys}, indent=2))
        return 0
    t0 = time.monotonic()
    windows = simulate_training(args.seeds, args.walks_per_seed)
    model = train_live_model(windows)
    model_id = save_model(args.path, model, FROG_LAYOUT, leg_frame=LEG_FRAME)
    counts = {n: int(sum(1 for y in windows.labels if y == n)) for n in SUBSTRATE_NAMES}
    print(f'wrote {args.path} ({model_id[:16]}): {model.n_samples} windows {counts} in '
          f'{time.monotonic() - t0:.0f} s', flush=True)
    tests = demo_walks() + training_walks(40, args.test_seed)
    figures = evaluate_live(model, tests, simulate_walks(tests, seed=args.test_seed,
                                                         max_batch=128))
    print(json.dumps(figures, indent=2))
    if args.report:
        write_report(args.report, figures, f'demo_walks() and 40 training_walks at seed '
                     f'{args.test_seed}, model of `python -m frog_terrain.live_training '
                     + ' '.join(argv if argv is not None else sys.argv[1:]) + '`')
    return 0


if __name__ == '__main__':
    sys.exit(main())


__all__ = ['DEMO_SEGMENT_S', 'LEG_FRAME', 'STANDING_S', 'concatenate_windows', 'demo_walks',
           'evaluate_live', 'live_scores', 'main', 'reliability', 'simulate_training',
           'train_live_model', 'training_walks', 'write_report']
