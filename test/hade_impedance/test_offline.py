import argparse
import io
import json
import math

import numpy as np
import pytest

from hade_impedance import offline
from hade_impedance.contact import ContactConfig
from hade_impedance.errors import InputFormatError
from hade_impedance.identification import IdentificationConfig
from legged_terrain.cli import identify as cli


def _write_csv(path, t, f, d, v=None, extra_rows=()):
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('t,force,delta' + (',delta_dot' if v is not None else '') + ',note\n')
        for i in range(len(t)):
            row = [f'{t[i]:.6f}', f'{f[i]:.6f}', f'{d[i]:.8f}']
            if v is not None:
                row.append(f'{v[i]:.8f}')
            stream.write(','.join(row) + ',x\n')
            if i == 10:
                for extra in extra_rows:
                    stream.write(extra + '\n')


def _run_cli(argv, capsys):
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers())
    args = parser.parse_args(argv)
    status = args.func(args)
    out = capsys.readouterr()
    return status, out.out, out.err


@pytest.mark.parametrize('fmt', ['csv', 'json'])
def test_identify_command_on_known_spring_damper(tmp_path, recording, capsys, fmt):
    t, f, d, _ = recording(k=4200.0, b=35.0, fs=1000.0, steps=4, noise_n=0.2)
    path = tmp_path / 'contact.csv'
    _write_csv(path, t, f, d)
    status, out, err = _run_cli(['identify', str(path), '--format', fmt], capsys)
    assert status == 0
    if fmt == 'json':
        records = json.loads(out)
    else:
        lines = out.strip().splitlines()
        header = lines[0].split(',')
        records = [dict(zip(header, line.split(','), strict=False)) for line in lines[1:]]
    assert len(records) == 4
    for r in records:
        for key in ('step', 't_start', 't_end', 'stiffness', 'damping', 'converged',
                    'convergence_time'):
            assert key in r
        assert float(r['stiffness']) == pytest.approx(4200.0, rel=0.02)
        assert float(r['damping']) == pytest.approx(35.0, rel=0.1)
        assert str(r['converged']) in ('True', 'true')
        assert float(r['convergence_time']) < 0.1
    assert '4 final' in err


def test_a_rate_above_the_datas_says_the_data_rate_was_used(tmp_path, recording, capsys):
    t, f, d, _ = recording(k=4200.0, b=35.0, fs=100.0, steps=2)
    path = tmp_path / 'contact.csv'
    _write_csv(path, t, f, d)
    status, _, err = _run_cli(['identify', str(path), '--rate', '200'], capsys)
    assert status == 0 and "above the data's 100 Hz" in err
    status, _, err = _run_cli(['identify', str(path), '--rate', '50'], capsys)
    assert status == 0 and 'above' not in err


def test_identify_options_and_delta_dot(tmp_path, recording, capsys):
    t, f, d, v = recording(k=2000.0, b=10.0, fs=2000.0)
    path = tmp_path / 'c.csv'
    _write_csv(path, t, f, d, v)
    out_path = tmp_path / 'out.json'
    status, _, _ = _run_cli(['identify', str(path), '--rate', '100', '--forgetting-factor',
                             '0.99', '--format', 'json', '-o', str(out_path)], capsys)
    assert status == 0
    records = json.loads(out_path.read_text())
    assert [r['step'] for r in records] == [1, 2, 3]
    assert all(r['stiffness'] == pytest.approx(2000.0, rel=0.01) for r in records)


def test_missing_column_is_a_clear_error(tmp_path, capsys):
    path = tmp_path / 'bad.csv'
    path.write_text('t,force\n0,1\n')
    status, out, err = _run_cli(['identify', str(path)], capsys)
    assert status == 2 and out == ''
    assert 'missing column(s) delta' in err


def test_a_column_named_twice_is_refused_not_picked(tmp_path, capsys):
    """Issue 19: 't,force,delta,Delta' used the first delta without a word."""
    path = tmp_path / 'twice.csv'
    path.write_text('t,force,delta, Delta\n0,1,0.001,0.002\n')
    status, out, err = _run_cli(['identify', str(path)], capsys)
    assert status == 2 and out == ''
    assert 'column(s) delta appear more than once in the header' in err


@pytest.mark.parametrize('content,message', [
    ('', 'empty file'), ('t,force,delta\n', 'no numeric data rows (only the header)'),
    ('t,force,delta\na,b,c\n', "no numeric data rows: 1 row holds a value that is not a "
                                "number: line 2, column t: 'a'")])
