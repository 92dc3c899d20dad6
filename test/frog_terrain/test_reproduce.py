"""The reproduction command runs end to end (--quick) and writes its report, plots and figures."""

import json

from legged_terrain.cli.main import main


def test_reproduce_frog_quick(tmp_path, capsys):
    out = tmp_path / 'rep'
    assert main(['reproduce', 'frog', '--quick', '--out', str(out), '--format', 'json',
                 '--write-model', str(tmp_path / 'm.npz')]) == 0
    captured = capsys.readouterr()
    assert '[4/4]' in captured.err  # progress on stderr, the figures alone on stdout
    printed = json.loads(captured.out)
    report = (out / 'report.md').read_text()
    assert 'Tab. 2' in report and 'Tab. 3' in report and '93.17' in report
    for name in ('tab2_accuracy_by_k.png', 'tab3_confusion.png', 'features.csv',
                 'results.json'):
        assert (out / name).is_file()
    results = json.loads((out / 'results.json').read_text())
    assert printed == results
    for variant in ('force', 'single_leg', 'whole_body'):
        for kind in ('cv', 'tt', 'tt_self'):
            acc = results[variant][kind]['accuracy_by_k']
            assert set(acc) == {str(k) for k in range(2, 11)}
            assert all(0.0 <= v <= 1.0 for v in acc.values())
        # Train = test with the query among its neighbours, k = 2: its own copy outvotes all.
        assert results[variant]['tt_self']['accuracy_by_k']['2'] == 1.0
        assert results[variant]['tt']['accuracy_by_k']['2'] < 1.0 or variant == 'whole_body'
    assert results['counts']['PS4'] < results['counts']['ESBR']
    assert (tmp_path / 'm.npz').is_file()


def test_single_leg_variant_takes_the_leg_that_moved():
    import numpy as np

    from frog_terrain.features import feature_names
    from frog_terrain.reproduce import variant_table
    names = feature_names(('rf', 'lf', 'rh', 'lh'), ('hip', 'knee'))
    x = np.array([[float(n.split('_')[1] == leg) for n in names] for leg in ('lh', 'rf')])
    got_names, got = variant_table(names, x, ('lh', 'rf'), 'single_leg')
    assert all('_moving_' in n for n in got_names) and len(got_names) == 5 + 12 + 8
    assert (got == 1.0).all()  # each row's columns are its own moving leg's


def test_train_equals_test_excluding_the_query_is_leave_one_out():
    import numpy as np

    from frog_terrain.evaluation import train_equals_test
    # Two tight pairs of class a, each next to a lone b: with its own copy a b row is right at
    # k = 1..2; left out, its nearest is an a.
    x = np.array([[0.0], [0.1], [0.3], [5.0], [5.1], [5.3]])
    y = ['a', 'a', 'b', 'a', 'a', 'b']
    self_in = train_equals_test(['f_x'], x, y, ks=(2,), include_self=True)
    left_out = train_equals_test(['f_x'], x, y, ks=(2,), include_self=False)
    assert self_in.mean_recall[0] == 1.0
    assert left_out.recall_matrix(2)[1, 1] == 0.0 and left_out.recall_matrix(2)[0, 0] == 1.0
