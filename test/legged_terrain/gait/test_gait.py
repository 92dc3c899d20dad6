"""Pure tests of legged_terrain.gait.adaptation on known answers (no ROS)."""

import math

import numpy as np
import pytest

from frog_terrain.errors import FrogTerrainError
from legged_terrain.gait.adaptation import (
    ESBR_PROFILE,
    LABEL_UNKNOWN,
    PS4_PROFILE,
    GaitAdaptation,
    GaitConfig,
    GaitMode,
    ImpedanceObservation,
    ImpedanceStatus,
    TerrainObservation,
    TerrainStatus,
    check_terrain,
    default_class_softness,
    ground_stiffness_from_combined,
    interpolate_profile,
    leg_stiffness_for_target,
    rate_limit,
    softness_from_ground_stiffness,
    softness_from_scores,
)

NAMES = ('ESBR', 'PS1', 'PS2', 'PS3', 'PS4')


def terrain(stamp, label='ESBR', confidence=1.0, scores=None, status=TerrainStatus.OK,
            names=NAMES, stiffness=math.nan):
    if scores is None:
        scores = [1.0 if n == label else 0.0 for n in names]
    return TerrainObservation(stamp_s=stamp, label=label, status=int(status),
                              confidence=confidence, class_names=tuple(names),
                              class_scores=np.array(scores, dtype=float),
                              stiffness_n_per_m=stiffness)


def impedance(stamp, leg='rf', k=1000.0, status=ImpedanceStatus.FINAL, std=10.0,
              converged=True, touchdown=None):
    return ImpedanceObservation(stamp_s=stamp, leg=leg, status=int(status), stiffness_n_per_m=k,
                                stiffness_std_n_per_m=std, converged=converged,
                                touchdown_stamp_s=stamp - 0.5 if touchdown is None else touchdown)


def adapted(adaptation, label, start, count):
    """Feed ``count`` agreeing estimates of ``label`` one second apart; return the last output."""
    output = None
    for i in range(count):
        output = adaptation.update_terrain(terrain(start + i, label))
    return output


# --- springs in series (seed 000, eq. 19) ------------------------------------------------------

def test_ground_from_combined_inverts_series_springs():
    # 1/k_c = 1/k_leg + 1/k_ground with k_leg = 3000, k_ground = 6000 -> k_c = 2000.
    assert ground_stiffness_from_combined(2000.0, 3000.0) == pytest.approx(6000.0)


def test_ground_is_rigid_when_combined_reaches_leg():
    assert math.isinf(ground_stiffness_from_combined(3113.0, 3113.0))
    assert math.isinf(ground_stiffness_from_combined(3392.6, 3113.0))  # HADE rigid, Tab. 2


def test_ground_from_combined_rejects_nan_and_non_positive():
    for bad in (math.nan, 0.0, -5.0, math.inf):
        with pytest.raises(FrogTerrainError):
            ground_stiffness_from_combined(bad, 3000.0)


def test_leg_for_target_holds_the_series_total():
    leg, reachable = leg_stiffness_for_target(1500.0, 6000.0, 100.0, 10000.0)
    assert reachable
    assert leg == pytest.approx(2000.0)
    assert 1.0 / (1.0 / leg + 1.0 / 6000.0) == pytest.approx(1500.0)


def test_leg_for_target_on_rigid_ground_is_the_target():
    assert leg_stiffness_for_target(1500.0, math.inf, 100.0, 10000.0) == (1500.0, True)


def test_leg_for_target_clamps_and_reports():
    # Ground softer than the target: no leg reaches it -> the stiffest leg.
    assert leg_stiffness_for_target(1500.0, 1200.0, 100.0, 10000.0) == (10000.0, False)
    assert leg_stiffness_for_target(1500.0, 1500.0, 100.0, 10000.0) == (10000.0, False)
    # Reachable in principle, but over the leg's maximum: 1/(1/1500 - 1/1600) = 24000.
    assert leg_stiffness_for_target(1500.0, 1600.0, 100.0, 10000.0) == (10000.0, False)
    # Under the minimum.
    assert leg_stiffness_for_target(200.0, math.inf, 300.0, 10000.0) == (300.0, False)


