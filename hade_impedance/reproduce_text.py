"""Sentences of the HADE reproduction report, generated from its numbers (pure, no I/O).

Every function takes the numbers of :func:`hade_impedance.reproduce.collect` (plain dicts and
floats) and returns sentences that state a ranking, a minimum, a match or a mismatch with the
paper: when the numbers change, the sentences change. Nothing here is fixed prose about results.
"""

from collections.abc import Mapping, Sequence
import math

PAPER_TABLE1 = {'displacement': 0.1587, 'force': 0.4503, 'velocity': 0.3562}
PAPER_STIFFNESS = {  # ground: (theoretical, mean, std, error %)
    'box': (2639.0, 2801.5, 68.45, 9.35), 'rigid': (3113.0, 3392.6, 161.37, 6.16),
    'rocks': (math.nan, 2436.9, 761.81, math.nan), 'sand': (math.nan, 1181.1, 276.60, math.nan)}
PAPER_DAMPING = {'box': (2.0533, 0.0453), 'rigid': (1.7471, 0.0862), 'rocks': (281.01, 84.13),
                 'sand': (528.22, 124.85)}
PAPER_CONVERGENCE_S = {'rigid': 0.15, 'sand': 0.3}
PAPER_LAMBDA_MINIMUM = {'box': 0.98, 'sand': 0.996}
PAPER_RATE_HZ = 200.0
# The targets on the realistic world: k error at most half the paper's, spread within
# a factor of 2 of the paper's, b within 30 % of the world's damping, convergence (1 % band)
# within 0.15 s on rigid ground.
TARGET_K_ERROR_PCT = {'rigid': 3.0, 'box': 4.7}
TARGET_SPREAD_FACTOR = 2.0
TARGET_B_SHARE = 0.30
TARGET_CONVERGENCE_S = 0.15
EARLY_S = 0.01   # a touchdown dated this much before the simulated one has its reference in air
FORM_LABELS = {'displacement': 'displacement', 'force': 'force', 'velocity': 'velocity'}


def signed(x: float | None) -> str:
    """Return ``x`` with its sign and two decimals, 'n/a' when unknown."""
    return f'{x:+.2f}' if x is not None and math.isfinite(x) else 'n/a'


def fmt(x: float | None, digits: int = 1) -> str:
    """Return ``x`` with thousands separators and ``digits`` decimals, 'n/a' when unknown."""
    if x is None or not math.isfinite(x):
        return 'n/a'
    return f'{x:,.{digits}f}'


def ranking(values: Mapping[str, float]) -> list[str]:
    """Return the keys of ``values`` from the lowest to the highest finite value."""
    return sorted((k for k, v in values.items() if math.isfinite(v)), key=lambda k: values[k])


def _rank_text(order: Sequence[str], values: Mapping[str, float]) -> str:
    return ' < '.join(f'{FORM_LABELS.get(k, k)} ({values[k]:.3g})' for k in order)


def table1_text(mean_errors: Mapping[str, float]) -> str:
    """Compare the ranking of the three forms' normalized errors (eq. 18) with Table 1's."""
    ours = ranking(mean_errors)
    paper = ranking(PAPER_TABLE1)
    if len(ours) < 2:
        return 'Table 1: too few forms were identified to rank them.'
    same = ours == paper
    lowest = 'the same' if ours[0] == paper[0] else 'a different'
    verdict = ('the ranking matches the paper' if same else
               f'the ranking differs from the paper, with {lowest} lowest form')
    return (f'Table 1: our mean normalized errors rank {_rank_text(ours, mean_errors)}; the '
            f"paper's rank {_rank_text(paper, PAPER_TABLE1)}: {verdict}.")


def minimum_of(xs: Sequence[float], curve: Sequence[float]) -> float:
    """Return the x of the smallest finite value of ``curve`` (NaN if none)."""
    best, best_x = math.inf, math.nan
    for x, y in zip(xs, curve, strict=True):
        if math.isfinite(y) and y < best:
            best, best_x = y, x
    return best_x


