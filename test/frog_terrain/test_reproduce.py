"""The reproduction command runs end to end (--quick) and writes its report, plots and figures."""

import json

from legged_terrain.cli.main import main


def test_reproduce_frog_quick(tmp_path, capsys):
    out = tmp_path / 'rep'
    assert main(['reproduce', 'frog', '--quick', '--out', str(out),
                 '--write-model', str(tmp_path / 'm.npz')]) == 0
    report = (out / 'report.md').read_text()
    assert 'Tab. 2' in report and 'Tab. 3' in report and '93.17' in report
    for name in ('tab2_accuracy_by_k.png', 'tab3_confusion.png', 'features.csv',
                 'results.json'):
        assert (out / name).is_file()
    results = json.loads((out / 'results.json').read_text())
    for variant in ('force', 'single_leg', 'whole_body'):
        for kind in ('cv', 'tt'):
            acc = results[variant][kind]['accuracy_by_k']
            assert set(acc) == {str(k) for k in range(2, 11)}
            assert all(0.0 <= v <= 1.0 for v in acc.values())
        # Train = test at k = 2: each row's own copy outvotes everything.
        assert results[variant]['tt']['accuracy_by_k']['2'] == 1.0
    assert (tmp_path / 'm.npz').is_file()
    assert '[4/4]' in capsys.readouterr().out