# --- softness and interpolation (seed 001, Tab. 1, Section 4.3) -------------------------------

def test_class_softness_anchors_and_order():
    softness = default_class_softness()
    assert softness['ESBR'] == 0.0
    assert softness['PS4'] == 1.0
    values = [softness[name] for name in NAMES]
    assert values == sorted(values)
    assert softness['PS1'] == pytest.approx(0.3916, abs=1e-3)


def test_softness_from_scores_is_the_weighted_mean_and_ignores_unmapped_classes():
    softness = {'ESBR': 0.0, 'PS4': 1.0}
    s, share = softness_from_scores(('ESBR', 'PS4', 'sand'), np.array([0.25, 0.25, 0.5]),
                                    softness)
    assert s == pytest.approx(0.5)
    assert share == pytest.approx(0.5)
    s, share = softness_from_scores(('sand',), np.array([1.0]), softness)
    assert math.isnan(s) and share == 0.0
    # Any flat sequence of numbers (a tuple from a message); anything else is refused.
    assert softness_from_scores(('ESBR', 'PS4'), (0.25, 0.75), softness) == (0.75, 1.0)
    for bad in ([0.5], np.ones((1, 2)), 0.5):
        with pytest.raises(FrogTerrainError):
            softness_from_scores(('ESBR', 'PS4'), bad, softness)


def test_interpolation_anchors_are_the_paper_values():
    firm = interpolate_profile(ESBR_PROFILE, PS4_PROFILE, 0.0)
    soft = interpolate_profile(ESBR_PROFILE, PS4_PROFILE, 1.0)
    assert math.degrees(firm.hip_initial_angle_rad) == pytest.approx(15.0)
    assert math.degrees(firm.knee_initial_angle_rad) == pytest.approx(28.0)
    assert math.degrees(soft.hip_initial_angle_rad) == pytest.approx(8.0)
    assert math.degrees(soft.knee_initial_angle_rad) == pytest.approx(14.0)
    # Section 3 / 4.3: smaller touchdown angle, faster lift and drop, larger lift on PS4.
    assert soft.touchdown_angle_rad < firm.touchdown_angle_rad
    assert soft.lift_rate_m_per_s > firm.lift_rate_m_per_s
    assert soft.drop_rate_m_per_s > firm.drop_rate_m_per_s
    assert soft.lift_height_m > firm.lift_height_m


def test_interpolation_is_linear_and_clamped():
    mid = interpolate_profile(ESBR_PROFILE, PS4_PROFILE, 0.5)
    assert math.degrees(mid.hip_initial_angle_rad) == pytest.approx(11.5)
    assert math.degrees(mid.knee_initial_angle_rad) == pytest.approx(21.0)
    assert interpolate_profile(ESBR_PROFILE, PS4_PROFILE, 7.0) == PS4_PROFILE
    with pytest.raises(FrogTerrainError):
        interpolate_profile(ESBR_PROFILE, PS4_PROFILE, math.nan)


def test_softness_from_ground_stiffness_log_scale():
    assert softness_from_ground_stiffness(90000.0, 90000.0, 6000.0) == 0.0
    assert softness_from_ground_stiffness(6000.0, 90000.0, 6000.0) == 1.0
    assert softness_from_ground_stiffness(math.sqrt(90000.0 * 6000.0), 90000.0,
                                          6000.0) == pytest.approx(0.5)
    assert softness_from_ground_stiffness(math.inf, 90000.0, 6000.0) == 0.0


def test_rate_limit():
    assert rate_limit(0.0, 1.0, 0.25) == 0.25
    assert rate_limit(1.0, 0.0, 0.25) == 0.75
    assert rate_limit(0.5, 0.6, 0.25) == 0.6


# --- config validation --------------------------------------------------------------------------

@pytest.mark.parametrize('changes', [
    {'legs': ()}, {'legs': ('rf', 'rf')}, {'safe_softness': 1.5}, {'hysteresis_count': 0},
    {'terrain_stale_after_s': 0.0}, {'leg_stiffness_min_n_per_m': 5000.0,
                                     'leg_stiffness_max_n_per_m': 1000.0},
    {'target_total_stiffness_n_per_m': math.nan}, {'class_softness': {'unknown': 0.5}},
])
def test_config_rejects_bad_values(changes):
    with pytest.raises(FrogTerrainError):
        GaitConfig(**changes)