def excess_at(xs: Sequence[float], curve: Sequence[float], x0: float) -> float:
    """Return how much the curve at ``x0`` exceeds its minimum, % of it (NaN if absent)."""
    finite = [y for y in curve if math.isfinite(y)]
    if x0 not in xs or not finite:
        return math.nan
    y0 = curve[list(xs).index(x0)]
    low = min(finite)
    return 100.0 * (y0 - low) / low if low > 0 else math.nan


def rate_sweep_text(rates_hz: Sequence[float], curves: Mapping[str, Sequence[float]]) -> str:
    """State the sampling-rate minima of Figs. 5-6 and what they mean for the 200 Hz default."""
    parts = []
    for g in ('box', 'sand'):
        best = minimum_of(rates_hz, curves[g])
        excess = excess_at(rates_hz, curves[g], PAPER_RATE_HZ)
        parts.append(f'{g} at {fmt(best, 0)} Hz (200 Hz is {fmt(excess, 0)} % above it)')
    near = [excess_at(rates_hz, curves[g], PAPER_RATE_HZ) for g in ('box', 'sand')]
    keep = all(math.isfinite(e) and e <= 25.0 for e in near)
    implication = ('200 Hz is near the minimum on both grounds, as the paper found: the '
                   'default stays' if keep else
                   '200 Hz is not near the minimum on every ground here; the default stays for '
                   "the paper's other reason (higher rates need finer encoders and a faster "
                   'computer), not because this sweep supports it')
    return (f'Figs. 5-6: the mean square error is lowest on the {parts[0]} and on the '
            f'{parts[1]}; {implication}.')


def lambda_sweep_text(lambdas: Sequence[float], curves: Mapping[str, Sequence[float]],
                      contacts: Mapping[str, Mapping[str, float]]) -> str:
    """State the lambda minima of Figs. 7-8 and the measured reason for the 0.996 default.

    ``contacts`` maps lambda (as a string) to ``{'spread_pct', 'error_pct'}`` measured on the
    contacts of Sec. 4 (rigid ground and box): the step-to-step std of k (% of mean) and the
    mean error against the world's small-signal stiffness.
    """
    parts = []
    for g in ('box', 'sand'):
        best = minimum_of(lambdas, curves[g])
        parts.append(f'{g} at {fmt(best, 3)} (paper: about {PAPER_LAMBDA_MINIMUM[g]})')
    text = f'Figs. 7-8: the mean square error is lowest on the {parts[0]} and on the {parts[1]}.'
    if not contacts:
        return text
    keys = sorted(contacts, key=float)
    best_error = min(keys, key=lambda k: _nan_big(contacts[k]['error_pct']))
    best_spread = min(keys, key=lambda k: _nan_big(contacts[k]['spread_pct']))
    at = contacts.get('0.996')
    summary = '; '.join(f'lambda {k}: error {fmt(contacts[k]["error_pct"], 2)} %, spread '
                        f'{fmt(contacts[k]["spread_pct"], 2)} %' for k in keys)
    text += (f' On the contacts of Sec. 4 (rigid ground and box), {summary}: the smallest error '
             f'is at lambda {best_error}, the smallest spread at lambda {best_spread}.')
    if at is None:
        return text
    tol = 0.1
    keeps = (at['error_pct'] <= contacts[best_error]['error_pct'] + tol
             and at['spread_pct'] <= contacts[best_spread]['spread_pct'] + tol)
    if keeps:
        text += (' lambda = 0.996 is kept for that measured reason: on the contacts it is '
                 'within 0.1 percentage point of the best error and the best spread.')
    else:
        text += (" lambda = 0.996 stays the default only because it is the paper's choice: "
                 'on these contacts another lambda does measurably better (see above).')
    return text


def _nan_big(x: float) -> float:
    return x if math.isfinite(x) else math.inf


def within_factor(ours: float, paper: float, factor: float) -> bool:
    """Return True when ``ours`` is within a factor ``factor`` of ``paper`` (both > 0)."""
    return (math.isfinite(ours) and math.isfinite(paper) and ours > 0 and paper > 0
            and paper / factor <= ours <= paper * factor)


