"""Force features relative to each foot's in-air level (``force_baseline: in_air``)."""

import numpy as np
import pytest

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import StepWindowExtractor, config_from_parameters

NS = 1_000_000_000
LEGS = ('FR', 'FL')


def _config(baseline: str):
    return config_from_parameters({
        'legs': list(LEGS), 'joint_names': ['FR_j', 'FL_j'], 'joints_per_leg': [1, 1],
        'force_units': 'newtons', 'use_commands': False, 'use_efforts': False,
        'window_mode': 'stance', 'window_s': 1.0, 'touchdown_source': 'contact',
        'force_baseline': baseline})


def _walk(offsets, baseline: str, seed: int = 4, with_refused: bool = False):
    """Return the windows of a hand-made trot: 0.4 s stances of 200 N, legs alternating.

    Each foot reads its in-air ``offsets`` N plus its force plus 1 N noise; a foot's
    touchdown and lift-off come as the contact detector's messages.
    """
    rng = np.random.default_rng(seed)
    ex = StepWindowExtractor(_config(baseline))
    rows = []
    refused = []  # (leg, touchdown ns) whose window the extractor refused, and why
    steps = [0, 0]
    for i in range(3000):  # 6 s at 500 Hz
        stamp = i * NS // 500
        force = np.empty(2)
        for j in range(2):
            phase = (i + 200 * j) % 400  # samples into the leg's 0.8 s cycle
            if phase == 0:
                steps[j] += 1
                reason = ex.add_touchdown(LEGS[j], steps[j], stamp)
                if reason:
                    refused.append((LEGS[j], stamp, reason))
            elif phase == 200:
                ex.add_liftoff(LEGS[j], stamp)
            force[j] = offsets[j] + (200.0 if phase < 200 else 0.0) + rng.normal(0.0, 1.0)
        rows += [r for r in ex.add_sample(stamp, force, np.zeros(2), None, None)]
    return (rows, refused) if with_refused else rows


def test_in_air_baseline_removes_a_per_foot_offset():
    plain = [r.values for r in _walk((0.0, 0.0), 'in_air') if r.values is not None]
    shifted = [r.values for r in _walk((9.0, -6.0), 'in_air') if r.values is not None]
    assert len(plain) == len(shifted) > 8
    # Same noise, offsets removed: the features agree to the noise of the in-air median.
    np.testing.assert_allclose(np.array(shifted), np.array(plain), atol=0.5)
    kept = {(r.leg, r.touchdown_ns): r.values for r in _walk((0.0, 0.0), 'in_air')
            if r.values is not None}
    raw = {(r.leg, r.touchdown_ns): r.values for r in _walk((9.0, -6.0), 'none')
           if r.values is not None}
    # force_FR_mean (column 0) of the raw reading carries FR's +9 N; FL's (column 5) -6 N.
    for key, values in kept.items():
        assert raw[key][0] == pytest.approx(values[0] + 9.0, abs=0.5)
        assert raw[key][5] == pytest.approx(values[5] - 6.0, abs=0.5)


def test_windows_before_every_foot_swung_once_are_dropped_and_counted():
    rows, refused = _walk((5.0, 5.0), 'in_air', with_refused=True)
    # FR lands at 0 s before any foot swung, FL at 0.4 s before FR's first swing ended: the
    # add_touchdown calls return the reason (the node counts it on /diagnostics).
    assert [(leg, reason) for leg, _, reason in refused] == [
        ('FR', 'in_air_level_unknown'), ('FL', 'in_air_level_unknown')]
    first_kept = min(r.touchdown_ns for r in rows if r.values is not None)
    assert all(stamp < first_kept for _, stamp, _ in refused)


def test_bad_force_baseline_is_a_one_line_error():
    with pytest.raises(FrogTerrainError, match='force_baseline must be one of'):
        _config('zero')