# --- the adaptation state machine ---------------------------------------------------------------

def test_starts_in_safe_default_at_the_cautious_end():
    output = GaitAdaptation().output
    assert output.mode == GaitMode.SAFE_DEFAULT
    assert output.substrate == LABEL_UNKNOWN
    assert output.softness_index == 1.0
    assert output.profile == PS4_PROFILE
    assert 'no terrain estimate yet' in output.reason
    assert np.all(output.leg_stiffness_n_per_m == 1500.0)
    assert np.all(np.isnan(output.ground_stiffness_n_per_m))


def test_hysteresis_needs_consecutive_agreeing_estimates():
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=2, max_softness_step=1.0))
    first = adaptation.update_terrain(terrain(1.0, 'ESBR'))
    assert first.mode == GaitMode.SAFE_DEFAULT
    assert 'waiting for 2 agreeing' in first.reason
    second = adaptation.update_terrain(terrain(2.0, 'ESBR'))
    assert second.mode == GaitMode.ADAPTED
    assert second.substrate == 'ESBR'
    assert second.softness_index == 0.0
    # One PS4 among ESBR estimates changes nothing (no flapping) ...
    for stamp, label in ((3.0, 'PS4'), (4.0, 'ESBR'), (5.0, 'PS4'), (6.0, 'ESBR')):
        output = adaptation.update_terrain(terrain(stamp, label))
        assert output.substrate == 'ESBR'
        assert output.softness_index == 0.0
    # ... two in a row do.
    adaptation.update_terrain(terrain(7.0, 'PS4'))
    output = adaptation.update_terrain(terrain(8.0, 'PS4'))
    assert output.substrate == 'PS4'
    assert output.softness_index == 1.0


def test_duplicate_latched_estimate_does_not_count_twice():
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=2))
    adaptation.update_terrain(terrain(1.0, 'ESBR'))
    output = adaptation.update_terrain(terrain(1.0, 'ESBR'))
    assert adaptation.last_refusal[0] == 'duplicate'
    assert output.mode == GaitMode.SAFE_DEFAULT


def test_rate_limit_between_steps():
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=1, max_softness_step=0.25))
    # Leaving the safe default (s = 1) towards ESBR (s = 0): 0.25 per accepted estimate.
    values = [adaptation.update_terrain(terrain(1.0 + i, 'ESBR')).softness_index
              for i in range(5)]
    assert values == pytest.approx([0.75, 0.5, 0.25, 0.0, 0.0])
    mid = adaptation.output.profile
    assert mid == ESBR_PROFILE


def test_interpolates_from_scores_not_only_the_label():
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=1, max_softness_step=1.0))
    scores = [0.6, 0.0, 0.0, 0.0, 0.4]
    output = adaptation.update_terrain(terrain(1.0, 'ESBR', confidence=0.6, scores=scores))
    assert output.mode == GaitMode.ADAPTED
    assert output.softness_index == pytest.approx(0.4)
    assert math.degrees(output.profile.hip_initial_angle_rad) == pytest.approx(15.0 - 0.4 * 7.0)


def test_deadband_ignores_small_score_changes():
    config = GaitConfig(hysteresis_count=1, max_softness_step=1.0, softness_deadband=0.05)
    adaptation = GaitAdaptation(config)
    adaptation.update_terrain(terrain(1.0, 'ESBR', confidence=0.9,
                                      scores=[0.9, 0.0, 0.0, 0.0, 0.1]))
    output = adaptation.update_terrain(terrain(2.0, 'ESBR', confidence=0.88,
                                               scores=[0.88, 0.0, 0.0, 0.0, 0.12]))
    assert output.softness_index == pytest.approx(0.1)


