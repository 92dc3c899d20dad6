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
   at that set-point (``HadeLegSimulator.set_leg_stiffness``), identified again.

Prints per ground k_c before, the set-point, k_c after, and the spread (std over the four
grounds' means, % of their mean) before and after (target after: <= 10 %). About a minute.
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

    The total leg-ground displacement is the kinematic one (``delta_measured``: ankle, SEA,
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
    parser.add_argument('--experiments', type=int, default=3)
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
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        before_runs = list(pool.map(identified, [(g, s, None) for g in GROUND_NAMES
                                                 for s in seeds[g]]))
        before = {g: [k for i, gg in enumerate(GROUND_NAMES) if gg == g
                      for r in before_runs[i * args.experiments:(i + 1) * args.experiments]
                      for k in r] for g in GROUND_NAMES}
        setpoint = {}
        for g in GROUND_NAMES:
            k_c = float(np.mean(before[g]))
            k_ground = ground_stiffness_from_combined(
                k_c, config.identified_leg_stiffness_n_per_m)
            setpoint[g] = leg_stiffness_for_target(
                target, k_ground, config.leg_stiffness_min_n_per_m,
                config.leg_stiffness_max_n_per_m)
        after_runs = list(pool.map(identified, [(g, s, setpoint[g][0]) for g in GROUND_NAMES
                                                for s in seeds[g]]))
    after = {g: [k for r in after_runs[i * args.experiments:(i + 1) * args.experiments]
                 for k in r] for i, g in enumerate(GROUND_NAMES)}
    print(f'== eq. (19) loop on the realistic world: {args.experiments} experiments of Sec. 4 '
          f'per ground, target total {target:.0f} N/m, leg limits '
          f'{config.leg_stiffness_min_n_per_m:.0f}-{config.leg_stiffness_max_n_per_m:.0f} N/m, '
          f'leg in force {config.identified_leg_stiffness_n_per_m:.0f} N/m '
          f'({time.perf_counter() - t0:.1f} s)')
    for g in GROUND_NAMES:
        k_leg, reachable = setpoint[g]
        print(f'{g:6s}: total before {np.mean(before[g]):7.1f} N/m ({len(before[g])} contacts); '
              f'leg set-point {k_leg:7.1f} N/m{"" if reachable else " (clamped/unreachable)"}; '
              f'total after {np.mean(after[g]):7.1f} N/m ({len(after[g])} contacts), '
              f'{100 * (np.mean(after[g]) - target) / target:+.1f} % from the target')
    b = spread_pct([float(np.mean(before[g])) for g in GROUND_NAMES])
    a = spread_pct([float(np.mean(after[g])) for g in GROUND_NAMES])
    print(f'spread of the total stiffness across the four grounds: before {b:.1f} %, after '
          f'{a:.1f} % of the mean (target after <= 10 %: {"met" if a <= 10.0 else "MISSED"})')


if __name__ == '__main__':
    main()
