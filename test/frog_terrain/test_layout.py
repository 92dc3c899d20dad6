"""Feature layouts of any robot: known answers on hand-made traces, windows, parameters, model."""

import numpy as np
import pytest

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import (
    FROG_LAYOUT,
    ExtractorConfig,
    FeatureConfig,
    FeatureLayout,
    StepWindowExtractor,
    WindowConfig,
    config_from_parameters,
    feature_names,
    layout_differences,
    layout_from_names,
    step_features,
)
from frog_terrain.knn import WeightedKnn
from frog_terrain.model import check_layout, load_model_file, save_model

MS = 1_000_000
# Two legs of three joints each, named as a JointState of a home-built robot would name them.
TWO_LEGS = FeatureLayout(legs=('FR', 'FL'), joints=(('FR_hip', 'FR_thigh', 'FR_calf'),
                                                     ('FL_hip', 'FL_thigh', 'FL_calf')),
                         force_scale=(0.5, 2.0), force_units='newtons', commands=False,
                         currents=False, description='home_quad')


def test_frog_layout_is_todays_features():
    assert FROG_LAYOUT.names == feature_names(['rf', 'lf', 'rh', 'lh'], ['hip', 'knee'])
    assert FROG_LAYOUT.names == ExtractorConfig().names and len(FROG_LAYOUT.names) == 100
    assert FROG_LAYOUT.groups == ('force', 'error', 'current')


def test_force_only_layout_of_two_legs_on_a_hand_made_trace():
    assert TWO_LEGS.groups == ('force',)
    assert TWO_LEGS.names == tuple(f'force_{leg}_{s}' for leg in ('FR', 'FL') for s in (
        'mean', 'std', 'min', 'max', 'count_above'))
    # Raw counts: FR reads 0.5 N per count, FL 2 N per count.
    raw = np.array([[100.0, 10.0], [300.0, 50.0], [500.0, 100.0], [100.0, 200.0]])
    v = step_features(raw, None, None, FeatureConfig(force_threshold_n=120.0), TWO_LEGS)
    fr, fl = np.array([50.0, 150.0, 250.0, 50.0]), np.array([20.0, 100.0, 200.0, 400.0])
    np.testing.assert_allclose(v[:5], [125.0, np.std(fr), 50.0, 250.0, 2.0])  # 150, 250 > 120
    np.testing.assert_allclose(v[5:], [180.0, np.std(fl), 20.0, 400.0, 2.0])  # 200, 400


def test_current_group_without_commands_any_joint_count():
    layout = FeatureLayout(legs=('a', 'b'), joints=(('a1', 'a2', 'a3'), ('b1',)),
                           force_units='newtons', commands=False)
    assert layout.groups == ('force', 'current')
    assert layout.names[10:14] == ('current_a1_mean', 'current_a1_std', 'current_a1_min',
                                   'current_a1_max')
    assert layout.names[-1] == 'current_b1_max' and len(layout.names) == 10 + 4 * 4
    force = np.array([[1.0, 2.0], [3.0, 4.0]])
    current = np.array([[1.0, 2.0, 3.0, 4.0], [3.0, 2.0, 1.0, 0.0]])
    v = step_features(force, None, current, FeatureConfig(), layout)
    np.testing.assert_allclose(v[10:14], [2.0, 1.0, 1.0, 3.0])
    np.testing.assert_allclose(v[-4:], [2.0, 2.0, 0.0, 4.0])


def _run(cfg, force, current=None):
    """Feed a (n, legs) force trace at 500 Hz; return the results."""
    ex = StepWindowExtractor(cfg)
    n = len(force)
    results = []
    nj = len(cfg.joint_names)
    for i in range(n):
        c = current[i] if current is not None else np.zeros(nj)
        results += ex.add_sample(i * 2 * MS, force[i], np.zeros(nj), None, c)
    return results


