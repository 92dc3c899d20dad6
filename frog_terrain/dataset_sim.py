"""Labelled per-step feature tables simulated with the FROG-I simulator (training, reproduction).

Each substrate's steps come from many independent simulated robots (their own payload, centre of
mass, FSR gains and noise), each walking ``cycles_per_robot`` gait cycles (default one, so that no
two rows are the same leg of the same robot: a cross-validation fold then never holds a near twin
of a test row); every touchdown of every leg after the first half cycle gives one window,
extracted by the same streaming ``StepWindowExtractor`` the feature_extractor node runs, so
offline and online features are identical.
"""

from collections.abc import Callable, Mapping
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import NS_PER_S, ExtractorConfig, StepWindowExtractor
from frog_terrain.simulator import LEGS, FrogConfig, FrogSimulator

FloatArray = npt.NDArray[np.float64]

PAPER_COUNTS: dict[str, int] = {'ESBR': 41, 'PS1': 41, 'PS2': 41, 'PS3': 41, 'PS4': 23}
"""Samples per substrate in the paper's experiment (Sec. 4.2)."""


@dataclass(frozen=True)
class FeatureTable:
    """A labelled feature table.

    Attributes:
        names: feature names, one per column.
        features: (n, d) values.
        labels: (n,) substrate names.
        legs: (n,) the moving leg of each row's window.
    """

    names: tuple[str, ...]
    features: FloatArray
    labels: tuple[str, ...]
    legs: tuple[str, ...]


def simulate_feature_table(counts: Mapping[str, int], seed: int = 0, cycles_per_robot: int = 1,
                           extractor: ExtractorConfig | None = None,
                           config: FrogConfig | None = None, max_batch: int = 64,
                           progress: Callable[[str], None] | None = None) -> FeatureTable:
    """Simulate ``counts[substrate]`` step windows per substrate and extract their features."""
    if cycles_per_robot < 1:
        raise FrogTerrainError(f'cycles_per_robot must be >= 1, got {cycles_per_robot}')
    extractor = extractor or ExtractorConfig()
    config = config or FrogConfig()
    if tuple(extractor.legs) != LEGS or tuple(extractor.joints) != ('hip', 'knee'):
        raise FrogTerrainError('the simulated robot has legs rf, lf, rh, lh and joints hip, knee')
    per_robot = 4 * cycles_per_robot
    for name, count in counts.items():
        if count < 0:
            raise FrogTerrainError(f'count of {name!r} must be >= 0, got {count}')
    standing = 2.0
    start_s = standing + 0.5 * config.gait_period_s
    stop_s = start_s + cycles_per_robot * config.gait_period_s
    duration = stop_s + extractor.window_s + 0.2
    n_samples = int(math.ceil(duration * config.sample_rate_hz))
    rows: dict[str, list[tuple[FloatArray, str]]] = {name: [] for name in counts}
    simulated = 0
    for _ in range(6):
        # Robots for what is still missing, with a margin: a step whose swing did not clear
        # the ground opens no window.
        robots: list[str] = []
        for name, count in counts.items():
            missing = count - len(rows[name])
            if missing > 0:
                robots += [name] * math.ceil(missing / (0.7 * per_robot))
        if not robots:
            break
        for first in range(0, len(robots), max_batch):
            batch = robots[first:first + max_batch]
            sim = FrogSimulator(batch, seed=seed * 100_003 + simulated, config=config,
                                standing_s=standing)
            simulated += len(batch)
            if progress:
                progress(f'simulating {len(batch)} robots ({duration:.1f} s each), '
                         f'{simulated} so far')
            s = sim.run(n_samples)
            stamps = np.round(s.time_s * NS_PER_S).astype(np.int64) + NS_PER_S
            for b, name in enumerate(batch):
                ex = StepWindowExtractor(extractor)
                for i in range(n_samples):
                    for r in ex.add_sample(int(stamps[i]), s.force_n[i, b],
                                           s.position_rad[i, b], s.command_rad[i, b],
                                           s.current_a[i, b]):
                        t_td = (r.touchdown_ns - NS_PER_S) / NS_PER_S
                        if r.values is not None and start_s <= t_td < stop_s:
                            rows[name].append((r.values, r.leg))
    names = extractor.names
    feats, labels, legs = [], [], []
    for name, count in counts.items():
        got = rows[name]
        if len(got) < count:
            raise FrogTerrainError(f'simulated only {len(got)} windows on {name}, wanted {count}')
        for values, leg in got[:count]:
            feats.append(values)
            labels.append(name)
            legs.append(leg)
    x = np.array(feats, dtype=np.float64).reshape(len(feats), len(names))
    return FeatureTable(names, x, tuple(labels), tuple(legs))


__all__ = ['FeatureTable', 'PAPER_COUNTS', 'simulate_feature_table']
