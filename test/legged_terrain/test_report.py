"""legged-terrain report: numbers of summary.md and the PNGs, from hand-made derived bags."""

import argparse
import math
from pathlib import Path

import numpy as np
import pytest

from legged_terrain import report
from legged_terrain.bag import bagio
from legged_terrain.cli import report as cli_report

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'
MSG = 'legged_terrain_msgs/msg/'
S = 1_000_000_000
LOG_OFFSET_NS = 5 * S
"""Log time of the derived messages runs late: the report must use the header stamps."""

# Two grounds: rigid from 1 s, box from 20 s (theoretical damping unknown on the box).
GROUNDS = [(1 * S, 'rigid', 3000.0, 2.0), (20 * S, 'box', 2500.0, math.nan)]
# (leg, step, touchdown s, final stamp s, k, b). The fourth rigid step touches down before the
# change of ground and ends after it: it belongs to rigid.
STEPS = [
    ('rf', 1, 2.0, 2.5, 2900.0, 1.5), ('lf', 1, 6.0, 6.5, 3100.0, 2.0),
    ('rf', 2, 10.0, 10.5, 3200.0, 2.5), ('lf', 2, 19.8, 20.3, 3400.0, 2.0),
    ('rf', 3, 22.0, 22.5, 2400.0, 40.0), ('lf', 3, 26.0, 26.5, 2600.0, 50.0),
    ('rf', 4, 30.0, 30.5, 2700.0, 60.0),
]
# (stamp s, label): before ground truth (left out), rigid: 3 right, 1 box; box: 2 right, 1
# unknown. The estimate at 19.9 s is logged after the change of ground but is stamped before.
ESTIMATES = [(0.5, 'box'), (3.0, 'rigid'), (7.0, 'rigid'), (11.0, 'box'), (19.9, 'rigid'),
             (23.0, 'box'), (27.0, 'unknown'), (31.0, 'box')]
# (stamp s, mode, substrate, touchdown deg, hip deg, knee deg)
GAIT = [(0.5, 1, 'unknown', 20.0, 15.0, 28.0), (3.0, 0, 'rigid', 18.0, 14.0, 26.0),
        (23.0, 0, 'box', 12.0, 10.0, 18.0)]


