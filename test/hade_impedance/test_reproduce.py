import argparse
import json
import math

import pytest

from hade_impedance import reproduce
from hade_impedance import reproduce_text as text
from legged_terrain.cli.main import main as cli_main


def made_up(k_rigid: float, std_rigid: float, table1: dict, lam_box: float, b_sand: float,
            conv_rigid: float) -> dict:
    """Return a results set of :func:`reproduce.collect`'s shape, with made-up numbers."""
    def ground(k, std, b, truth, conv, early=0):
        return {'n': 20, 'k_mean': k, 'k_std': std, 'b_mean': b, 'b_std': b / 4,
                'k_truth': truth, 'k_error_pct': abs(k - truth) / truth * 100
                if math.isfinite(truth) else math.nan,
                'k_mean_offset_pct': (k - truth) / truth * 100, 'k_world': k * 1.02,
                'k_world_std': 10.0, 'b_world': 100.0, 'k_error_world_pct': 2.0,
                'convergence_s': conv / 2, 'convergence_max_s': conv,
                'convergence_1pct_s': conv, 'convergence_1pct_max_s': conv * 2,
                'ks': [k - std, k, k + std], 'bs': [b, b, b],
                'early_count': early, 'early_max_s': 0.04 if early else 0.0}
    lambdas = [0.95, 0.98, 0.996, 1.0]
    box_curve = [2.0 if lam != lam_box else 1.0 for lam in lambdas]
    return {
        'world': 'realistic', 'seed': 0, 'experiments': 10, 'repetitions': 10, 'quick': False,
        'grounds': {'rigid': ground(k_rigid, std_rigid, 3.0, 3113.0, conv_rigid,
                                    0 if conv_rigid < 0.2 else 3),
                    'box': ground(2700.0, 60.0, 3.0, 2639.0, 0.1),
                    'sand': ground(1200.0, 250.0, b_sand, math.nan, 0.5),
                    'rocks': ground(2400.0, 700.0, b_sand, math.nan, 0.4)},
        'table1': {f: {'box': v, 'sand': v, 'mean': v} for f, v in table1.items()},
        'sweeps': {'rate': {'x': [2000.0, 200.0, 50.0], 'box': [3.0, 1.0, 2.0],
                            'sand': [1.0, 1.1, 3.0]},
                   'lambda': {'x': lambdas, 'box': box_curve, 'sand': [2.0, 2.0, 1.0, 3.0]}},
        'lambda_minimum': {'box': lam_box, 'sand': 0.996},
        'rate_minimum': {'box': 200.0, 'sand': 2000.0},
        'contact_lambda': {'0.95': {'spread_pct': 3.0, 'error_pct': 2.0},
                           '0.996': {'spread_pct': 1.0, 'error_pct': 2.05}},
        'traces': {g: {'convergence_1pct_s': 0.1} for g in ('rigid', 'sand')},
        'rls_vs_batch_pct': 1e-7}


PAPER_ORDER = {'displacement': 0.1, 'velocity': 0.2, 'force': 0.3}
OTHER_ORDER = {'displacement': 0.2, 'velocity': 0.3, 'force': 0.1}


def test_sentences_follow_the_numbers():
    a = reproduce.findings(made_up(3100.0, 150.0, PAPER_ORDER, 0.98, 110.0, 0.1))
    b = reproduce.findings(made_up(3300.0, 20.0, OTHER_ORDER, 0.95, 10.0, 0.3))
    assert a != b
    assert 'the ranking matches the paper' in a[0]
    assert 'differs from the paper, with a different lowest form' in b[0]
    assert 'box at 0.980' in a[2] and 'box at 0.950' in b[2]
    rigid_a = next(s for s in a if s.startswith('rigid: k ='))
    rigid_b = next(s for s in b if s.startswith('rigid: k ='))
    assert '0.42 % from the paper' in rigid_a and 'within a factor of 2' in rigid_a
    assert '6.01 % from the paper' in rigid_b and 'outside a factor of 2' in rigid_b
    assert 'faster than' in next(s for s in a if s.startswith('rigid: k enters'))
    assert 'slower than' in next(s for s in b if s.startswith('rigid: k enters'))
    assert any(s.startswith('Touchdown dating: every one of the 80 contacts') for s in a)
    assert any('3 of 80 contacts (rigid 3 of 20' in s for s in b)
    assert a[-1].startswith('9 of 9 targets are met')
    assert b[-1].startswith('4 of 9') and 'rigid: k error' in b[-1]


def test_lambda_default_reason_is_measured():
    curves = {'box': [1.0, 2.0], 'sand': [1.0, 2.0]}
    keep = text.lambda_sweep_text([0.95, 0.996], curves, {
        '0.95': {'spread_pct': 3.0, 'error_pct': 2.0},
        '0.996': {'spread_pct': 1.0, 'error_pct': 2.05}})
    move = text.lambda_sweep_text([0.95, 0.996], curves, {
        '0.95': {'spread_pct': 0.5, 'error_pct': 1.0},
        '0.996': {'spread_pct': 1.0, 'error_pct': 2.05}})
    assert 'kept for that measured reason' in keep
    assert "only because it is the paper's choice" in move


