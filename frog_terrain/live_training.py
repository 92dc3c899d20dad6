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
from every training row than held-out windows ever are is 'unknown'.

``python -m frog_terrain.live_training PATH`` writes such a model (about two minutes).
"""

import argparse
from collections.abc import Sequence
import sys
import time

import numpy as np
import numpy.typing as npt

from frog_terrain.dataset_sim import Walk, WalkWindows, simulate_walks
from frog_terrain.evaluation import held_out_votes
from frog_terrain.knn import KnnConfig, WeightedKnn, fit_calibration
from frog_terrain.substrates import SUBSTRATE_NAMES

DEMO_SEGMENT_S = 4.0
"""Message time on each substrate of a demo walk after the first, s (two windows fit in it)."""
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
    """Return the calibrated whole-body model trained on the windows of one substrate each."""
    config = config or KnnConfig()
    keep = np.array([label != '' for label in windows.labels])
    x = windows.features[keep]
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
        the windows that start after the change, of the first one classified B; None if none).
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
    for i, wk in enumerate(walks):
        for (old, _), (new, at) in zip(wk.segments, wk.segments[1:], strict=False):
            after = np.flatnonzero((w == i) & (t >= at - 1e-9))
            after = after[np.argsort(t[after], kind='stable')]
            rank = next((j + 1 for j, r in enumerate(after) if p[r] == new), None)
            switches[f'{old}->{new}'] = rank
    mean = float(np.mean(list(per.values()))) if per else float('nan')
    return {'per_substrate': per, 'mean_accuracy': mean, 'switch_windows': switches}


def main(argv: list[str] | None = None) -> int:
    """Simulate the training walks, train and calibrate, and write the model."""
    from frog_terrain.model import save_model
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('path', help='model file to write (.npz)')
    parser.add_argument('--walks', type=int, default=160, help='training walks (default 160)')
    parser.add_argument('--seed', type=int, default=11, help='simulation seed (default 11)')
    args = parser.parse_args(argv)
    t0 = time.monotonic()
    windows = simulate_walks(training_walks(args.walks, args.seed), seed=args.seed)
    model = train_live_model(windows)
    model_id = save_model(args.path, model)
    counts = {n: int(sum(1 for y in windows.labels if y == n)) for n in SUBSTRATE_NAMES}
    print(f'wrote {args.path} ({model_id[:16]}): {model.n_samples} windows {counts} from '
          f'{args.walks} walks in {time.monotonic() - t0:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())


__all__ = ['DEMO_SEGMENT_S', 'STANDING_S', 'demo_walks', 'live_scores', 'main',
           'train_live_model', 'training_walks']
