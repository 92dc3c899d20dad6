import argparse

from hade_impedance import reproduce


def test_quick_reproduction(tmp_path):
    parser = argparse.ArgumentParser()
    reproduce.add_arguments(parser)
    args = parser.parse_args(['--quick', '--out', str(tmp_path / 'r'), '--jobs', '1'])
    assert args.out == str(tmp_path / 'r')
    assert reproduce.run(args) == 0
    report = (tmp_path / 'r' / 'report.md').read_text()
    for heading in ('Table 1', 'Table 2', 'Table 3', 'Table 4', 'Figs. 5-6', 'Figs. 7-8',
                    'Fig. 12', 'Fig. 13', 'Where and why'):
        assert heading in report
    for png in ('fig05_06_mse_vs_ts.png', 'fig07_08_mse_vs_lambda.png',
                'fig10_11_distributions.png', 'fig12_13_traces.png'):
        assert (tmp_path / 'r' / png).stat().st_size > 1000
    default = parser.parse_args([])
    assert default.out == 'out/reproduce_hade' and not default.quick
