"""Write the report's ``summary.md``: every sentence that states a result is built from numbers."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
import math
import re

import numpy as np

from legged_terrain.report.plot_over_time import MAX_TRACES
from legged_terrain.report.stats import Confusion, ground_statistics, ordered_grounds
from legged_terrain.report.tables import MODE_SAFE_DEFAULT, NO_GROUND, ReportData


def _fmt(value: float, digits: int = 1) -> str:
    return f'{value:.{digits}f}' if math.isfinite(value) else 'n/a'


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ['| ' + ' | '.join(header) + ' |', '|' + ' --- |' * len(header)]
    lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
    return lines + ['']


def _has_theory(data: ReportData) -> bool:
    return any(math.isfinite(s.theoretical_stiffness_n_per_m)
               or math.isfinite(s.theoretical_damping_n_s_per_m) for s in data.steps)


def _missing(what: str, topics: str, hint: str = '') -> list[str]:
    text = f'_Not available: the bag has no {topics} topic, so there is no {what}._'
    return [text + (f' {hint}' if hint else ''), '']


def _contents_section(data: ReportData) -> list[str]:
    lines = ['## Bag contents', '',
             f'- bag: `{data.bag_path}` ({data.storage}), {data.message_count} messages',
             f'- legs: {", ".join(data.legs) if data.legs else "none found"}',
             (f'- time origin of the plots: t0 = {data.t0_ns / 1e9:.3f} s (message time, the '
              'earliest header stamp of the derived topics)' if data.end_ns else
              '- no derived topic in the bag: only its contents are listed'), '']
    rows = [(f'`{t.name}`', f'`{t.msgtype}`', str(t.count), 'yes' if t.decoded else 'no',
             t.note) for t in sorted(data.topics, key=lambda t: t.name)]
    lines += _table(('topic', 'type', 'messages', 'read', 'note'), rows)
    if data.decode_errors:
        bad = ', '.join(f'`{k}`: {v}' for k, v in sorted(data.decode_errors.items()))
        lines += [f'Messages that could not be decoded and were skipped: {bad}.', '']
    return lines


def reason_kinds(reason: str) -> list[str]:
    """Return the kinds of the checks a reason names, without their numbers.

    'unreliable: negative damping (-2.1 N s/m); normalized error 0.6 above 0.5' gives
    ['unreliable: negative damping', 'unreliable: normalized error']: the words of each part
    before its first number or parenthesis, after the status the report put first.
    """
    status, _, rest = reason.partition(': ')
    prefix = f'{status}: ' if status in ('unreliable', 'truncated') else ''
    parts = (rest if prefix else reason).split('; ')
    kinds = []
    for part in parts:
        words = re.split(r'[\d(]', part, maxsplit=1)[0].strip(' :,=')
        words = re.sub(r'\s+(at|of|by|for)$', '', words)   # 'force saturated at 34 N'
        kind = prefix + (words or part)
        if kind not in kinds:
            kinds.append(kind)
    return kinds


def _steps_section(data: ReportData, plot: str | None) -> list[str]:
    lines = ['## Stiffness and damping per step', '']
    if not data.impedance_topics:
        return lines + _missing('per-step impedance', '`/<leg>/impedance`',
                                'Run `legged-terrain process` on the bag first.')
    if plot:
        caption = ('Each point is the FINAL estimate of one contact at its touchdown time, '
                   'one marker per leg')
        if data.ground_truth:
            caption += ', coloured by the ground in force (background shading)'
        if _has_theory(data):
            caption += '; dashed lines: theoretical values from the ground truth'
        if 0 < len(data.traces) <= MAX_TRACES:
            caption += '; grey traces: the estimates during contact'
        elif data.traces:
            caption += (f'; the estimates during contact are not drawn ({len(data.traces)} '
                        f'contacts, more than {MAX_TRACES})')
        lines += [f'![k and b per step]({plot})', '', caption + '.', '']
    rows = []
    for leg in sorted(set(data.legs) | {s.leg for s in data.steps}):
        rows.append((leg, str(data.contacts.get(leg, 0)) if data.contact_topics else 'n/a',
                     str(sum(1 for s in data.steps if s.leg == leg)),
                     str(len(data.rejected.get(leg, []))),
                     str(data.identifying_counts.get(leg, 0)),
                     str(data.features.get(leg, 0)) if data.has_features_topic else 'n/a'))
    lines += _table(('leg', 'contacts', 'FINAL', 'not FINAL', 'IDENTIFYING messages',
                     'step_features'), rows)
    reasons: dict[str, int] = {}
    for items in data.rejected.values():
        for reason in items:
            for kind in reason_kinds(reason):
                reasons[kind] = reasons.get(kind, 0) + 1
    if reasons:
        lines += ['Why not FINAL (rejected, unreliable or truncated; a contact may have several '
                  'reasons, each message of `/<leg>/impedance` has its own with the numbers): '
                  + '; '.join(f'{kind} ({count})' for kind, count in sorted(reasons.items()))
                  + '.', '']
    if not data.steps:
        lines += ['_No FINAL impedance estimate in the bag._', '']
    return lines


def _grounds_section(data: ReportData, plot: str | None) -> list[str]:
    lines = ['## Per ground', '']
    if not data.steps:
        return lines + ['_Not available: no FINAL impedance estimate to group by ground._', '']
    if not data.has_ground_truth_topic:
        lines += ['_The bag has no `/ground_truth/terrain` topic: every step is in the group '
                  f'"{NO_GROUND}", and there is no theoretical value to compare with._', '']
    if plot:
        lines += [f'![distributions per ground]({plot})', '',
                  'Top: scaled Gaussian bells of the HADE paper (eq. 20), the Gaussian of each '
                  "ground's mean and standard deviation scaled to its histogram; bottom: the "
                  'histograms, each ground with its own bins'
                  + ('; dotted: theoretical values.' if _has_theory(data) else '.'), '']
    grounds = ordered_grounds(data)
    stats = ground_statistics(data.steps, grounds)
    for title, symbol, unit, name, digits in (('Stiffness', 'k', 'N/m', 'stiffness', 1),
                                              ('Damping', 'b', 'N s/m', 'damping', 3)):
        lines += [f'### {title} {symbol} ({unit})', '']
        lines += _table(
            ('ground', 'steps', f'mean {symbol} ({unit})', f'std {symbol} ({unit})',
             f'theoretical {symbol} ({unit})', 'error of the mean (%)', 'mean abs error (%)'),
            [(g.ground, str(g.count),
              *(_fmt(getattr(g, f'{name}_{what}'), digits)
                for what in ('mean', 'std', 'theoretical')),
              *(_fmt(getattr(g, f'{name}_{what}_pct'), 2)
                for what in ('error_of_mean', 'mean_abs_error'))) for g in stats])
    lines += ['Error of the mean = (mean - theoretical) / theoretical; mean abs error = mean over '
              'the steps of |k - theoretical| / theoretical (the HADE paper\'s Table 2 "mean '
              'error"). Std is the sample standard deviation (n - 1); n/a where undefined.', '']
    legs = sorted({s.leg for s in data.steps})
    if len(legs) > 1:
        per_leg = {leg: [s for s in data.steps if s.leg == leg] for leg in legs}
        rows = [(g.ground, leg, str(g.count), _fmt(g.stiffness_mean), _fmt(g.stiffness_std),
                 _fmt(g.damping_mean, 3), _fmt(g.damping_std, 3))
                for ground in grounds for leg in legs
                for g in ground_statistics(per_leg[leg], [ground])]
        lines += ['### Per ground and leg', '']
        lines += _table(('ground', 'leg', 'steps', 'mean k (N/m)', 'std k (N/m)',
                         'mean b (N s/m)', 'std b (N s/m)'), rows)
    return lines


def _confusion_section(data: ReportData, confusion: Confusion | None,
                       plot: str | None) -> list[str]:
    lines = ['## Classifier: confusion matrix', '']
    if not data.has_estimate_topic:
        return lines + _missing('classifier evaluation', '`/terrain/estimate`')
    if not data.has_ground_truth_topic:
        lines += _missing('confusion matrix', '`/ground_truth/terrain`',
                          'The estimates cannot be compared with a true ground; their labels:')
        statuses = ('OK', 'UNKNOWN', 'LOW_CONFIDENCE', 'STALE')
        labels = list(dict.fromkeys(e.label for e in data.estimates))
        rows = [(label, str(sum(1 for e in data.estimates if e.label == label)),
                 *(str(sum(1 for e in data.estimates if e.label == label and e.status == i))
                   for i in range(len(statuses)))) for label in labels]
        return lines + _table(('estimated label', 'estimates', *statuses), rows)
    if confusion is None or confusion.total == 0:
        return lines + ['_No terrain estimate is stamped while a ground truth is in force._', '']
    if plot:
        lines += [f'![confusion matrix]({plot})', '']
    lines += [f"{confusion.total} estimates (one per classified step, 'unknown' included) "
              'against the ground in force at their header stamps; rows: true ground, '
              'columns: estimated label.', '']
    if data.estimate_repeats:
        lines += [f'{data.estimate_repeats} republication(s) of an already counted estimate '
                  '(same leg, step and stamp, e.g. on turning STALE) are not counted again.', '']
    if confusion.unlabelled:
        lines += [f'{confusion.unlabelled} estimate(s) stamped before the first ground-truth '
                  'message are left out.', '']
    header = ('true \\ estimated', *confusion.predicted, 'total')
    lines += ['### Counts', '']
    lines += _table(header, [
        (truth, *(str(int(c)) for c in confusion.counts[i]), str(int(confusion.counts[i].sum())))
        for i, truth in enumerate(confusion.truth)])
    lines += ['### Row-normalized (%)', '']
    lines += _table(header[:-1], [
        (truth, *(_fmt(float(p)) for p in confusion.row_percent[i]))
        for i, truth in enumerate(confusion.truth)])
    lines += ['### Recall per ground', '']
    lines += _table(('ground', 'estimates', 'correct', 'recall (%)'), [
        (truth, str(int(confusion.counts[i].sum())),
         str(int(confusion.counts[i, confusion.predicted.index(truth)])),
         _fmt(100.0 * float(confusion.recall[i]))) for i, truth in enumerate(confusion.truth)])
    correct = sum(int(confusion.counts[i, confusion.predicted.index(t)])
                  for i, t in enumerate(confusion.truth))
    lines += [f'**Mean recall: {_fmt(100.0 * confusion.mean_recall)} %** (the mean of the '
              "per-ground recalls, the FROG-I paper's average correct rate); share of correct "
              f'estimates: {_fmt(100.0 * correct / confusion.total)} %.', '']
    return lines


def _gait_section(data: ReportData, plot: str | None) -> list[str]:
    lines = ['## Gait parameters', '']
    if not data.has_gait_topic:
        return lines + _missing('gait parameter history', '`/gait/parameters`')
    if not data.gait:
        return lines + ['_The `/gait/parameters` topic holds no decodable message._', '']
    if plot:
        lines += [f'![gait parameters over time]({plot})', '']
    points = data.gait
    end = points[-1].stamp_ns
    safe_ns = sum(points[i + 1].stamp_ns - p.stamp_ns for i, p in enumerate(points[:-1])
                  if p.mode == MODE_SAFE_DEFAULT)
    safe_count = sum(1 for p in points if p.mode == MODE_SAFE_DEFAULT)
    duration = end - points[0].stamp_ns
    share = f' ({100.0 * safe_ns / duration:.1f} % of the time)' if duration > 0 else ''
    lines += [f'{len(points)} messages; {safe_count} in SAFE_DEFAULT mode{share}.', '']
    reasons: dict[str, int] = {}
    for p in points:
        if p.mode == MODE_SAFE_DEFAULT:
            reasons[p.reason or 'no reason given'] = reasons.get(p.reason or 'no reason given',
                                                                 0) + 1
    if reasons:
        lines += ['Safe-default reasons: ' + '; '.join(
            f'{r} ({c})' for r, c in sorted(reasons.items())) + '.', '']
    degrees = 180.0 / math.pi
    rows = []
    for substrate in dict.fromkeys(p.substrate for p in points):
        chosen = [p for p in points if p.substrate == substrate]

        def mean(values: Iterable[float]) -> float:
            v = np.array(list(values), dtype=np.float64)
            v = v[np.isfinite(v)]
            return float(np.mean(v)) if v.size else math.nan

        rows.append((substrate or '?', str(len(chosen)),
                     _fmt(mean(p.touchdown_angle_rad * degrees for p in chosen)),
                     _fmt(mean(p.hip_initial_angle_rad * degrees for p in chosen)),
                     _fmt(mean(p.knee_initial_angle_rad * degrees for p in chosen)),
                     _fmt(mean(p.lift_rate_m_per_s for p in chosen), 3),
                     _fmt(mean(p.drop_rate_m_per_s for p in chosen), 3),
                     _fmt(mean(p.lift_height_m * 1000.0 for p in chosen)),
                     _fmt(mean(v for p in chosen for v in p.leg_stiffness_n_per_m.values()))))
    lines += ['Mean set-points per substrate:', '']
    lines += _table(('substrate', 'messages', 'touchdown (deg)', 'hip (deg)', 'knee (deg)',
                     'lift rate (m/s)', 'drop rate (m/s)', 'lift height (mm)',
                     'leg stiffness (N/m)'), rows)
    return lines




def summary_lines(bag_name: str, data: ReportData, confusion: Confusion | None, *,
                  over_time: str | None, distributions: str | None,
                  confusion_plot: str | None, gait: str | None) -> list[str]:
    """Return the lines of ``summary.md``; each plot argument is its file name, None if absent."""
    lines = [f'# Report of `{bag_name}`', '',
             'Written by `legged-terrain report`. All times are message times (header stamps).',
             '']
    lines += _contents_section(data)
    lines += _steps_section(data, over_time)
    lines += _grounds_section(data, distributions)
    lines += _confusion_section(data, confusion, confusion_plot)
    lines += _gait_section(data, gait)
    return lines