def test_stale_in_message_time_and_recovery():
    config = GaitConfig(hysteresis_count=1, max_softness_step=0.5, terrain_stale_after_s=5.0)
    adaptation = GaitAdaptation(config)
    adaptation.update_terrain(terrain(10.0, 'ESBR'))
    adaptation.update_terrain(terrain(11.0, 'ESBR'))
    assert adaptation.output.softness_index == 0.0
    # An impedance estimate advances "now"; within the limit nothing changes.
    assert adaptation.update_impedance(impedance(16.0)).mode == GaitMode.ADAPTED
    output = adaptation.update_impedance(impedance(16.5))
    assert output.mode == GaitMode.SAFE_DEFAULT
    assert 'terrain estimate stale (5.5 s)' in output.reason
    assert output.softness_index == 1.0  # into caution at once
    # Recovery: N agreeing estimates again, then rate limited from the safe default.
    output = adaptation.update_terrain(terrain(17.0, 'ESBR'))
    assert output.mode == GaitMode.ADAPTED and output.softness_index == 0.5


def test_estimate_already_stale_on_arrival():
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=1, terrain_stale_after_s=5.0))
    adaptation.observe_time(100.0, 'joint_states')
    output = adaptation.update_terrain(terrain(90.0, 'ESBR'))
    assert output.mode == GaitMode.SAFE_DEFAULT
    assert 'stale (10.0 s)' in output.reason


def test_same_inputs_give_same_outputs():
    def run():
        adaptation = GaitAdaptation(GaitConfig(hysteresis_count=2))
        outputs = []
        for i, label in enumerate(['PS1', 'PS1', 'PS2', 'PS1', 'PS4', 'PS4', 'PS4']):
            outputs.append(adaptation.update_terrain(terrain(float(i), label)))
            outputs.append(adaptation.update_impedance(impedance(i + 0.5, k=1000.0 + 100 * i)))
        return outputs

    first, second = run(), run()
    assert all(a.same_setpoints(b) and a.stamp_s == b.stamp_s
               for a, b in zip(first, second, strict=True))


@pytest.mark.parametrize(('obs', 'kind'), [
    (terrain(1.0, LABEL_UNKNOWN, confidence=0.0, scores=[0.0] * 5,
             status=TerrainStatus.UNKNOWN), 'unknown'),
    (terrain(1.0, LABEL_UNKNOWN, confidence=0.0, scores=[0.0] * 5), 'unknown'),
    (terrain(1.0, 'PS1', confidence=0.4, scores=[0.3, 0.4, 0.3, 0.0, 0.0],
             status=TerrainStatus.LOW_CONFIDENCE), 'low_confidence'),
    (terrain(1.0, 'PS1', confidence=0.4, scores=[0.3, 0.4, 0.3, 0.0, 0.0]), 'low_confidence'),
    (terrain(1.0, 'PS1', status=TerrainStatus.STALE), 'stale'),
    (terrain(1.0, 'PS1', confidence=math.nan), 'invalid'),
    (terrain(1.0, 'PS1', scores=[math.nan, 1.0, 0.0, 0.0, 0.0]), 'invalid'),
    (terrain(1.0, 'PS1', scores=[0.5, 0.5]), 'invalid'),
    (terrain(1.0, 'PS1', scores=[[0.0, 1.0, 0.0, 0.0, 0.0]]), 'invalid'),  # not a flat vector
    (terrain(1.0, 'PS1', scores=[-0.5, 1.5, 0.0, 0.0, 0.0]), 'invalid'),
    (terrain(1.0, 'PS1', scores=[math.inf, 1.0, 0.0, 0.0, 0.0]), 'invalid'),
    (terrain(1.0, 'PS1', scores=[0.0, 0.5, 0.0, 0.0, 0.0], confidence=0.5), 'invalid'),
    (terrain(1.0, 'PS1', stiffness=-3.0), 'invalid'),
    (terrain(1.0, 'PS1', confidence=0.8, scores=[0.8, 0.2, 0.0, 0.0, 0.0]), 'contradictory'),
    (terrain(1.0, 'gravel', names=('gravel', 'ESBR'), scores=[1.0, 0.0]), 'unmapped'),
    (terrain(1.0, 'PS9', names=NAMES + ('PS9',), scores=[0, 0, 0, 0, 0, 1.0]), 'unmapped'),
])
def test_bad_terrain_estimates_go_to_safe_default_with_a_reason(obs, kind):
    assert check_terrain(obs, GaitConfig())[0] == kind
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=1, max_softness_step=1.0))
    adaptation.update_terrain(terrain(0.5, 'ESBR'))
    assert adaptation.output.mode == GaitMode.ADAPTED
    output = adaptation.update_terrain(obs)
    assert adaptation.last_refusal[0] == kind
    assert output.mode == GaitMode.SAFE_DEFAULT
    assert output.profile == PS4_PROFILE
    assert output.reason.startswith(adaptation.last_refusal[1])


