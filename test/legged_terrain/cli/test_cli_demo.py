"""`legged-terrain demo` runs the graph's nodes on the simulators and scores them."""

import pytest

from legged_terrain.cli.main import main

pytestmark = pytest.mark.ros


def test_demo_identifies_the_box_and_classifies_ps4(capsys):
    assert main(['demo', '--grounds', 'box', '--substrates', 'PS4',
                 '--frog-duration-s', '4']) == 0
    out = capsys.readouterr().out
    box = next(line for line in out.splitlines() if line.strip().startswith('box '))
    fields = box.split()
    assert int(fields[1]) == 2                                  # two contacts identified
    # The realistic world (default): k mean near the paper's truth (tolerances, lever arm, the
    # step's contact point and the foot move it by a few %; the paper's own box estimate, 2801.5
    # N/m, is 6.2 % above it), both references printed. The world's small-signal stiffness is
    # measured under the same two contacts on the true force, which the leg's reading (through
    # the nominal arm) misses by the step's contact point: some %.
    assert 'realistic world' in out
    assert float(fields[2]) == pytest.approx(2639.0, rel=0.10)
    assert float(fields[4]) == 2639.0
    assert float(fields[6]) == pytest.approx(float(fields[2]), rel=0.2)
    assert 'PS4' in out and 'steps right' in out
    # Every scored estimate is a classified step of a leg: the classifier's initial 'unknown',
    # published before any step, is not scored as a miss.
    scored = [line for line in out.splitlines() if line.startswith('  [frog] PS4')]
    assert scored and not any(' () ' in line for line in scored)
    assert 'gait (adapted, PS4)' in out
    # FROG-I's contacts get the impedance estimator: PS4's row of the impedance table has FINAL
    # estimates, a stiffness median below the series toe spring and ground (5454 N/m).
    assert 'FROG-I: impedance identified per contact' in out
    row = next(line.split() for line in out.splitlines()
               if line.strip().startswith('PS4 ') and 'steps right' not in line)
    contacts, finals = int(row[1]), int(row[2])
    assert contacts >= finals >= 1
    assert 0.0 < float(row[5]) < float(row[7]) == 5454.0
    # HADE's description drives no gait profile: only its leg stiffness set-point is printed.
    assert 'nan' not in out and '[hade] gait (' in out


def test_demo_refuses_bad_options(capsys):
    assert main(['demo', '--hade-experiments', '0']) == 2
    assert '--hade-experiments' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['demo', '--grounds', 'ice'])


@pytest.mark.parametrize('robot, flag, value', [('hade', '--substrates', 'PS1'),
                                               ('frog', '--grounds', 'box')])
def test_demo_refuses_the_other_robots_option(capsys, robot, flag, value):
    # Before, 'demo --robot hade --substrates PS1' ran the HADE demo and ignored it unsaid.
    assert main(['demo', '--robot', robot, flag, value]) == 2
    err = capsys.readouterr().err
    assert flag in err and err.count('\n') == 1


def test_demo_frog_json_scores_fresh_walks_and_every_change(capsys):
    import json
    assert main(['demo', '--robot', 'frog', '--substrates', 'PS1', 'PS4',
                 '--frog-duration-s', '3', '--format', 'json']) == 0
    figures = json.loads(capsys.readouterr().out)
    assert set(figures) == {'per_substrate', 'mean_accuracy', 'switch_windows'}
    assert set(figures['per_substrate']) == {'PS1', 'PS4'}
    assert all(0.0 <= v <= 1.0 for v in figures['per_substrate'].values())
    assert set(figures['switch_windows']) == {'PS1->PS4', 'PS4->PS1'}
    assert main(['demo', '--robot', 'both', '--format', 'json']) == 2