def test_stance_window_runs_from_touchdown_to_liftoff_plus_margin():
    layout = FeatureLayout(legs=('FR',), joints=(('FR_knee',),), force_units='newtons',
                           commands=False, currents=False)
    cfg = ExtractorConfig(layout=layout, window_s=1.0, window=WindowConfig('stance', 0.02),
                          touchdown=ExtractorConfig().touchdown)
    force = np.zeros((600, 1))
    force[:50] = 100.0       # standing, then 0.3 s in the air
    force[200:350] = 80.0    # a 0.3 s stance: touchdown at sample 200, lift-off at 350
    force[200:210] = 200.0   # the impact
    results = _run(cfg, force)
    assert len(results) == 1 and results[0].drop_reason == ''
    r = results[0]
    # Window: [touchdown 400 ms, lift-off 700 ms + 20 ms margin] = samples 200..360.
    assert (r.touchdown_ns, r.start_ns, r.end_ns, r.sample_count) == (
        400 * MS, 400 * MS, 720 * MS, 161)
    expected = step_features(force[200:361], None, None, cfg.features, layout)
    np.testing.assert_array_equal(r.values, expected)
    assert r.values[0] == pytest.approx((10 * 200.0 + 140 * 80.0) / 161)


def test_gait_window_is_a_fraction_of_the_legs_period():
    layout = FeatureLayout(legs=('FR',), joints=((),), force_units='newtons',
                           commands=False, currents=False)
    cfg = ExtractorConfig(layout=layout, window_s=2.0, window=WindowConfig('gait',
                                                                           gait_fraction=0.5))
    force = np.zeros((1000, 1))
    for td in (200, 600):  # touchdowns 0.8 s apart, 0.4 s stances
        force[td:td + 200] = 100.0
    results = _run(cfg, force)
    assert [r.drop_reason for r in results] == ['gait_period_unknown', '']
    r = results[1]
    # Half of the 0.8 s period: [1200 ms, 1600 ms].
    assert (r.start_ns, r.end_ns, r.sample_count) == (1200 * MS, 1600 * MS, 201)
    np.testing.assert_array_equal(
        r.values, step_features(force[600:801], None, None, cfg.features, layout))


def test_parameters_give_the_layout_and_name_what_is_wrong():
    cfg = config_from_parameters({
        'legs': ['FR', 'FL'], 'joint_names': ['FR_hip', 'FR_thigh', 'FR_calf', 'FL_knee'],
        'joints_per_leg': [3, 1], 'force_scale': [0.1], 'force_units': 'newtons',
        'use_commands': False, 'description': 'go', 'window_mode': 'stance'})
    layout = cfg.feature_layout
    assert layout.joints == (('FR_hip', 'FR_thigh', 'FR_calf'), ('FL_knee',))
    assert layout.scale.tolist() == [0.1, 0.1] and layout.groups == ('force', 'current')
    assert cfg.window.mode == 'stance' and config_from_parameters({}).names == FROG_LAYOUT.names
    for values, field in [({'joints_per_leg': [1, 1]}, 'joints_per_leg'),
                          ({'legs': ['a', 'b'], 'joint_names': ['x', 'y', 'z']}, 'joint_names'),
                          ({'force_scale': [1.0, 2.0]}, 'force_scale'),
                          ({'force_units': 'counts'}, 'force_units'),
                          ({'window_mode': 'always'}, 'window_mode'),
                          ({'legz': ['a']}, 'legz')]:
        with pytest.raises(FrogTerrainError, match=field) as info:
            config_from_parameters(values)
        assert '\n' not in str(info.value)