def test_terrain_out_of_order_is_refused():
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=1))
    adaptation.update_terrain(terrain(5.0, 'ESBR'))
    before = adaptation.output
    output = adaptation.update_terrain(terrain(4.5, 'PS4'))
    assert adaptation.last_refusal[0] == 'out_of_order'
    assert output.same_setpoints(before)


def test_clock_jump_back_resets_the_state():
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=1, clock_jump_back_s=1.0))
    adaptation.update_terrain(terrain(100.0, 'ESBR'))
    adaptation.update_impedance(impedance(100.5, k=1000.0))
    # The source restarts from t = 2 s (a bag replayed again).
    output = adaptation.update_impedance(impedance(2.0, k=1000.0))
    assert output.mode == GaitMode.SAFE_DEFAULT
    assert 'jumped back' in output.reason
    assert adaptation.now_s == 2.0
    # New estimates of the restarted source are used at once.
    output = adaptation.update_terrain(terrain(3.0, 'ESBR'))
    assert output.mode == GaitMode.ADAPTED
    assert 'jumped back' not in output.reason


# --- leg stiffness ------------------------------------------------------------------------------

def leg_config(**changes):
    base = {'legs': ('hade',), 'target_total_stiffness_n_per_m': 1500.0,
            'identified_leg_stiffness_n_per_m': 3000.0, 'leg_stiffness_min_n_per_m': 300.0,
            'leg_stiffness_max_n_per_m': 10000.0, 'max_stiffness_step_ratio': 100.0}
    base.update(changes)
    return GaitConfig(**base)


def test_leg_setpoint_from_combined_estimate():
    adaptation = GaitAdaptation(leg_config())
    # k_c = 2000 with the leg at 3000 -> ground 6000 -> leg 2000 holds 1500 in series.
    output = adaptation.update_impedance(impedance(1.0, 'hade', k=2000.0))
    assert output.ground_stiffness_n_per_m[0] == pytest.approx(6000.0)
    assert output.leg_stiffness_n_per_m[0] == pytest.approx(2000.0)
    assert 'hade' not in output.reason


def test_leg_setpoint_on_rigid_ground_and_unreachable_target():
    adaptation = GaitAdaptation(leg_config())
    output = adaptation.update_impedance(impedance(1.0, 'hade', k=3392.6))
    assert math.isinf(output.ground_stiffness_n_per_m[0])
    assert output.leg_stiffness_n_per_m[0] == pytest.approx(1500.0)
    # k_c = 1000 with the leg at 3000 -> ground 1500 = target: unreachable -> max, said so.
    output = adaptation.update_impedance(impedance(2.0, 'hade', k=1000.0))
    assert output.ground_stiffness_n_per_m[0] == pytest.approx(1500.0)
    assert output.leg_stiffness_n_per_m[0] == 10000.0
    assert 'not reachable' in output.reason


def test_leg_setpoint_rate_limited_per_final_estimate():
    adaptation = GaitAdaptation(leg_config(max_stiffness_step_ratio=0.1))
    values = [adaptation.update_impedance(impedance(1.0 + i, 'hade', k=2000.0))
              .leg_stiffness_n_per_m[0] for i in range(3)]
    assert values == pytest.approx([1650.0, 1815.0, 1996.5])
    # Back to rigid ground (target 1500): down by at most a factor 1.1 per estimate.
    output = adaptation.update_impedance(impedance(4.0, 'hade', k=3392.6))
    assert output.leg_stiffness_n_per_m[0] == pytest.approx(1996.5 / 1.1)


def test_provisional_estimates_do_not_move_the_setpoint():
    adaptation = GaitAdaptation(leg_config())
    output = adaptation.update_impedance(
        impedance(1.0, 'hade', k=2000.0, status=ImpedanceStatus.IDENTIFYING))
    assert output.leg_stiffness_n_per_m[0] == 1500.0
    assert math.isnan(output.ground_stiffness_n_per_m[0])