def ground_text(ground: str, r: Mapping[str, float]) -> str:
    """Compare one ground's stiffness, spread and damping with the paper's and the world's."""
    pk = PAPER_STIFFNESS[ground]
    pb = PAPER_DAMPING[ground]
    parts = [f'{ground}: k = {fmt(r["k_mean"])} +/- {fmt(r["k_std"])} N/m over {r["n"]} '
             f'contacts (paper {fmt(pk[1])} +/- {fmt(pk[2])})']
    if math.isfinite(r.get('k_truth', math.nan)):
        err = r['k_error_pct']
        parts.append(f'{fmt(err, 2)} % from the paper\'s truth {fmt(r["k_truth"], 0)} N/m '
                     f'({"smaller" if err < pk[3] else "larger"} than the paper\'s {pk[3]} %)')
        parts.append(error_source_text(ground, r))
    parts.append(f'{fmt(r["k_error_world_pct"], 2)} % from the world\'s small-signal '
                 f'{fmt(r["k_world"], 0)} N/m')
    factor = r['k_std'] / pk[2] if pk[2] > 0 else math.nan
    parts.append(f"spread {fmt(factor, 2)} x the paper's "
                 f'({"within" if within_factor(r["k_std"], pk[2], 2.0) else "outside"} a '
                 'factor of 2)')
    parts.append(f'b = {fmt(r["b_mean"], 2)} +/- {fmt(r["b_std"], 2)} N s/m (paper '
                 f'{pb[0]} +/- {pb[1]}; world {fmt(r["b_world"], 2)})')
    return '; '.join(parts) + '.'


def paper_mean_offset_pct(ground: str) -> float:
    """Return the paper's mean k less its truth, % of the truth (Table 2; NaN without one)."""
    truth, mean, _, _ = PAPER_STIFFNESS[ground]
    return (mean - truth) / truth * 100.0


def error_source_text(ground: str, r: Mapping[str, float]) -> str:
    """Say whether a ground's mean error is the offset of the mean k or the contacts' spread."""
    offset, err = r.get('k_mean_offset_pct', math.nan), r['k_error_pct']
    if not (math.isfinite(offset) and math.isfinite(err) and err > 0.0):
        return 'the offset of the mean is unknown'
    source = ("the contacts' spread more than the offset of their mean"
              if abs(offset) < 0.5 * err else 'the offset of the mean more than the spread')
    return (f"the mean k is {signed(offset)} % from that truth (the paper's "
            f'{signed(paper_mean_offset_pct(ground))} %), so the error is {source}')


def separation_text(sand: Mapping[str, float], rocks: Mapping[str, float]) -> str:
    """State whether eq. (21) holds: mean(K_sand) + std < mean(K_rocks) - std."""
    lhs = sand['k_mean'] + sand['k_std']
    rhs = rocks['k_mean'] - rocks['k_std']
    holds = lhs < rhs
    return (f'Eq. (21): mean + std of K_sand = {fmt(lhs, 0)} N/m '
            f'{"<" if holds else ">="} mean - std of K_rocks = {fmt(rhs, 0)} N/m: sand and '
            f'rocks are {"" if holds else "not "}separated ({"as" if holds else "unlike"} the '
            'paper).')


def dating_text(grounds: Mapping[str, Mapping[str, float]]) -> str:
    """Say how many contacts the detector dates more than EARLY_S before the true touchdown."""
    total = sum(int(r['n']) for r in grounds.values())
    early = sum(int(r.get('early_count', 0)) for r in grounds.values())
    if not total:
        return 'Touchdown dating: no contact was identified.'
    per = ', '.join(f'{g} {int(r.get("early_count", 0))} of {int(r["n"])}'
                    for g, r in grounds.items())
    worst = max((r.get('early_max_s', math.nan) for r in grounds.values()
                 if math.isfinite(r.get('early_max_s', math.nan))), default=math.nan)
    if not early:
        return (f'Touchdown dating: every one of the {total} contacts is dated within '
                f'{1000 * EARLY_S:.0f} ms of the simulated touchdown.')
    return (f'Touchdown dating: {early} of {total} contacts ({per}) are dated more than '
            f'{1000 * EARLY_S:.0f} ms before the simulated touchdown (at most {fmt(worst, 3)} s): '
            'their displacement reference is taken with the foot still in the air, which '
            'shifts every displacement of the contact and lowers its k.')


