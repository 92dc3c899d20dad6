"""FROG-I gait benchmark: what a gait costs on each substrate, adapted against fixed gaits.

Usage (with the environment sourced):

    python benchmarks/frog_gait_benchmark.py               # 1 robot per cell, 2 cycles measured
    python benchmarks/frog_gait_benchmark.py --robots 3 --cycles 3

Every cell is simulated robots (``frog_terrain.simulator``, the gait applied with ``set_gait``
as the ``frog_simulator`` node does from ``gait/parameters``) walking one gait on one substrate;
after one settling cycle the simulator's costs are measured (``FrogSimulator.costs``):

- slip: horizontal sliding of the feet while in contact, mm per step;
- sinkage: deepest ground penetration per contact, mm (mean over contacts);
- peak current: largest |motor current| of any joint, A (the drive limit is 12 A);
- forward speed: mean body speed, m/s (the gait's nominal 0.06 m/s);

and one figure of merit, ``cost = slip / 10 mm + sinkage / 10 mm + peak current / 12 A +
|speed - 0.06| / 0.01 m/s`` (a robot whose body falls below 0.5 m costs infinity: it fell).
Gaits: the candidates along the adapter's line between its firm and soft anchors (softness 0,
0.25, ..., 1), of which the firm one (softness 0) is the fixed default; the adapted gait of a
substrate is the adapter's profile at that substrate's class softness, with the paper's anchors
(``GaitConfig()``) and with the tuned FROG-I profile (``frog_tuned_config()``). The best
fixed gait is the one candidate with the lowest cost summed over the substrates. Every figure
printed is measured here.
"""

import argparse
import math
import sys
import time

import numpy as np

from frog_terrain.simulator import FootTrajectory, FrogConfig, FrogSimulator
from frog_terrain.substrates import SUBSTRATE_NAMES
from legged_terrain.gait.adaptation import (
    GaitConfig,
    GaitProfile,
    frog_tuned_config,
    interpolate_profile,
)

FALLEN_BELOW_M = 0.5
CANDIDATE_SOFTNESS = (0.0, 0.25, 0.5, 0.75, 1.0)


def trajectory(profile: GaitProfile) -> FootTrajectory:
    """Return the simulator's foot trajectory of a gait profile."""
    return FootTrajectory(profile.hip_initial_angle_rad, profile.knee_initial_angle_rad,
                          profile.touchdown_angle_rad, profile.lift_rate_m_per_s,
                          profile.drop_rate_m_per_s, profile.lift_height_m)


def cost_of(slip_m: float, sink_m: float, current_a: float, speed: float, fell: bool,
            nominal_speed: float = 0.06) -> float:
    """Return the figure of merit of one cell (lower is better)."""
    if fell or not all(map(math.isfinite, (slip_m, sink_m, current_a, speed))):
        return math.inf
    return (slip_m / 0.010 + sink_m / 0.010 + current_a / 12.0
            + abs(speed - nominal_speed) / 0.01)