def test_empty_or_garbage_files(tmp_path, capsys, content, message):
    path = tmp_path / 'bad.csv'
    path.write_text(content)
    status, _, err = _run_cli(['identify', str(path)], capsys)
    assert status == 2 and message in err


@pytest.mark.parametrize('offset_s', [1.7e9, -100.0])
def test_rows_short_of_a_column_the_header_names_are_named_not_the_stamps(tmp_path, recording,
                                                                          capsys, offset_s):
    """Issue 19: rows of three fields under a header naming delta_dot too were 'no numeric
    data rows (2400 unparsable rows)', which read as if Unix-epoch or negative stamps were
    refused; the message names the missing column, and such stamps are identified."""
    t, f, d, _ = recording(fs=1000.0)
    t = t + offset_s
    lines = ''.join(f'{a:.6f},{b:.6f},{c:.8f}\n' for a, b, c in zip(t, f, d, strict=True))
    short = tmp_path / 'short.csv'
    short.write_text('t,force,delta,delta_dot\n' + lines, encoding='utf-8')
    status, out, err = _run_cli(['identify', str(short)], capsys)
    assert status == 2 and out == ''
    assert err == (f'legged-terrain identify: error: {short}: no numeric data rows: {len(t)} '
                   "rows have fewer fields than the header's 4 (t, force, delta, delta_dot): "
                   'line 2 has 3, no value for delta_dot\n')
    whole = tmp_path / 'whole.csv'
    whole.write_text('t,force,delta\n' + lines, encoding='utf-8')
    status, out, err = _run_cli(['identify', str(whole)], capsys)
    assert status == 0 and 'contacts (3 final)' in err
    assert float(out.splitlines()[1].split(',')[2]) > offset_s   # t_start, in the file's time


def test_garbage_rows_are_counted(tmp_path, recording, capsys):
    t, f, d, _ = recording(fs=1000.0)
    path = tmp_path / 'c.csv'
    _write_csv(path, t, f, d, extra_rows=['garbage', '1,2', 'nan,1,2', ',,', '0.1,abc,0'])
    status, out, err = _run_cli(['identify', str(path)], capsys)
    assert status == 0
    assert 'unparsable_row=3' in err        # 'garbage', '1,2' (too short), '0.1,abc,0'
    assert 'non_finite=1' in err            # the nan time
    assert len(out.strip().splitlines()) == 4


def test_missing_file_and_invalid_parameters(tmp_path, capsys):
    status, _, err = _run_cli(['identify', str(tmp_path / 'none.csv')], capsys)
    assert status == 2 and 'cannot read' in err
    path = tmp_path / 'c.csv'
    path.write_text('t,force,delta\n0,0,0\n')
    for bad in (['--rate', '0'], ['--forgetting-factor', '1.5'], ['--forgetting-factor', '0'],
                ['--threshold', '-1'], ['--convergence-band', '2']):
        status, _, err = _run_cli(['identify', str(path)] + bad, capsys)
        assert status == 2 and 'error' in err


def test_foot_never_leaves_the_ground(tmp_path, capsys):
    t = np.arange(4000) / 1000.0
    f = 80.0 + np.sin(t)
    path = tmp_path / 'c.csv'
    _write_csv(path, t, f, f / 5000.0)
    status, out, err = _run_cli(['identify', str(path)], capsys)
    assert status == 0
    assert out.strip().splitlines() == [','.join(offline.RECORD_FIELDS)]
    assert 'no contact detected' in err


def test_a_force_offset_in_the_air_loses_no_contact_silently(tmp_path, recording, capsys):
    # +3 N on every sample: the force at the start is above the 2 N threshold, so the leg is
    # taken as standing; it comes back, steady, to that force after the first contact: it was
    # in the air (started_in_air), and that contact (0.3-0.7 s) ended before the in-air offset
    # was known. It had no record and no reason; now it is counted and explained.
    t, f, d, _ = recording(k=3000.0, b=20.0, fs=1000.0, noise_n=0.2)
    path = tmp_path / 'offset.csv'
    _write_csv(path, t, f + 3.0, d)
    data = offline.read_contact_csv(path)
    result = offline.identify(data, IdentificationConfig(contact=ContactConfig(
        min_threshold_n=offline.auto_threshold_n(data.force))))
    assert result.not_identified == {'started_in_air': 1}
    assert [round(e.t_start, 1) for e in result.estimates] == [1.0, 1.7]
    status, out, err = _run_cli(['identify', str(path)], capsys)
    assert status == 0 and len(out.strip().splitlines()) == 3
    assert '2 contacts (2 final); not identified: started_in_air=1' in err
    assert 'first contact was not identified' in err and '--initial-phase swing' in err
    # Told that the leg starts in the air, every contact is identified.
    status, out, err = _run_cli(['identify', str(path), '--initial-phase', 'swing'], capsys)
    records = [line.split(',') for line in out.strip().splitlines()[1:]]
    assert status == 0 and [r[1] for r in records] == ['final'] * 3
    assert all(float(r[4]) == pytest.approx(3000.0, rel=0.01) for r in records)
    assert 'not identified' not in err


