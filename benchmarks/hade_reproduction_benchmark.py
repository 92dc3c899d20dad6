"""Measure and print the HADE reproduction's targets on the realistic world; nothing asserted.

    python benchmarks/hade_reproduction_benchmark.py [--experiments N] [--jobs N] [--seed S]
                                                     [--world realistic|ideal]
                                                     [--estimator paper|offset]
                                                     [--off EFFECT,...] [--grounds G,...]
                                                     [--effects]

Per ground, ``--experiments`` experiments of Sec. 4 (two contacts each) on the simulated world
(realistic by default: friction, lever arm, tolerances, foot, motor tracking; sand and rocks
nonlinear, dissipative and plastic), identified at 200 Hz with lambda 0.996. Prints per ground
the stiffness and damping (mean, std) against the paper's truth, the paper's estimates and the
world's effective impedance from a separate small-signal experiment of the same runs, the
convergence with the estimator's 5 % band and a 1 % band, then the issue's targets (k error
rigid/box <= 3 % / 4.7 %, spread within a factor 2 of the paper's on every ground, b on sand
and rocks within 30 % of the world's damping, convergence within 1 % in <= 0.15 s on rigid
ground) as met or missed. About 15 s with 6 experiments per ground on 2 processes. A run of
all grounds writes its output into docs/performance.md (a section per world and estimator);
``--effects`` prints (and writes) rigid ground's and the box's figures with each effect of the
realistic world switched off in turn, to show where the error comes from.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
import perfpage  # noqa: E402

from hade_impedance import reproduce_text as text  # noqa: E402
from hade_impedance.reproduce import (  # noqa: E402
    ESTIMATORS,
    GROUND_NAMES,
    ground_stats,
    run_experiment,
)
from hade_impedance.world import REALISTIC  # noqa: E402

#: The realistic world's effects by name (--off), each the WorldConfig fields it zeroes.
EFFECTS = {
    'tolerance': ('spring_tolerance',),
    'friction': ('transmission_coulomb_n', 'transmission_viscous_n_s_per_m'),
    'lever': ('ankle_stiffening_per_m',),
    'contact_point': ('contact_point_std',),
    'foot': ('foot_mass_kg', 'foot_stiffness', 'foot_damping'),
    'motor': ('motor_bandwidth_hz', 'motor_damping_ratio'),
}


def measure(world: object, names: list[str], args: argparse.Namespace) -> dict[str, dict]:
    """Run ``args.experiments`` experiments per ground of ``names``; return ground_stats each."""
    jobs = [(g, args.seed + 1000 * i + j, world, args.estimator)
            for i, g in enumerate(GROUND_NAMES) if g in names for j in range(args.experiments)]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        runs = list(pool.map(run_experiment, jobs))
    return {g: ground_stats(g, [r for r in runs if r['ground'] == g]) for g in names}


def without(effects: list[str]) -> object:
    """Return the realistic world with ``effects`` switched off."""
    zeros = {f: 0.0 for e in effects for f in EFFECTS[e]}
    return replace(REALISTIC, name='realistic without ' + '+'.join(effects), **zeros)


def print_grounds(grounds: dict[str, dict]) -> None:
    """Print each ground's k and b against the paper's and the world's."""
    for g, r in grounds.items():
        pk, pb = text.PAPER_STIFFNESS[g], text.PAPER_DAMPING[g]
        print(f'{g:6s}: k {r["k_mean"]:8.1f} +/- {r["k_std"]:6.1f} N/m over {r["n"]} contacts '
              f'(paper {pk[1]} +/- {pk[2]}); truth {text.fmt(r["k_truth"], 0)} N/m, error '
              f'{text.fmt(r["k_error_pct"], 2)} % (paper {text.fmt(pk[3], 2)} %), mean offset '
              f'{text.signed(r["k_mean_offset_pct"])} % (paper '
              f'{text.signed(text.paper_mean_offset_pct(g))} %); world '
              f'{text.fmt(r["k_world"], 0)} N/m, error {text.fmt(r["k_error_world_pct"], 2)} %')
        print(f'        b {r["b_mean"]:8.2f} +/- {r["b_std"]:6.2f} N s/m (paper {pb[0]} +/- '
              f'{pb[1]}; world {text.fmt(r["b_world"], 2)}); convergence 5 % '
              f'{text.fmt(r["convergence_s"], 3)} s, 1 % {text.fmt(r["convergence_1pct_s"], 3)} s '
              f'(max {text.fmt(r["convergence_1pct_max_s"], 3)} s)')


