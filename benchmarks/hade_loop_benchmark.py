"""Close the loop of eq. (19) on the realistic world and print the total stiffness; no assert.

    python benchmarks/hade_loop_benchmark.py [--experiments N] [--jobs N] [--target K]

The HADE paper's purpose (Sec. 1, eq. 19): adjust the leg stiffness so that the total leg-ground
stiffness stays constant across grounds. Per ground (rigid, box, sand, rocks), ``--experiments``
experiments of Sec. 4 on the realistic world:

1. before: the passive leg; the identified combined stiffness k_c is the total leg-ground
   stiffness;
2. the gait adapter's rule (``legged_terrain.gait.adaptation``): the ground's stiffness from
   k_c and the leg stiffness in force (``ground_stiffness_from_combined``), then the leg
   set-point that holds the target total (``leg_stiffness_for_target``, clamped to what the leg
   can do), with the adapter's default target and limits;
3. after: the same experiments (same seeds: same springs and grounds) with the simulator's leg
   at that set-point (``HadeLegSimulator.set_leg_stiffness``), identified again;
4. ``--iterations`` times: the adapter's rule again from the new totals, with the set-point in
   force as the leg's stiffness (the adapter's ``use_setpoint_history``): on a nonlinear,
   plastic ground the ground's stiffness changes with the leg that loads it.

Prints per ground the leg and the total, and the spread of the total (std over the four
grounds' means, % of their mean) before and after each adaptation (target after: <= 10 %).
About 2 minutes with 2 experiments and 2 adaptations.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import math
import time

import numpy as np

from hade_impedance.identification import STATUS_FINAL, LegIdentifier
from hade_impedance.reproduce import GROUND_NAMES, hade_config
from hade_impedance.simulator import LegConfig, simulate_experiment
from legged_terrain.gait.adaptation import (
    GaitConfig,
    ground_stiffness_from_combined,
    leg_stiffness_for_target,
)


def identified(job: tuple[str, int, float | None]) -> list[float]:
    """Return the FINAL total stiffness estimates of one realistic experiment (worker).

    The total leg-ground displacement is the kinematic one (``delta_measured``: ankle,
    sole and ground) plus the compression the motors add as the commanded compliance,
    ``F (1/k_set - 1/K_s)`` with F the leg's force reading less its in-air level: the body's
    displacement against the leg's nominal length, which the set-point is meant to hold.
    """
    ground, seed, leg_k = job
    sim = simulate_experiment(ground, seed=seed, world='realistic', leg_stiffness_n_per_m=leg_k)
    delta = sim.delta_measured()
    if leg_k is not None:
        air = np.median(sim.force[~sim.in_contact])
        compliance = 1.0 / leg_k - 1.0 / LegConfig().ankle_stiffness
        delta = delta + compliance * np.maximum(sim.force - air, 0.0)
    ident = LegIdentifier(hade_config())
    ident.push_arrays(sim.t, sim.force, delta)
    ident.finish()
    return [e.stiffness for e in ident.results if e.status == STATUS_FINAL]


def spread_pct(values: list[float]) -> float:
    """Return the std of ``values`` as % of their mean."""
    v = np.asarray(values, dtype=float)
    return float(100.0 * np.std(v, ddof=1) / np.mean(v))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--experiments', type=int, default=2)
    parser.add_argument('--iterations', type=int, default=2,
                        help='adaptations, each from the totals identified with the last')
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--target', type=float, default=math.nan,
                        help="target total stiffness, N/m (default: the gait adapter's)")
    args = parser.parse_args()
    config = GaitConfig()
    target = args.target if math.isfinite(args.target) else \
        config.target_total_stiffness_n_per_m
    t0 = time.perf_counter()
    seeds = {g: [1000 * i + j for j in range(args.experiments)]
             for i, g in enumerate(GROUND_NAMES)}
    n = args.experiments

    def totals(pool, legs: dict) -> dict:
        runs = list(pool.map(identified, [(g, s, legs[g]) for g in GROUND_NAMES
                                          for s in seeds[g]]))
        return {g: [k for r in runs[i * n:(i + 1) * n] for k in r]
                for i, g in enumerate(GROUND_NAMES)}

    print(f'== eq. (19) loop on the realistic world: {n} experiments of Sec. 4 per ground, '
          f'target total {target:.0f} N/m, leg limits {config.leg_stiffness_min_n_per_m:.0f}-'
          f'{config.leg_stiffness_max_n_per_m:.0f} N/m, passive leg taken as '
          f'{config.identified_leg_stiffness_n_per_m:.0f} N/m, {args.iterations} adaptation(s)')
    legs: dict = {g: None for g in GROUND_NAMES}
    spreads = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for it in range(args.iterations + 1):
            total = totals(pool, legs)
            means = {g: float(np.mean(total[g])) for g in GROUND_NAMES}
            spreads.append(spread_pct(list(means.values())))
            label = 'before (passive leg)' if it == 0 else f'after adaptation {it}'
            print(f'-- {label}: spread of the total across the grounds {spreads[-1]:.1f} % '
                  f'of the mean ({time.perf_counter() - t0:.0f} s)')
            for g in GROUND_NAMES:
                leg_text = 'passive' if legs[g] is None else f'{legs[g]:7.1f} N/m'
                print(f'   {g:6s}: leg {leg_text}, total {means[g]:7.1f} N/m '
                      f'({len(total[g])} contacts, {100 * (means[g] - target) / target:+.1f} % '
                      'from the target)')
            if it == args.iterations:
                break
            for g in GROUND_NAMES:
                # The adapter's rule; with the set-point in force as the leg stiffness after
                # the first adaptation (its use_setpoint_history).
                in_force = config.identified_leg_stiffness_n_per_m if legs[g] is None \
                    else legs[g]
                k_ground = ground_stiffness_from_combined(means[g], in_force)
                legs[g], _ = leg_stiffness_for_target(
                    target, k_ground, config.leg_stiffness_min_n_per_m,
                    config.leg_stiffness_max_n_per_m)
    print(f'spread of the total stiffness across the four grounds: before {spreads[0]:.1f} %, '
          f'after {args.iterations} adaptation(s) {spreads[-1]:.1f} % of the mean (target '
          f'after <= 10 %: {"met" if spreads[-1] <= 10.0 else "MISSED"})')


if __name__ == '__main__':
    main()