def run(args: argparse.Namespace) -> int:
    """Simulate every (substrate, gait) cell and print the tables."""
    gait_config = GaitConfig()
    firm, soft = gait_config.firm_profile, gait_config.soft_profile
    gaits = {f'fixed s={s:.2f}': interpolate_profile(firm, soft, s) for s in CANDIDATE_SOFTNESS}
    adapted = {name: interpolate_profile(firm, soft, gait_config.class_softness[name])
               for name in SUBSTRATE_NAMES}
    tuned_config = frog_tuned_config()
    tuned = {name: interpolate_profile(tuned_config.firm_profile, tuned_config.soft_profile,
                                       tuned_config.class_softness[name])
             for name in SUBSTRATE_NAMES}
    chosen = {'adapted': adapted, 'tuned': tuned}
    cells = [(sub, g) for sub in SUBSTRATE_NAMES for g in (*gaits, 'adapted', 'tuned')]
    robots = [(sub, g) for sub, g in cells for _ in range(args.robots)]
    config = FrogConfig()
    t0 = time.monotonic()
    sim = FrogSimulator([sub for sub, _ in robots], seed=args.seed, config=config)
    sim.set_gait([trajectory(chosen[g][sub] if g in chosen else gaits[g]) for sub, g in robots])
    rate = config.sample_rate_hz
    sim.run(int(round((sim.gait_start_s + config.gait_period_s) * rate)))
    sim.reset_costs()
    sim.run(int(round(args.cycles * config.gait_period_s * rate)))
    costs = sim.costs()
    fell = sim.z < FALLEN_BELOW_M
    elapsed = time.monotonic() - t0
    table: dict[tuple[str, str], tuple[float, float, float, float, float]] = {}
    for sub, g in cells:
        rows = [i for i, r in enumerate(robots) if r == (sub, g)]
        slip = float(np.mean(costs.slip_m_per_step[rows]))
        sink = float(np.mean(costs.sinkage_m[rows]))
        current = float(np.mean(costs.peak_current_a[rows]))
        speed = float(np.mean(costs.forward_speed_m_per_s[rows]))
        table[(sub, g)] = (slip, sink, current, speed,
                           cost_of(slip, sink, current, speed, bool(fell[rows].any())))
    print(f'FROG-I gait costs: {len(robots)} simulated robots ({args.robots} per cell), '
          f'{args.cycles} gait cycles measured after one settling cycle, in {elapsed:.0f} s')
    print('\ngaits (hip / knee / touchdown deg, lift / drop m/s, lift height mm):')
    for g, p in (*gaits.items(), *((f'adapted {n}', adapted[n]) for n in SUBSTRATE_NAMES),
                 *((f'tuned {n}', tuned[n]) for n in SUBSTRATE_NAMES)):
        print(f'  {g:<14} {math.degrees(p.hip_initial_angle_rad):5.1f} / '
              f'{math.degrees(p.knee_initial_angle_rad):5.1f} / '
              f'{math.degrees(p.touchdown_angle_rad):5.1f}, {p.lift_rate_m_per_s:.3f} / '
              f'{p.drop_rate_m_per_s:.3f}, {1000 * p.lift_height_m:.0f}')
    print(f'\n{"substrate":<9} {"gait":<14} {"slip mm/step":>12} {"sink mm":>8} '
          f'{"peak A":>7} {"speed m/s":>10} {"cost":>7}')
    for sub, g in cells:
        slip, sink, current, speed, cost = table[(sub, g)]
        print(f'{sub:<9} {g:<14} {1000 * slip:12.2f} {1000 * sink:8.2f} {current:7.2f} '
              f'{speed:10.4f} {cost:7.2f}')
    totals = {g: sum(table[(sub, g)][4] for sub in SUBSTRATE_NAMES) for g in gaits}
    best = min(totals, key=lambda g: totals[g])
    default = f'fixed s={CANDIDATE_SOFTNESS[0]:.2f}'
    print(f'\nside by side (cost per substrate; best fixed gait = {best}, total '
          f'{totals[best]:.2f}):')
    print(f'{"substrate":<9} {"adapted":>9} {"tuned":>9} {"default":>9} {"best fixed":>11} '
          f'{"best per substrate":>24}')
    wins = {'adapted': 0, 'tuned': 0}
    for sub in SUBSTRATE_NAMES:
        a = table[(sub, 'adapted')][4]
        t = table[(sub, 'tuned')][4]
        d = table[(sub, default)][4]
        b = table[(sub, best)][4]
        own = min(gaits, key=lambda g, sub=sub: table[(sub, g)][4])
        wins['adapted'] += a <= min(d, b)
        wins['tuned'] += t <= min(d, b)
        print(f'{sub:<9} {a:9.2f} {t:9.2f} {d:9.2f} {b:11.2f} {own:>16} '
              f'{table[(sub, own)][4]:7.2f}')
    total = {g: sum(table[(sub, g)][4] for sub in SUBSTRATE_NAMES) for g in chosen}
    print(f'\ntotal cost: adapted (paper anchors) {total["adapted"]:.2f}, adapted (tuned '
          f'profile) {total["tuned"]:.2f}, fixed default {totals[default]:.2f}, best fixed '
          f'{totals[best]:.2f}; at least as good as both fixed gaits on: paper anchors '
          f'{wins["adapted"]}, tuned {wins["tuned"]} of {len(SUBSTRATE_NAMES)} substrates')
    return 0


def main(argv: list[str] | None = None) -> int:
    """Parse the options and run."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--robots', type=int, default=1, help='robots per cell (default 1)')
    parser.add_argument('--cycles', type=int, default=2,
                        help='gait cycles measured (default 2)')
    parser.add_argument('--seed', type=int, default=3, help='simulation seed (default 3)')
    args = parser.parse_args(argv)
    if args.robots < 1 or args.cycles < 1:
        parser.error('--robots and --cycles must be >= 1')
    return run(args)


if __name__ == '__main__':
    sys.exit(main())
