"""Labelled per-step feature tables simulated with the FROG-I simulator (training, reproduction).

Each substrate's steps come from many independent simulated robots (their own payload, centre of
mass, FSR gains and noise), each walking ``cycles_per_robot`` gait cycles (default one, so that no
two rows are the same leg of the same robot: a cross-validation fold then never holds a near twin
of a test row); every touchdown of every leg after the first half cycle gives one window,
extracted by the same streaming ``StepWindowExtractor`` the feature_extractor node runs, so
offline and online features are identical.
"""

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import NS_PER_S, ExtractorConfig, StepWindowExtractor
from frog_terrain.simulator import JOINT_NAMES, LEGS, FrogConfig, FrogSimulator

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
        robots: (n,) id of the simulated robot each row comes from (rows of one robot are near
            twins: cross-validation groups by it); empty when unknown.
    """

    names: tuple[str, ...]
    features: FloatArray
    labels: tuple[str, ...]
    legs: tuple[str, ...]
    robots: tuple[int, ...] = ()


def simulate_feature_table(counts: Mapping[str, int], seed: int = 0, cycles_per_robot: int = 1,
                           extractor: ExtractorConfig | None = None,
                           config: FrogConfig | None = None, max_batch: int = 64,
                           progress: Callable[[str], None] | None = None) -> FeatureTable:
    """Simulate ``counts[substrate]`` step windows per substrate and extract their features."""
    if cycles_per_robot < 1:
        raise FrogTerrainError(f'cycles_per_robot must be >= 1, got {cycles_per_robot}')
    extractor = extractor or ExtractorConfig()
    config = config or FrogConfig()
    if tuple(extractor.legs) != LEGS or extractor.joint_names != JOINT_NAMES:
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
    rows: dict[str, list[tuple[FloatArray, str, int]]] = {name: [] for name in counts}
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
                            rows[name].append((r.values, r.leg, simulated - len(batch) + b))
    names = extractor.names
    feats, labels, legs, robots = [], [], [], []
    for name, count in counts.items():
        got = rows[name]
        if len(got) < count:
            raise FrogTerrainError(f'simulated only {len(got)} windows on {name}, wanted {count}')
        for values, leg, robot in got[:count]:
            feats.append(values)
            labels.append(name)
            legs.append(leg)
            robots.append(robot)
    x = np.array(feats, dtype=np.float64).reshape(len(feats), len(names))
    return FeatureTable(names, x, tuple(labels), tuple(legs), tuple(robots))


@dataclass(frozen=True)
class Walk:
    """One simulated walk as the live graph sees it: a fresh robot, standing, then walking.

    Attributes:
        segments: (substrate, message time s from which it is under the robot), in time order;
            the first starts at 0 s (the robot stands for ``standing_s`` before walking).
        duration_s: message time simulated, s.
    """

    segments: tuple[tuple[str, float], ...]
    duration_s: float

    def substrate_at(self, t_s: float) -> str:
        """Return the substrate under the robot at message time ``t_s``."""
        name = self.segments[0][0]
        for substrate, start in self.segments:
            if start <= t_s:
                name = substrate
        return name

    def label_of(self, start_s: float, end_s: float) -> str:
        """Return the substrate under the whole window [start_s, end_s], '' if it changed."""
        inside = [s for s, t in self.segments[1:] if start_s < t <= end_s]
        return '' if inside else self.substrate_at(start_s)


@dataclass(frozen=True)
class WalkWindows:
    """Every step window of simulated walks, in the order the live graph publishes them.

    Attributes:
        names: feature names, one per column.
        features: (n, d) values.
        labels: (n,) substrate under the whole window; '' when it spans a change of substrate.
        legs: (n,) the moving leg of each window.
        walk: (n,) index of the walk a window comes from (a fresh simulated robot each).
        touchdown_s: (n,) message time of the window's touchdown, s from the walk's start.
        since_change: (n,) 1 for the first window that starts on a segment (after the walk's
            start or a change of substrate), 2 for the next, ...
    """

    names: tuple[str, ...]
    features: FloatArray
    labels: tuple[str, ...]
    legs: tuple[str, ...]
    walk: npt.NDArray[np.int64]
    touchdown_s: FloatArray
    since_change: npt.NDArray[np.int64]


def simulate_walks(walks: Sequence[Walk], seed: int = 0,
                   extractor: ExtractorConfig | None = None, config: FrogConfig | None = None,
                   standing_s: float = 2.0, max_batch: int = 64) -> WalkWindows:
    """Simulate walks (substrate changes mid-walk included) and extract every window.

    Each walk is a fresh robot that stands ``standing_s`` and then walks, exactly as the
    ``frog_simulator`` node does; every touchdown from the first one on gives a window
    (extracted by the feature_extractor node's ``StepWindowExtractor``), so that the windows
    are those the live graph classifies, first windows and windows across a change included.
    """
    extractor = extractor or ExtractorConfig()
    config = config or FrogConfig()
    if tuple(extractor.legs) != LEGS or extractor.joint_names != JOINT_NAMES:
        raise FrogTerrainError('the simulated robot has legs rf, lf, rh, lh and joints hip, knee')
    for w in walks:
        if not w.segments or w.segments[0][1] != 0.0 or w.duration_s <= 0.0:
            raise FrogTerrainError('a walk needs segments starting at 0 s and duration_s > 0')
    window_s = extractor.window_s
    rows: list[tuple[FloatArray, str, str, int, float]] = []
    for first in range(0, len(walks), max_batch):
        batch = list(walks[first:first + max_batch])
        sim = FrogSimulator([w.segments[0][0] for w in batch], seed=seed * 100_003 + first,
                            config=config, standing_s=standing_s)
        n_total = int(math.ceil(max(w.duration_s for w in batch) * config.sample_rate_hz))
        # Run in chunks between the changes of substrate of any walk of the batch.
        cuts = sorted({int(round(t * config.sample_rate_hz)) for w in batch
                       for _, t in w.segments[1:]} | {n_total})
        extractors = [StepWindowExtractor(extractor) for _ in batch]
        done = 0
        for cut in cuts:
            cut = min(cut, n_total)
            if cut > done:
                s = sim.run(cut - done)
                stamps = np.round(s.time_s * NS_PER_S).astype(np.int64)
                for b, w in enumerate(batch):
                    n_walk = int(math.ceil(w.duration_s * config.sample_rate_hz))
                    for i in range(min(cut, n_walk) - done):
                        for r in extractors[b].add_sample(
                                int(stamps[i]), s.force_n[i, b], s.position_rad[i, b],
                                s.command_rad[i, b], s.current_a[i, b]):
                            if r.values is None:
                                continue
                            t_td = r.touchdown_ns / NS_PER_S
                            rows.append((r.values, w.label_of(t_td, t_td + window_s), r.leg,
                                         first + b, t_td))
                done = cut
            sim.set_substrates([w.substrate_at(done / config.sample_rate_hz) for w in batch])
    rows.sort(key=lambda r: (r[3], r[4]))
    since = []
    previous = (-1, -1.0)  # (walk, start of the segment) of the previous row
    for _, _, _, walk, t_td in rows:
        seg_start = max(t for _, t in walks[walk].segments if t <= t_td)
        since.append(since[-1] + 1 if (walk, seg_start) == previous else 1)
        previous = (walk, seg_start)
    names = extractor.names
    x = np.array([r[0] for r in rows], dtype=np.float64).reshape(len(rows), len(names))
    return WalkWindows(names, x, tuple(r[1] for r in rows), tuple(r[2] for r in rows),
                       np.array([r[3] for r in rows], dtype=np.int64),
                       np.array([r[4] for r in rows], dtype=np.float64),
                       np.array(since, dtype=np.int64))


__all__ = ['FeatureTable', 'PAPER_COUNTS', 'Walk', 'WalkWindows', 'simulate_feature_table',
           'simulate_walks']