@pytest.mark.parametrize(('obs', 'kind'), [
    (impedance(1.0, 'hade', k=math.nan), 'invalid'),
    (impedance(1.0, 'hade', k=-10.0), 'invalid'),
    (impedance(1.0, 'hade', k=2000.0, converged=False), 'unconverged'),
    (impedance(1.0, 'hade', k=2000.0, std=1500.0), 'uncertain'),
])
def test_bad_impedance_keeps_default_and_says_why(obs, kind):
    adaptation = GaitAdaptation(leg_config())
    output = adaptation.update_impedance(obs)
    assert adaptation.last_refusal[0] == kind
    assert output.leg_stiffness_n_per_m[0] == 1500.0
    assert 'hade:' in output.reason and 'default leg set-point' in output.reason


def test_unknown_leg_is_refused():
    adaptation = GaitAdaptation(leg_config())
    adaptation.update_impedance(impedance(1.0, 'xx'))
    assert adaptation.last_refusal[0] == 'unknown_leg'


def test_stale_leg_estimate_falls_back_to_default():
    adaptation = GaitAdaptation(leg_config(impedance_stale_after_s=5.0))
    adaptation.update_impedance(impedance(1.0, 'hade', k=2000.0))
    output = adaptation.observe_time(6.5)
    assert output.leg_stiffness_n_per_m[0] == 1500.0
    assert math.isnan(output.ground_stiffness_n_per_m[0])
    assert 'hade: ground stiffness stale (5.5 s), default leg set-point' in output.reason


def test_setpoint_history_gives_the_leg_in_force():
    adaptation = GaitAdaptation(leg_config(use_setpoint_history=True))
    # First contact: the leg was at the default 1500; k_c = 1000 -> ground 3000 -> leg 3000.
    output = adaptation.update_impedance(impedance(1.0, 'hade', k=1000.0, touchdown=0.5))
    assert output.ground_stiffness_n_per_m[0] == pytest.approx(3000.0)
    assert output.leg_stiffness_n_per_m[0] == pytest.approx(3000.0)
    # Second contact touched down after that set-point: leg 3000 in series with 3000 -> 1500.
    output = adaptation.update_impedance(impedance(2.0, 'hade', k=1500.0, touchdown=1.5))
    assert output.ground_stiffness_n_per_m[0] == pytest.approx(3000.0)
    assert output.leg_stiffness_n_per_m[0] == pytest.approx(3000.0)


def test_ground_stiffness_blends_into_softness():
    config = GaitConfig(legs=('hade',), hysteresis_count=1, max_softness_step=1.0,
                        ground_stiffness_weight=0.5, identified_leg_stiffness_n_per_m=1e9,
                        firm_ground_n_per_m=90000.0, soft_ground_n_per_m=6000.0)
    adaptation = GaitAdaptation(config)
    adaptation.update_impedance(impedance(1.0, 'hade', k=6000.0, std=1.0))
    output = adaptation.update_terrain(terrain(2.0, 'ESBR'))
    assert output.softness_index == pytest.approx(0.5, abs=1e-3)


def test_reconfigure_rechecks_the_held_estimate():
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=1, max_softness_step=1.0))
    adaptation.update_terrain(terrain(1.0, 'PS1', confidence=0.7,
                                      scores=[0.3, 0.7, 0.0, 0.0, 0.0]))
    assert adaptation.output.mode == GaitMode.ADAPTED
    output = adaptation.reconfigure(GaitConfig(hysteresis_count=1, min_confidence=0.8))
    assert output.mode == GaitMode.SAFE_DEFAULT
    assert 'confidence 0.70 < 0.80' in output.reason
    with pytest.raises(FrogTerrainError):
        adaptation.reconfigure(GaitConfig(legs=('hade',)))


def test_fail_safe_forgets_estimates_and_says_why():
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=1))
    adaptation.update_terrain(terrain(1.0, 'ESBR'))
    output = adaptation.fail_safe('internal error on x')
    assert output.mode == GaitMode.SAFE_DEFAULT
    assert output.reason.startswith('internal error on x')
    assert output.stamp_s == 1.0