def test_names_show_legs_joints_and_groups():
    shown = layout_from_names(TWO_LEGS.names)
    assert shown.legs == ('FR', 'FL') and shown.groups == ('force',)
    shown = layout_from_names(FROG_LAYOUT.names)
    assert shown.joints == FROG_LAYOUT.joints and shown.groups == FROG_LAYOUT.groups
    # An unnamed description matches any; everything else that differs is named.
    assert layout_differences(FROG_LAYOUT, TWO_LEGS) == [
        'legs rf, lf, rh, lh vs FR, FL', 'feature groups force, error, current vs force',
        'joints rf_hip, rf_knee, lf_hip, lf_knee, rh_hip, rh_knee, lh_hip, lh_knee vs FR_hip, '
        'FR_thigh, FR_calf, FL_hip, FL_thigh, FL_calf', 'force units fsr_volts vs newtons']


def _model(layout, tmp_path, name='m.npz'):
    rng = np.random.default_rng(3)
    x = rng.normal(size=(6, len(layout.names)))
    path = tmp_path / name
    save_model(path, WeightedKnn(layout.names, x, ['a', 'b'] * 3), layout)
    return path


def test_model_records_its_layout_and_refuses_another(tmp_path):
    loaded = load_model_file(_model(TWO_LEGS, tmp_path))
    assert loaded.layout == TWO_LEGS and not loaded.layout_from_names
    check_layout(loaded, TWO_LEGS)  # the same robot: accepted
    other = FeatureLayout(legs=('FR', 'FL'), joints=TWO_LEGS.joints, force_scale=(0.5, 2.0),
                          force_units='newtons', commands=False, currents=False,
                          description='other_quad')
    with pytest.raises(FrogTerrainError, match="description 'home_quad' vs 'other_quad'") as e:
        check_layout(loaded, other)
    assert '\n' not in str(e.value)
    with pytest.raises(FrogTerrainError, match='legs FR, FL vs rf, lf, rh, lh'):
        check_layout(loaded, FROG_LAYOUT)
    rescaled = FeatureLayout(legs=('FR', 'FL'), joints=TWO_LEGS.joints, force_scale=(1.0,),
                             force_units='newtons', commands=False, currents=False)
    with pytest.raises(FrogTerrainError, match='force scale'):
        check_layout(loaded, rescaled)
    with pytest.raises(FrogTerrainError, match='features'):
        save_model(tmp_path / 'x.npz', WeightedKnn(TWO_LEGS.names, np.zeros((2, 10)),
                                                   ['a', 'b']), FROG_LAYOUT)


def test_shipped_model_loads_as_frog_layout():
    from frog_terrain.nodes.substrate_classifier import DEFAULT_MODEL
    loaded = load_model_file(DEFAULT_MODEL)
    # Recorded (force scale written out per leg) or, for older files, told from the names.
    assert loaded.layout.to_dict() == FROG_LAYOUT.to_dict() and not loaded.layout_from_names
    check_layout(loaded, FROG_LAYOUT)
    with pytest.raises(FrogTerrainError, match='feature groups force, error, current vs force'):
        check_layout(loaded, layout_from_names(TWO_LEGS.names), names_only=True)


def test_stance_window_from_contact_messages_and_a_stance_too_long():
    layout = FeatureLayout(legs=('FR', 'FL'), joints=((), ()), force_units='newtons',
                           commands=False, currents=False)
    cfg = ExtractorConfig(layout=layout, window_s=0.5, touchdown_source='contact',
                          window=WindowConfig('stance', 0.0))
    ex = StepWindowExtractor(cfg)
    assert ex.add_touchdown('FR', 1, 100 * MS) == ''
    assert ex.add_touchdown('FL', 1, 120 * MS) == ''
    results = []
    for i in range(500):
        if i == 150:
            ex.add_liftoff('FR', 300 * MS)  # FL never lifts off within 0.5 s
        results += ex.add_sample(i * 2 * MS, [float(i), 1.0], [], None, None)
    assert [(r.leg, r.drop_reason) for r in results] == [('FR', ''), ('FL', 'window_too_long')]
    fr = results[0]
    assert (fr.start_ns, fr.end_ns, fr.sample_count) == (100 * MS, 300 * MS, 101)
    assert fr.values[0] == pytest.approx(100.0)  # mean of samples 50..150
