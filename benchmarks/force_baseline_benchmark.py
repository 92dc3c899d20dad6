"""Leave-one-walk-out accuracy of force features with and without the in-air baseline.

Walks of a generic quadruped (``hade_impedance.foot_force_traces``: four feet FR, FL, RR, RL at
trot on three surfaces, raw counts at 0.1 N per count, an in-air reading per foot and walk of
4-14 N of either sign that drifts, a 50 Hz sample-and-hold sensor). Each walk's contacts
(touchdown where the sensor first shows it, lift-off) open and close the windows of the
feature extractor core (``StepWindowExtractor``, ``touchdown_source: contact``, ``window_mode:
stance``), as the contact detector's messages do in the graph. The rows are classified by
surface, each walk held out in turn (``classify evaluate --cv group``), with the force
features of the raw reading (``force_baseline: none``) and relative to each foot's in-air
level (``force_baseline: in_air``).

Usage: ``python benchmarks/force_baseline_benchmark.py [--walks 4] [--seed 0]``.
"""

import argparse
import sys

import numpy as np

from frog_terrain.evaluation import cross_validate_groups
from frog_terrain.features import NS_PER_S, StepWindowExtractor, config_from_parameters
from hade_impedance.foot_force_traces import SessionConfig, make_session

LEGS = ('FR', 'FL', 'RR', 'RL')
SURFACES = ('stiff', 'soft', 'damped')
COUNTS_PER_N = 10.0


def walk_rows(seed: int, surface: str, baseline: str,
              duration_s: float = 12.0) -> list[np.ndarray]:
    """Return the feature vectors of one simulated walk's step windows."""
    session = make_session(seed, SessionConfig(surface=surface, legs=LEGS,
                                               duration_s=duration_s, rate_hz=500.0,
                                               hold_hz=50.0, counts_per_n=COUNTS_PER_N))
    config = config_from_parameters({
        'legs': list(LEGS), 'joint_names': [f'{leg}_j' for leg in LEGS],
        'joints_per_leg': [1] * len(LEGS), 'force_scale': [1.0 / COUNTS_PER_N],
        'force_units': 'newtons', 'use_commands': False, 'use_efforts': False,
        'window_mode': 'stance', 'window_s': 1.0, 'touchdown_source': 'contact',
        'force_baseline': baseline})
    ex = StepWindowExtractor(config)
    events = []  # (stamp ns, order, leg, step): lift-offs (0) before touchdowns (1)
    for leg in LEGS:
        trace = session[leg]
        events.append((int(round(trace.stand_end_s * NS_PER_S)), 0, leg, 0))
        for i, (td, lo) in enumerate(zip(trace.touchdown_seen_s, trace.liftoff_s,
                                         strict=True)):
            events.append((int(round(td * NS_PER_S)), 1, leg, i + 1))
            events.append((int(round(lo * NS_PER_S)), 0, leg, i + 1))
    events.sort()
    t = session[LEGS[0]].t_s
    counts = np.stack([session[leg].counts for leg in LEGS], axis=1)
    zeros = np.zeros(len(LEGS))
    rows = []
    e = 0
    for i in range(len(t)):
        stamp = int(round(t[i] * NS_PER_S))
        while e < len(events) and events[e][0] <= stamp:
            ns, kind, leg, step = events[e]
            if kind == 0:
                ex.add_liftoff(leg, ns)
            else:
                ex.add_touchdown(leg, step, ns)
            e += 1
        for r in ex.add_sample(stamp, counts[i], zeros, None, None):
            if r.values is not None:
                rows.append(r.values)
    return rows, config.names


def main(argv: list[str] | None = None) -> int:
    """Print leave-one-walk-out accuracy per force baseline."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--walks', type=int, default=4, help='walks per surface (default 4)')
    parser.add_argument('--seed', type=int, default=0, help='first walk seed (default 0)')
    args = parser.parse_args(argv)
    for baseline in ('none', 'in_air'):
        x, labels, groups = [], [], []
        names: tuple[str, ...] = ()
        for s, surface in enumerate(SURFACES):
            for w in range(args.walks):
                seed = args.seed + 1000 * s + w
                rows, names = walk_rows(seed, surface, baseline)
                x += rows
                labels += [surface] * len(rows)
                groups += [f'{surface}_{w}'] * len(rows)
        ev = cross_validate_groups(names, np.array(x), labels, groups, ks=(3,))
        per = ', '.join(f'{c} {100 * r:.1f} %' for c, r in zip(
            ev.classes, np.diag(ev.recall_matrix(3)), strict=True))
        print(f'force_baseline {baseline}: {len(labels)} windows of {len(set(groups))} walks, '
              f'leave one walk out at k = 3: {100 * ev.mean_recall[0]:.1f} % mean per surface '
              f'({per})', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