def test_zero_mapped_share_is_refused_even_without_a_minimum():
    config = GaitConfig(min_mapped_share=0.0, class_softness={'ESBR': 0.0, 'PS4': 1.0})
    obs = terrain(1.0, 'ESBR', names=('ESBR', 'gravel'), scores=[0.0, 1.0], confidence=0.0,
                  status=TerrainStatus.OK)
    # ESBR has score 0 here: contradictory first; a mapped label with no mapped share at all:
    assert check_terrain(obs, config)[0] == 'contradictory'
    obs = terrain(1.0, 'ESBR', names=('ESBR', 'gravel'), scores=[0.5, 0.5], confidence=0.5)
    assert check_terrain(obs, GaitConfig(min_mapped_share=0.6, min_confidence=0.5,
                                         class_softness={'ESBR': 0.0}))[0] == 'unmapped'


def test_label_only_estimate_uses_the_label_softness():
    adaptation = GaitAdaptation(GaitConfig(hysteresis_count=1, max_softness_step=1.0))
    obs = TerrainObservation(stamp_s=1.0, label='PS3', status=int(TerrainStatus.OK),
                             confidence=0.9, class_names=(), class_scores=np.zeros(0))
    output = adaptation.update_terrain(obs)
    assert output.mode == GaitMode.ADAPTED
    assert output.softness_index == pytest.approx(default_class_softness()['PS3'])


# --- the quiet path: inputs that only move message time on ------------------------------------

class _AlwaysEvaluated(GaitAdaptation):
    """The adaptation with every input evaluated in full (no quiet path)."""

    def _advance_quietly(self, stream, stamp_s):
        return False


def _same_output(a, b):
    """Assert two outputs equal, every float bit for bit."""
    def bits(x):
        return np.asarray(x, dtype=np.float64).view(np.int64).tolist()

    assert (a.mode, a.reason, a.substrate, a.legs, a.notes) == (
        b.mode, b.reason, b.substrate, b.legs, b.notes)
    assert a.profile == b.profile
    assert bits(a.stamp_s) == bits(b.stamp_s)
    assert bits(a.softness_index) == bits(b.softness_index)
    assert bits(a.target_total_stiffness_n_per_m) == bits(b.target_total_stiffness_n_per_m)
    assert bits(a.leg_stiffness_n_per_m) == bits(b.leg_stiffness_n_per_m)
    assert bits(a.ground_stiffness_n_per_m) == bits(b.ground_stiffness_n_per_m)


def _random_inputs(rng, legs, count):
    """Yield (method name, args) of a random input stream: mostly provisional estimates."""
    t = 1.0
    for _ in range(count):
        r = rng.random()
        t += (rng.choice([-30.0, -2.0, -0.5]) if r < 0.004 else
              rng.choice([2.5, 12.0, 25.0]) if r < 0.01 else
              rng.choice([0.005, 0.005, 0.0, 0.05, -0.001, 0.5]))
        kind = rng.random()
        if kind < 0.04:
            label = rng.choice(NAMES[:3]) if rng.random() < 0.9 else rng.choice(NAMES)
            status = rng.choice([TerrainStatus.OK] * 6 + [TerrainStatus.LOW_CONFIDENCE,
                                                          TerrainStatus.STALE])
            yield 'update_terrain', (terrain(t, label, status=status),)
        elif kind < 0.05:
            yield 'observe_time', (t if rng.random() < 0.95 else math.nan, 'joint_states')
        elif kind < 0.052:
            yield 'reconfigure', (leg_config(legs=legs, impedance_stale_after_s=rng.choice(
                [0.3, 2.0, 20.0]), terrain_stale_after_s=rng.choice([1.0, 10.0])),)
        else:
            leg = rng.choice(legs) if rng.random() < 0.99 else 'xx'
            status = rng.choice([ImpedanceStatus.IDENTIFYING] * 25 + [
                ImpedanceStatus.FINAL, ImpedanceStatus.FINAL, ImpedanceStatus.REJECTED, 7])
            k = rng.choice([rng.uniform(300.0, 20000.0)] * 5 + [math.nan])
            yield 'update_impedance', (impedance(t, leg, k, status, std=rng.uniform(0.0, 600.0),
                                                 converged=rng.random() < 0.9),)