def test_read_from_stream_and_rejected_records_have_no_numbers():
    text = 't,force,delta\n' + '\n'.join(
        f'{i * 0.001},{50.0 if 200 <= i < 204 else 0.0},{0.01 if 200 <= i < 204 else 0.0}'
        for i in range(400))
    data = offline.read_contact_csv(io.StringIO(text))
    result = offline.identify(data, IdentificationConfig(contact=ContactConfig(
        initial_phase='auto')))
    assert len(result.estimates) == 1 and result.final == ()
    records = json.loads(offline.format_records(result.estimates, 'json'))
    assert records[0]['status'] == 'rejected' and records[0]['stiffness'] is None
    assert math.isnan(result.estimates[0].stiffness)
    with pytest.raises(InputFormatError):
        offline.format_records(result.estimates, 'xml')


def test_main_command_line_has_identify(tmp_path, recording, capsys):
    main_cli = pytest.importorskip('legged_terrain.cli.main')
    t, f, d, _ = recording(fs=1000.0)
    path = tmp_path / 'c.csv'
    _write_csv(path, t, f, d)
    assert main_cli.main(['identify', str(path), '--format', 'json']) == 0
    assert len(json.loads(capsys.readouterr().out)) == 3


def _hopping_mass(k, b, fs, mass=3.0, noise=0.2, seconds=2.5, seed=0):
    """A mass dropped from 5 cm onto a spring-damper ground every 0.8 s (physical contact)."""
    rng = np.random.default_rng(seed)
    h = 5e-5
    x, v, t = 0.05, 0.0, 0.0
    rows = []
    for i in range(int(seconds * fs)):
        while t < i / fs:
            d, dd = -x, -v
            force = max(k * d + b * dd, 0.0) if d > 0 else 0.0
            v += h * (force / mass - 9.81)
            x += h * v
            t += h
        d, dd = -x, -v
        force = max(k * d + b * dd, 0.0) if d > 0 else 0.0
        rows.append((i / fs, force + noise * rng.normal(), d))
        if i and i % int(0.8 * fs) == 0:
            x, v = 0.05, 0.0
    return np.array(rows)


@pytest.mark.parametrize('k,b,fs', [(3000.0, 60.0, 200.0), (10000.0, 100.0, 1000.0)])
def test_hopping_mass_with_impacts(tmp_path, capsys, k, b, fs):
    data = _hopping_mass(k, b, fs)
    path = tmp_path / 'hop.csv'
    _write_csv(path, data[:, 0], data[:, 1], data[:, 2])
    status, out, _ = _run_cli(['identify', str(path), '--format', 'json'], capsys)
    assert status == 0
    finals = [r for r in json.loads(out) if r['status'] == 'final']
    assert len(finals) >= 2
    for r in finals:
        assert r['stiffness'] == pytest.approx(k, rel=0.02)
        assert r['damping'] == pytest.approx(b, rel=0.05)


def test_light_robot_gets_an_adaptive_threshold(tmp_path, capsys, recording):
    # Peak force about 1.5 N: a fixed 2 N threshold would see no contact.
    t, f, d, _ = recording(k=50.0, b=0.5, fs=1000.0, amplitude_m=0.03, noise_n=0.002)
    assert offline.auto_threshold_n(f) < 0.05
    path = tmp_path / 'light.csv'
    _write_csv(path, t, f, d)
    status, out, _ = _run_cli(['identify', str(path), '--format', 'json'], capsys)
    records = json.loads(out)
    assert status == 0 and len(records) == 3
    assert all(r['stiffness'] == pytest.approx(50.0, rel=0.02) for r in records)
