"""The fused impedance group: per-step k and b from FROG-I's leg kinematics and foot force."""

import numpy as np
import pytest

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import (
    FROG_LAYOUT,
    NS_PER_S,
    ExtractorConfig,
    FeatureLayout,
    StepWindowExtractor,
    layout_differences,
    layout_from_names,
    layout_from_parameters,
)
from frog_terrain.impedance_features import (
    ImpedanceConfig,
    ImpedanceTracker,
    fit_impedance,
    impedance_names,
    leg_extension,
)
from frog_terrain.knn import WeightedKnn
from frog_terrain.model import check_layout, load_model_file, save_model
from frog_terrain.simulator import leg_inverse_kinematics, leg_kinematics

K_TRUE = 20_000.0  # N/m
B_TRUE = 300.0  # N*s/m
RATE_HZ = 500.0


def _contact(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return time s, force N and delta m of a hand-made contact: F = k delta + b delta_dot."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE_HZ
    depth = rng.uniform(0.004, 0.008)
    rise = rng.uniform(0.2, 0.4)
    delta = depth * (1.0 - np.exp(-t / rise)) + 0.001 * np.sin(2 * np.pi * 1.3 * t)
    delta_dot = depth / rise * np.exp(-t / rise) + 0.001 * 2 * np.pi * 1.3 * np.cos(
        2 * np.pi * 1.3 * t)
    return t, K_TRUE * delta + B_TRUE * delta_dot, delta


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_fit_recovers_a_known_spring_damper(seed: int) -> None:
    t, force, delta = _contact(1000, seed)
    k, b = fit_impedance(t, force, delta, ImpedanceConfig())
    assert k == pytest.approx(K_TRUE, rel=0.01)
    assert b == pytest.approx(B_TRUE, rel=0.05)


def test_fit_of_a_foot_in_the_air_is_zero() -> None:
    t = np.arange(200) / RATE_HZ
    assert fit_impedance(t, np.zeros(200), np.full(200, np.nan), ImpedanceConfig()) == (0.0, 0.0)
    # Too short a contact (fewer than min_bins bins): no estimate either.
    delta = np.full(200, np.nan)
    delta[:10] = 0.001
    assert fit_impedance(t, np.full(200, 20.0), delta, ImpedanceConfig()) == (0.0, 0.0)


def test_leg_extension_is_the_simulators_vertical_hip_to_shank_distance() -> None:
    rng = np.random.default_rng(4)
    hip, knee = rng.uniform(-0.5, 0.6, 50), rng.uniform(0.1, 1.2, 50)
    _, fz, _ = leg_kinematics(hip, knee, 0.39, 0.39)
    d = leg_extension(ImpedanceConfig().leg_model(), hip, knee)
    np.testing.assert_allclose(d, -fz, atol=1e-12)
    assert leg_extension(ImpedanceConfig().leg_model(), np.zeros(1), np.zeros(1))[0] == \
        pytest.approx(0.78)


def _angles(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return hip and knee angles that put the shank end 0.1 m forward, ``d`` below the hip."""
    return leg_inverse_kinematics(np.full_like(d, 0.1), -d, 0.39, 0.39)


@pytest.mark.parametrize('seed', [0, 5])
def test_tracker_identifies_the_leg_that_presses_and_zero_for_the_one_in_the_air(
        seed: int) -> None:
    t, force, delta = _contact(1100, seed)
    n_air = 100
    d0 = 0.70
    d = np.concatenate([np.full(n_air, d0), d0 + delta])
    f = np.concatenate([np.zeros(n_air), force])
    hip, knee = _angles(d)
    tracker = ImpedanceTracker(2)
    stamps = (np.arange(len(d)) * NS_PER_S // int(RATE_HZ)).astype(np.int64)
    for i, stamp in enumerate(stamps):
        tracker.add_sample(int(stamp), [f[i], 0.0], [hip[i], 0.2], [knee[i], 0.5])
    k, b, k_air, b_air = tracker.window_features(int(stamps[n_air]), int(stamps[-1]))
    # The reference is the last zero-force sample, so delta starts at 0 as in the hand-made trace.
    assert k == pytest.approx(K_TRUE, rel=0.01)
    assert b == pytest.approx(B_TRUE, rel=0.05)
    assert (k_air, b_air) == (0.0, 0.0)


def test_extractor_appends_the_impedance_group_to_each_window() -> None:
    layout = FeatureLayout.with_joints(('rf', 'lf'), ('hip', 'knee'), impedance=True)
    ex = StepWindowExtractor(ExtractorConfig(layout=layout, window_s=2.0))
    t, force, delta = _contact(1200, 3)
    n_air = 300
    d = np.concatenate([np.full(n_air, 0.70), 0.70 + delta])
    f = np.concatenate([np.zeros(n_air), force])
    hip, knee = _angles(d)
    results = []
    for i in range(len(d)):
        stamp = NS_PER_S + i * NS_PER_S // int(RATE_HZ)
        position = [hip[i], knee[i], 0.2, 0.5]
        results += ex.add_sample(stamp, [f[i], 150.0], position, position, [0.0] * 4)
    done = [r for r in results if r.values is not None]
    assert len(done) == 1 and done[0].leg == 'rf'
    values = dict(zip(layout.names, done[0].values, strict=True))
    assert len(done[0].values) == len(FeatureLayout.with_joints(
        ('rf', 'lf'), ('hip', 'knee')).names) + 4
    # The window starts at the detector's touchdown (40 N), after the fit's reference sample.
    assert values['impedance_rf_stiffness'] == pytest.approx(K_TRUE, rel=0.05)
    assert values['impedance_rf_damping'] > 0.0
    # lf stands still at 150 N: it never touched down in view, so no reference, no estimate.
    assert values['impedance_lf_stiffness'] == 0.0


def test_layout_records_the_group_and_the_shipped_layout_is_unchanged() -> None:
    fused = FeatureLayout(impedance=True)
    assert fused.groups == ('force', 'error', 'current', 'impedance')
    assert fused.names == FROG_LAYOUT.names + impedance_names(FROG_LAYOUT.legs)
    assert FeatureLayout.from_dict(fused.to_dict()).names == fused.names
    assert 'impedance' not in FROG_LAYOUT.to_dict()
    assert FeatureLayout.from_dict(FROG_LAYOUT.to_dict()).names == FROG_LAYOUT.names
    assert layout_from_names(fused.names).impedance
    assert not layout_from_names(FROG_LAYOUT.names).impedance
    assert layout_from_parameters({'use_impedance': True}).names == fused.names
    assert layout_differences(fused, FROG_LAYOUT) == [
        'feature groups force, error, current, impedance vs force, error, current']


def test_impedance_needs_a_hip_and_a_knee_per_leg() -> None:
    with pytest.raises(FrogTerrainError, match=r'^impedance features need two joints'):
        FeatureLayout.with_joints(('a', 'b'), ('hip', 'knee', 'ankle'), impedance=True)
    with pytest.raises(FrogTerrainError, match='impedance off_n'):
        ImpedanceConfig(on_n=10.0, off_n=20.0)


def test_a_fused_model_is_refused_for_the_shipped_layout_in_one_line(tmp_path) -> None:
    fused = FeatureLayout(impedance=True)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(10, len(fused.names)))
    model = WeightedKnn(fused.names, x, ['ESBR'] * 5 + ['PS4'] * 5)
    save_model(tmp_path / 'fused.npz', model, layout=fused)
    loaded = load_model_file(tmp_path / 'fused.npz')
    assert loaded.layout is not None and loaded.layout.names == fused.names
    check_layout(loaded, fused)
    with pytest.raises(FrogTerrainError) as error:
        check_layout(loaded, FROG_LAYOUT)
    assert '\n' not in str(error.value)
    assert 'feature groups force, error, current, impedance vs force, error, current' in str(
        error.value)