@pytest.mark.parametrize('seed', range(8))
def test_quiet_inputs_give_what_a_full_evaluation_gives(seed):
    # Provisional estimates and stamps that only move "now" skip the evaluation; the outputs,
    # refusals and message time are those of evaluating every input, through staleness,
    # clock jumps, reconfiguration and bad input.
    import random

    rng = random.Random(seed)
    legs = ('hade',) if seed % 2 else ('rf', 'lf', 'rh', 'lh')
    config = leg_config(legs=legs, impedance_stale_after_s=3.0, terrain_stale_after_s=4.0,
                        use_setpoint_history=seed % 3 == 0, hysteresis_count=1 + seed % 2)
    quiet, full = GaitAdaptation(config), _AlwaysEvaluated(config)
    skipped = 0
    for name, args in _random_inputs(rng, legs, 4000):
        revision = quiet.revision
        results = []
        for adaptation in (quiet, full):
            try:
                results.append(getattr(adaptation, name)(*args))
            except FrogTerrainError as error:
                results.append(str(error))
        if isinstance(results[1], str):
            assert results[0] == results[1]
        else:
            _same_output(*results)
        assert quiet.last_refusal == full.last_refusal
        assert quiet.now_s == full.now_s or math.isnan(quiet.now_s) and math.isnan(full.now_s)
        if quiet.revision == revision:
            skipped += 1
            assert quiet.output.same_setpoints(full.output)
    assert skipped > 2500  # most inputs took the quiet path


def test_take_methods_are_the_update_methods_without_the_output():
    config = leg_config(legs=('rf',))
    a, b = GaitAdaptation(config), GaitAdaptation(config)
    for stamp, status, k in ((1.0, 0, 900.0), (1.005, 0, 950.0), (1.2, 1, 1000.0),
                             (1.3, 2, math.nan), (1.4, 9, 1.0), (1.5, 0, 1.0)):
        obs = impedance(stamp, 'rf', k, status, std=20.0, touchdown=stamp - 0.4)
        a.take_impedance('rf', stamp, status, k, 20.0, True, stamp - 0.4, '')
        _same_output(a.output, b.update_impedance(obs))
        assert a.last_refusal == b.last_refusal
    a.take_impedance('lh', 2.0, 0, 1.0)
    b.update_impedance(impedance(2.0, 'lh'))
    assert a.last_refusal[0] == 'unknown_leg' and a.last_refusal == b.last_refusal
    a.take_time(3.0, 'joint_states')
    _same_output(a.output, b.observe_time(3.0, 'joint_states'))
    with pytest.raises(FrogTerrainError, match='not finite'):
        a.take_time(math.inf)


def test_revision_changes_only_when_the_output_may_change():
    adaptation = GaitAdaptation(leg_config(legs=('rf',), impedance_stale_after_s=1.0))
    adaptation.update_impedance(impedance(1.0, 'rf', 1000.0))
    revision, first = adaptation.revision, adaptation.output
    for i in range(1, 50):  # provisional estimates within the staleness limit: quiet
        adaptation.take_impedance('rf', 1.0 + 0.01 * i, int(ImpedanceStatus.IDENTIFYING), 1.0)
    assert adaptation.revision == revision
    later = adaptation.output
    assert later.stamp_s == 1.49 and later.same_setpoints(first)
    assert later.leg_stiffness_n_per_m is not first.leg_stiffness_n_per_m
    # The ground estimate turns stale: evaluated, and the set-point falls back.
    adaptation.take_impedance('rf', 2.5, int(ImpedanceStatus.IDENTIFYING), 1.0)
    assert adaptation.revision == revision + 1
    assert 'ground stiffness stale' in adaptation.output.reason


def test_a_calibrated_confidence_other_than_the_score_is_used():
    # A calibrated classifier publishes the held-out accuracy at the vote share: 0.97 with the
    # label's score 1.0 (or 0.75 with 0.733) is consistent, not contradictory.
    obs = terrain(1.0, 'PS1', confidence=0.97, scores=[0.0, 1.0, 0.0, 0.0, 0.0])
    assert check_terrain(obs, GaitConfig()) == ('', '')