def _time(types, ns):
    return types['builtin_interfaces/msg/Time'](sec=int(ns // S), nanosec=int(ns % S))


def _header(types, ns, frame=''):
    return types['std_msgs/msg/Header'](stamp=_time(types, ns), frame_id=frame)


def _impedance(types, leg, step, status, stamp_ns, touchdown_ns, k, b, reason=''):
    return types[MSG + 'ImpedanceEstimate'](
        header=_header(types, stamp_ns, f'{leg}_foot'), leg=leg, step_index=step,
        status=status, reason=reason, stiffness_n_per_m=k, damping_n_s_per_m=b,
        stiffness_std_n_per_m=10.0, damping_std_n_s_per_m=0.1, normalized_error=0.01,
        converged=status == 1, convergence_time_s=0.15, sample_count=40,
        touchdown_stamp=_time(types, touchdown_ns),
        contact_duration_s=(stamp_ns - touchdown_ns) / S, model_form='displacement')


def _contact(types, leg, step, phase, stamp_ns, touchdown_ns):
    return types[MSG + 'ContactState'](
        header=_header(types, stamp_ns, f'{leg}_foot'), leg=leg, phase=phase, step_index=step,
        touchdown_stamp=_time(types, touchdown_ns), force_n=20.0, threshold_n=5.0)


def _ground(types, stamp_ns, label, k, b):
    nan = math.nan
    return types[MSG + 'TerrainGroundTruth'](
        header=_header(types, stamp_ns), label=label, stiffness_n_per_m=k, damping_n_s_per_m=b,
        compliance_m_per_n=nan, hunt_crossley_damping=nan, mu_kinetic=nan, mu_viscous=nan,
        mu_static=nan)


def _estimate(types, stamp_ns, label, status=None):
    known = label != 'unknown'
    status = (0 if known else 1) if status is None else status
    return types[MSG + 'TerrainEstimate'](
        header=_header(types, stamp_ns), label=label, status=status,
        confidence=0.8 if known else 0.0, class_names=['rigid', 'box'],
        class_scores=np.array([0.8, 0.2] if label == 'rigid' else [0.2, 0.8]),
        leg='rf', step_index=1, stiffness_n_per_m=3000.0, damping_n_s_per_m=2.0, model_id='m')


def _gait(types, stamp_ns, mode, substrate, touchdown_deg, hip_deg, knee_deg):
    rad = math.pi / 180.0
    return types[MSG + 'GaitParameters'](
        header=_header(types, stamp_ns), mode=mode,
        reason='terrain estimate missing' if mode == 1 else '', substrate=substrate,
        softness_index=0.2, touchdown_angle_rad=touchdown_deg * rad,
        hip_initial_angle_rad=hip_deg * rad, knee_initial_angle_rad=knee_deg * rad,
        lift_rate_m_per_s=0.05, drop_rate_m_per_s=0.04, lift_height_m=0.03,
        target_total_stiffness_n_per_m=1500.0, legs=['rf', 'lf'],
        leg_stiffness_n_per_m=np.array([3000.0, 3100.0]),
        ground_stiffness_n_per_m=np.array([3000.0, math.nan]))


def _features(types, stamp_ns, leg, step):
    return types[MSG + 'StepFeatures'](
        header=_header(types, stamp_ns), leg=leg, step_index=step,
        window_start=_time(types, stamp_ns - S), window_end=_time(types, stamp_ns),
        names=['force_rf_mean', 'force_lf_mean'], values=np.array([1.0, 2.0]),
        force_sample_count=100, joint_sample_count=100)


def write_bag(path, storage='mcap', ground_truth=True, derived=True, source=True):
    """Write a bag of derived topics (and junk source topics that must never be decoded)."""
    store = bagio.make_typestore()
    types = store.types
    messages = []  # (log ns, topic, msgtype, object or raw bytes)

    def add(log_ns, topic, msgtype, obj):
        messages.append((log_ns, topic, msgtype, obj))

    if derived:
        impedance_topic = {'rf': '/rf/impedance', 'lf': 'lf/impedance'}  # with and without /
        for leg, step, touchdown_s, final_s, k, b in STEPS:
            touchdown, final = int(touchdown_s * S), int(final_s * S)
            topic = impedance_topic[leg]
            for i in range(3):  # provisional estimates during contact
                stamp = touchdown + (i + 1) * (final - touchdown) // 4
                add(stamp + LOG_OFFSET_NS, topic, MSG + 'ImpedanceEstimate',
                    _impedance(types, leg, step, 0, stamp, touchdown, k * (0.8 + 0.05 * i), b))
            add(final + LOG_OFFSET_NS, topic, MSG + 'ImpedanceEstimate',
                _impedance(types, leg, step, 1, final, touchdown, k, b))
            add(touchdown + LOG_OFFSET_NS, f'/{leg}/contact', MSG + 'ContactState',
                _contact(types, leg, step, 2, touchdown, touchdown))
            add(final + LOG_OFFSET_NS, f'/{leg}/contact', MSG + 'ContactState',
                _contact(types, leg, step, 1, final, touchdown))
            add(final + LOG_OFFSET_NS, '/step_features', MSG + 'StepFeatures',
                _features(types, final, leg, step))
        # A rejected contact: counted, not a point.
        add(34 * S, '/rf/impedance', MSG + 'ImpedanceEstimate',
            _impedance(types, 'rf', 5, 2, 33 * S, 32 * S, math.nan, math.nan,
                       reason='contact too short'))
        for stamp_s, label in ESTIMATES:
            add(int(stamp_s * S) + 2 * S, 'terrain/estimate', MSG + 'TerrainEstimate',
                _estimate(types, int(stamp_s * S), label))
        # The estimate of 23 s republished on turning STALE (same evidence): counted once.
        add(29 * S, 'terrain/estimate', MSG + 'TerrainEstimate',
            _estimate(types, 23 * S, 'box', status=3))
        for stamp_s, *rest in GAIT:
            add(int(stamp_s * S) + S, '/gait/parameters', MSG + 'GaitParameters',
                _gait(types, int(stamp_s * S), *rest))
    if ground_truth:
        for stamp, label, k, b in GROUNDS:
            add(stamp, '/ground_truth/terrain', MSG + 'TerrainGroundTruth',
                _ground(types, stamp, label, k, b))
    if source:
        for i in range(5):  # not valid CDR: decoding them would count decode errors
            add(i * S + 1, '/joint_states', 'sensor_msgs/msg/JointState', b'\x00\x01junk')
            add(i * S + 2, '/rf/foot_wrench', 'geometry_msgs/msg/WrenchStamped', b'\x00\x01no')
    latched = [bagio.make_qos(reliable=True, transient_local=True, depth=1)]
    with bagio.BagWriter(path, storage=storage, typestore=store) as writer:
        for _, topic, msgtype, _ in messages:
            if not writer.has_topic(topic):
                writer.add_topic(topic, msgtype, latched if bagio.is_latched(topic) else
                                 [bagio.make_qos(depth=10)])
        for log_ns, topic, msgtype, obj in sorted(messages, key=lambda m: m[0]):
            data = obj if isinstance(obj, bytes) else bytes(store.serialize_cdr(obj, msgtype))
            writer.write(topic, log_ns, data)
    return path


def _is_png(path: Path) -> bool:
    return path.is_file() and path.stat().st_size > 1000 and \
        path.read_bytes()[:8] == PNG_MAGIC


def _section(text: str, title: str) -> str:
    start = text.index(title)
    end = text.find('\n## ', start + len(title))
    return text[start:end if end >= 0 else len(text)]


def test_report_numbers_and_plots(tmp_path):
    bag = write_bag(tmp_path / 'out_bag')
    summary_path = report.write_report(bag, tmp_path / 'report')
    assert summary_path == tmp_path / 'report' / 'summary.md'
    text = summary_path.read_text(encoding='utf-8')

    for name in report.PLOT_FILES:
        assert _is_png(tmp_path / 'report' / name), name
        assert f']({name})' in text

    # rigid: k = 2900, 3100, 3200, 3400 against 3000; box: 2400, 2600, 2700 against 2500.
    stiffness = _section(text, '### Stiffness k')
    assert '| rigid | 4 | 3150.0 | 208.2 | 3000.0 | 5.00 | 6.67 |' in stiffness
    assert '| box | 3 | 2566.7 | 152.8 | 2500.0 | 2.67 | 5.33 |' in stiffness
    damping = _section(text, '### Damping b')
    assert '| rigid | 4 | 2.000 | 0.408 | 2.000 | 0.00 | 12.50 |' in damping
    assert '| box | 3 | 50.000 | 10.000 | n/a | n/a | n/a |' in damping
    assert 'no ground truth' not in stiffness

    confusion = _section(text, '## Classifier: confusion matrix')
    assert '| true \\ estimated | rigid | box | unknown | total |' in confusion
    assert '| rigid | 3 | 1 | 0 | 4 |' in confusion
    assert '| box | 0 | 2 | 1 | 3 |' in confusion
    assert '| rigid | 75.0 | 25.0 | 0.0 |' in confusion
    assert '| box | 0.0 | 66.7 | 33.3 |' in confusion
    assert '| rigid | 4 | 3 | 75.0 |' in confusion
    assert '| box | 3 | 2 | 66.7 |' in confusion
    assert 'Mean recall: 70.8 %' in confusion
    assert '1 estimate(s) stamped before the first ground-truth' in confusion
    assert '1 republication(s) of an already counted estimate' in confusion

    steps = _section(text, '## Stiffness and damping per step')
    assert '| rf | 4 | 4 | 1 | 12 | 4 |' in steps  # contacts, FINAL, not FINAL, IDENTIFYING
    assert '| lf | 3 | 3 | 0 | 9 | 3 |' in steps
    assert 'contact too short (1)' in steps
    assert 'background shading' in steps and 'dashed lines' in steps and 'grey traces' in steps

    gait = _section(text, '## Gait parameters')
    assert '3 messages; 1 in SAFE_DEFAULT mode' in gait
    assert '| box | 1 | 12.0 | 10.0 | 18.0 | 0.050 | 0.040 | 30.0 | 3050.0 |' in gait

    # Source topics are listed but never decoded.
    assert 'could not be decoded' not in text
    assert '| `/joint_states` | `sensor_msgs/msg/JointState` | 5 | no |' in text


def test_numbers_from_the_api(tmp_path):
    data = report.read_report_data(write_bag(tmp_path / 'bag'))
    assert data.legs == ['lf', 'rf']
    stats = {s.ground: s for s in report.ground_statistics(data.steps)}
    assert stats['rigid'].stiffness_mean == pytest.approx(3150.0)
    assert stats['rigid'].stiffness_error_of_mean_pct == pytest.approx(5.0)
    assert stats['box'].stiffness_mean_abs_error_pct == pytest.approx(100 * 400 / 3 / 2500)
    confusion = report.confusion_matrix(data.estimates, ['rigid', 'box'])
    assert confusion.truth == ('rigid', 'box')
    assert confusion.predicted == ('rigid', 'box', 'unknown')
    assert confusion.counts.tolist() == [[3, 1, 0], [0, 2, 1]]
    assert confusion.recall.tolist() == pytest.approx([0.75, 2 / 3])
    assert confusion.mean_recall == pytest.approx((0.75 + 2 / 3) / 2)
    assert confusion.unlabelled == 1


def test_every_storage_reads_alike(tmp_path):
    bag = write_bag(tmp_path / 'bag')
    expected = report.read_report_data(bag)
    bare = next(bag.glob('*.mcap'))  # a bare storage file reads as well
    for other in (write_bag(tmp_path / 'sqlite', storage='sqlite3'), bare):
        data = report.read_report_data(other)
        for name in ('legs', 'ground_truth', 'steps', 'estimates', 'gait', 'contacts', 'rejected',
                     'identifying_counts', 'features', 'estimate_repeats'):
            assert repr(getattr(data, name)) == repr(getattr(expected, name)), name  # NaN


def test_ground_truth_applies_from_its_stamp():
    timeline = report.GroundTruthTimeline([
        report.GroundSegment(20, 'box', 1.0, 1.0), report.GroundSegment(10, 'rigid', 2.0, 2.0)])
    assert timeline.label_at(9) == report.NO_GROUND
    assert timeline.label_at(10) == 'rigid'
    assert timeline.label_at(19) == 'rigid'
    assert timeline.label_at(20) == 'box'


def test_scaled_gaussian_bell_matches_the_histogram():
    values = np.random.default_rng(1).normal(1000.0, 50.0, 200)
    edges = np.linspace(800.0, 1200.0, 21)
    centres = 0.5 * (edges[1:] + edges[:-1])
    bell = report.scaled_gaussian_bell(values, edges, centres)
    assert bell.sum() == pytest.approx(np.histogram(values, edges)[0].sum())
    assert centres[np.argmax(bell)] == pytest.approx(1000.0, abs=20.0)
    assert not report.scaled_gaussian_bell([5.0], edges, centres).any()


def test_bag_without_ground_truth(tmp_path):
    bag = write_bag(tmp_path / 'bag', ground_truth=False)
    out = tmp_path / 'report'
    out.mkdir()
    (out / report.CONFUSION_PNG).write_bytes(PNG_MAGIC + b'stale')  # from an older report
    text = report.write_report(bag, out).read_text(encoding='utf-8')
    assert not (out / report.CONFUSION_PNG).exists()
    for name in (report.OVER_TIME_PNG, report.DISTRIBUTIONS_PNG, report.GAIT_PNG):
        assert _is_png(out / name)
    confusion = _section(text, '## Classifier: confusion matrix')
    assert 'no `/ground_truth/terrain` topic' in confusion
    assert '| rigid | 3 | 3 | 0 | 0 | 0 |' in confusion  # label counts only, by status
    assert '| unknown | 1 | 0 | 1 | 0 | 0 |' in confusion
    assert '### Counts' not in confusion and 'recall' not in confusion.lower()
    stiffness = _section(text, '### Stiffness k')
    assert '| no ground truth | 7 | 2900.0 |' in stiffness
    # The captions name only what the plots draw: no shading, no theoretical lines.
    assert 'grey traces' in text
    assert 'background shading' not in text and 'dashed' not in text and 'dotted' not in text


def test_bag_with_only_source_topics(tmp_path):
    bag = write_bag(tmp_path / 'bag', ground_truth=False, derived=False)
    out = tmp_path / 'report'
    text = report.write_report(bag, out).read_text(encoding='utf-8')
    assert not any((out / name).exists() for name in report.PLOT_FILES)
    assert 'no `/<leg>/impedance` topic' in text
    assert 'no `/terrain/estimate` topic' in text
    assert 'no `/gait/parameters` topic' in text
    assert 'could not be decoded' not in text


def test_cli_writes_the_report(tmp_path, capsys):
    bag = write_bag(tmp_path / 'bag')
    parser = argparse.ArgumentParser()
    cli_report.register(parser.add_subparsers())
    args = parser.parse_args(['report', str(bag), '--out', str(tmp_path / 'r')])
    assert args.func(args) == 0
    assert 'summary.md' in capsys.readouterr().out
    text = (tmp_path / 'r' / 'summary.md').read_text(encoding='utf-8')
    assert 'Mean recall: 70.8 %' in text


def test_cli_says_when_the_bag_has_nothing_to_report(tmp_path, capsys):
    """Issue 19: a raw recording gave 'report written' alone, the summary only listing what
    is missing."""
    bag = write_bag(tmp_path / 'bag', ground_truth=False, derived=False)
    parser = argparse.ArgumentParser()
    cli_report.register(parser.add_subparsers())
    args = parser.parse_args(['report', str(bag), '--out', str(tmp_path / 'r')])
    assert args.func(args) == 0
    err = capsys.readouterr().err
    assert 'warning' in err and 'holds none of the derived topics' in err
    assert 'legged-terrain process' in err and len(err.strip().splitlines()) == 1
    args = parser.parse_args(['report', str(write_bag(tmp_path / 'derived')), '--out',
                              str(tmp_path / 'r2')])
    assert args.func(args) == 0
    assert 'warning' not in capsys.readouterr().err


def test_unreadable_path_exits_non_zero(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    cli_report.register(parser.add_subparsers())
    missing = tmp_path / 'no_such_bag'
    args = parser.parse_args(['report', str(missing), '--out', str(tmp_path / 'r')])
    assert args.func(args) == 1
    err = capsys.readouterr().err
    assert 'error' in err and 'no such file or directory' in err
    assert not (tmp_path / 'r').exists()

    folder = tmp_path / 'not_a_bag'
    folder.mkdir()
    args = parser.parse_args(['report', str(folder), '--out', str(tmp_path / 'r')])
    assert args.func(args) == 1
    assert 'metadata.yaml' in capsys.readouterr().err


def test_empty_bag_is_an_error(tmp_path):
    bag = tmp_path / 'empty'
    with bagio.BagWriter(bag) as writer:
        writer.add_topic('/rf/impedance', MSG + 'ImpedanceEstimate')
    with pytest.raises(bagio.BagError, match='no messages'):
        report.write_report(bag, tmp_path / 'r')


@pytest.mark.parametrize('reason, kinds', [
    ('unreliable: negative damping (-2.1 N s/m); normalized error 0.6 above 0.5',
     ['unreliable: negative damping', 'unreliable: normalized error']),
    ('unreliable: force saturated at 34.708 N (10 samples at the maximum while delta moved 43% '
     'of its range)', ['unreliable: force saturated']),
    ('contact too short (3 identification samples < 5)', ['contact too short']),
    ('truncated: data ended before lift-off', ['truncated: data ended before lift-off']),
    ('input gaps: 0.243 s of 1.783 s of contact lost', ['input gaps']),
])
def test_the_reasons_a_contact_is_not_final_are_counted_by_kind(reason, kinds):
    # One count per check, not per number: 31 negative dampings are one line, not 31.
    from legged_terrain.report.markdown import reason_kinds
    assert reason_kinds(reason) == kinds