def test_scaled_bell_has_the_histogram_count():
    values = [1.0, 2.0, 2.0, 3.0, 3.0, 3.0, 4.0, 4.0, 5.0]
    x, bell, centres, counts = reproduce.scaled_bell(values, bins=5)
    assert counts.sum() == len(values)
    # eq. (20): over the bin centres the bell sums to the histogram's count.
    import numpy as np
    assert np.interp(centres, x, bell).sum() == pytest.approx(len(values), rel=0.01)
    assert len(reproduce.scaled_bell([1.0])[0]) == 0


def test_json_object_has_the_issue_keys():
    out = reproduce.to_json(made_up(3100.0, 150.0, PAPER_ORDER, 0.98, 110.0, 0.1))
    json.dumps(out, allow_nan=False)
    for g in ('rigid', 'box', 'sand', 'rocks'):
        assert {'k_mean', 'k_std', 'b_mean', 'b_std', 'k_truth',
                'convergence_s'} <= set(out['grounds'][g])
    assert out['grounds']['sand']['k_truth'] is None
    assert set(out['table1']) == {'displacement', 'force', 'velocity'}
    assert out['lambda_minimum'] == {'box': 0.98, 'sand': 0.996}
    assert set(out['rate_minimum']) == {'box', 'sand'}


def test_report_renders_made_up_results(tmp_path):
    import numpy as np
    results = made_up(3100.0, 150.0, PAPER_ORDER, 0.98, 110.0, 0.1)
    grid = np.arange(0.0, 0.5, 0.005)
    for g in ('rigid', 'sand'):
        results['traces'][g].update({'t': grid, 'inv_k': 1 / 3000.0 + 0 * grid,
                                     'b_over_k': 0.001 + 0 * grid})
    lines = reproduce.render(results, tmp_path, 'legged-terrain reproduce hade')
    report = '\n'.join(lines)
    for heading in ('Findings', 'Targets', 'Table 1', 'Table 2', 'Table 3', 'Table 4',
                    'Figs. 5-6', 'Figs. 7-8', 'Fig. 12', 'Fig. 13', 'eq. (20)',
                    'realistic world', 'The simulated world'):
        assert heading in report
    assert '3,100.0' in report and 'the ranking matches the paper' in report
    # Every table's header, separator and rows have the same number of columns.
    for i, line in enumerate(lines):
        if line.startswith('| ---'):
            width = lines[i - 1].count('|')
            assert line.count('|') == width, lines[i - 1]
            for row in lines[i + 1:]:
                if not row.startswith('|'):
                    break
                assert row.count('|') == width, row
    for png in ('fig05_06_mse_vs_ts.png', 'fig07_08_mse_vs_lambda.png',
                'fig10_11_distributions.png', 'fig12_13_traces.png'):
        assert (tmp_path / png).stat().st_size > 1000
    parser = argparse.ArgumentParser()
    reproduce.add_arguments(parser)
    default = parser.parse_args([])
    assert default.out == 'out/reproduce_hade' and not default.quick
    assert default.world == 'realistic' and default.format == 'markdown'


def test_cli_prints_one_json_object(capsys):
    assert cli_main(['reproduce', 'hade', '--quick', '--format', 'json', '--jobs', '1']) == 0
    data = json.loads(capsys.readouterr().out)
    assert data['world'] == 'realistic'
    rigid = data['grounds']['rigid']
    assert rigid['k_truth'] == 3113.0 and rigid['n'] == 2
    # The realistic leg is within its springs' tolerances of the ankle spring.
    assert 0.85 < rigid['k_mean'] / 3113.0 < 1.1 and 0.85 < rigid['k_world'] / 3113.0 < 1.15
    assert data['grounds']['sand']['k_mean'] < rigid['k_mean']
    assert {'table1', 'lambda_minimum', 'rate_minimum', 'targets'} <= set(data)


def test_json_names_the_estimator_and_both_truths():
    results = made_up(3100.0, 150.0, PAPER_ORDER, 0.98, 110.0, 0.1)
    results['estimator'] = 'offset'
    out = reproduce.to_json(results)
    assert out['estimator'] == 'offset'
    assert out['grounds']['rigid']['k_mean_offset_pct'] == pytest.approx(-13.0 / 31.13)
    assert out['grounds']['rigid']['k_world'] == pytest.approx(3100.0 * 1.02)
    parser = argparse.ArgumentParser()
    reproduce.add_arguments(parser)
    assert parser.parse_args([]).estimator == 'paper'
    with pytest.raises(SystemExit):
        parser.parse_args(['--estimator', 'coulomb'])