def effects_table(args: argparse.Namespace) -> None:
    """Print rigid ground's and the box's figures with each effect of the world switched off."""
    print(f'== where the error comes from: {args.experiments} experiments per ground (seed '
          f'{args.seed}), estimator {args.estimator}; each row switches one effect of the '
          'realistic world off')
    print('| world | rigid k (N/m) | error / mean offset (%) | 1 % convergence, mean (max) (s) '
          '| box k (N/m) | error / mean offset (%) |')
    print('| --- | --- | --- | --- | --- | --- |')
    for effect in [None, *EFFECTS]:
        world = REALISTIC if effect is None else without([effect])
        g = measure(world, ['rigid', 'box'], args)
        r, b = g['rigid'], g['box']
        print(f'| {"realistic" if effect is None else "without " + effect} | '
              f'{r["k_mean"]:,.1f} +/- {r["k_std"]:.1f} | {r["k_error_pct"]:.2f} / '
              f'{text.signed(r["k_mean_offset_pct"])} | {text.fmt(r["convergence_1pct_s"], 3)} '
              f'({text.fmt(r["convergence_1pct_max_s"], 3)}) | {b["k_mean"]:,.1f} +/- '
              f'{b["k_std"]:.1f} | {b["k_error_pct"]:.2f} / '
              f'{text.signed(b["k_mean_offset_pct"])} |')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--experiments', type=int, default=6)
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--world', default='realistic', choices=('realistic', 'ideal'))
    parser.add_argument('--estimator', default='paper', choices=tuple(ESTIMATORS),
                        help="paper: eq. (10)'s two parameters; offset: with a constant "
                             'regressor')
    parser.add_argument('--off', default='', metavar='EFFECT,...',
                        help='switch realistic-world effects off, to find what an error comes '
                             f'from: {",".join(EFFECTS)}')
    parser.add_argument('--effects', action='store_true',
                        help='one row per effect switched off, rigid ground and the box '
                             '(written into docs/performance.md)')
    parser.add_argument('--grounds', default=','.join(GROUND_NAMES), metavar='GROUND,...')
    args = parser.parse_args()
    if args.experiments < 1 or args.jobs < 1:
        parser.error('--experiments and --jobs must be >= 1')
    if args.effects:
        if args.off or args.world != 'realistic':
            parser.error('--effects runs the realistic world with each effect off in turn')
        with perfpage.recorded(f'hade-effects-{args.estimator}',
                               'HADE realistic world, one effect off at a time '
                               '(`benchmarks/hade_reproduction_benchmark.py --effects`)'):
            effects_table(args)
        return 0
    world: object = args.world
    off = [e for e in args.off.split(',') if e]
    if off:
        unknown = [e for e in off if e not in EFFECTS]
        if unknown or args.world != 'realistic':
            parser.error(f'--off takes {",".join(EFFECTS)} on the realistic world')
        world = without(off)
    names = [g for g in args.grounds.split(',') if g]
    if not names or any(g not in GROUND_NAMES for g in names):
        parser.error(f'--grounds takes {",".join(GROUND_NAMES)}')
    # The page keeps the full run of either estimator on either world; variants only print.
    if off or len(names) < len(GROUND_NAMES):
        report(world, names, args)
        return 0
    with perfpage.recorded(f'hade-reproduction-{args.world}-{args.estimator}',
                           f'HADE reproduction, {args.world} world, estimator '
                           f'{args.estimator} (`benchmarks/hade_reproduction_benchmark.py`)'):
        report(world, names, args)
    return 0


def report(world: object, names: list[str], args: argparse.Namespace) -> None:
    """Measure ``names`` on ``world`` and print the figures and, for all grounds, the targets."""
    t0 = time.perf_counter()
    grounds = measure(world, names, args)
    print(f'== HADE reproduction on the {getattr(world, "name", world)} world: '
          f'{args.experiments} experiments of '
          f'Sec. 4 per ground (seed {args.seed}), estimator {args.estimator}, 200 Hz, '
          'lambda 0.996 '
          f'({time.perf_counter() - t0:.1f} s)')
    print_grounds(grounds)
    if len(names) < len(GROUND_NAMES):
        return
    print(text.dating_text(grounds))
    print('== targets')
    rows = text.target_lines(grounds)
    for target, ours, ref, met in rows:
        print(f'  [{"met   " if met else "MISSED"}] {target}: {ours} ({ref})')
    print(text.targets_summary(rows))


if __name__ == '__main__':
    sys.exit(main())