def convergence_text(ground: str, r: Mapping[str, float], mean_trace_1pct: float) -> str:
    """Compare the convergence of one ground with the paper's (Figs. 12-13)."""
    paper = PAPER_CONVERGENCE_S.get(ground, math.nan)
    rel = ('faster than' if r['convergence_1pct_s'] < paper else 'slower than') \
        if math.isfinite(r['convergence_1pct_s']) else 'unlike'
    return (f'{ground}: k enters and stays within +/-5 % of its lift-off value after '
            f'{fmt(r["convergence_s"], 3)} s on average, within +/-1 % after '
            f'{fmt(r["convergence_1pct_s"], 3)} s (at most {fmt(r["convergence_1pct_max_s"], 3)} '
            f's); the averaged 1/k trace stays within 1 % of its end value after '
            f"{fmt(mean_trace_1pct, 3)} s; with the 1 % band it converges {rel} the paper's "
            f'about {paper} s.')


def target_lines(grounds: Mapping[str, Mapping[str, float]]) -> list[tuple[str, str, str, bool]]:
    """Return the issue's targets as (target, ours, paper or reference, met) rows."""
    rows = []
    for g in ('rigid', 'box'):
        r = grounds[g]
        limit = TARGET_K_ERROR_PCT[g]
        err = r['k_error_pct']
        rows.append((f"{g}: k error against the paper's truth <= {limit} %",
                     f'{fmt(err, 2)} %', f'paper {PAPER_STIFFNESS[g][3]} %',
                     math.isfinite(err) and err <= limit))
    for g in ('rigid', 'box', 'sand', 'rocks'):
        r = grounds[g]
        pk = PAPER_STIFFNESS[g][2]
        rows.append((f"{g}: std of k within a factor 2 of the paper's", f'{fmt(r["k_std"])} N/m',
                     f'paper {pk} N/m', within_factor(r['k_std'], pk, TARGET_SPREAD_FACTOR)))
    for g in ('sand', 'rocks'):
        r = grounds[g]
        share = abs(r['b_mean'] - r['b_world']) / r['b_world'] if r['b_world'] > 0 else math.nan
        rows.append((f"{g}: b within 30 % of the world's damping",
                     f'{fmt(r["b_mean"], 1)} N s/m ({fmt(100 * share, 0)} % off)',
                     f'world {fmt(r["b_world"], 1)} N s/m',
                     math.isfinite(share) and share <= TARGET_B_SHARE))
    conv = grounds['rigid']['convergence_1pct_s']
    rows.append(('rigid: convergence within 1 % in <= 0.15 s', f'{fmt(conv, 3)} s (mean)',
                 'paper about 0.15 s', math.isfinite(conv) and conv <= TARGET_CONVERGENCE_S))
    return rows


def targets_summary(rows: Sequence[tuple[str, str, str, bool]]) -> str:
    """Say how many targets are met and name the missed ones."""
    missed = [r[0] for r in rows if not r[3]]
    text = f'{len(rows) - len(missed)} of {len(rows)} targets are met'
    return text + ('.' if not missed else '; missed: ' + '; '.join(missed) + '.')


__all__ = ['PAPER_CONVERGENCE_S', 'PAPER_DAMPING', 'PAPER_LAMBDA_MINIMUM', 'PAPER_STIFFNESS',
           'PAPER_TABLE1', 'convergence_text', 'dating_text', 'excess_at', 'fmt', 'ground_text',
           'lambda_sweep_text', 'minimum_of', 'rate_sweep_text', 'ranking', 'separation_text',
           'table1_text', 'target_lines', 'targets_summary', 'within_factor']
