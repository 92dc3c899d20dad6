"""Reproduce the HADE paper's results from the simulator: ``legged-terrain reproduce hade``.

Runs on the realistic world (:mod:`hade_impedance.world`) unless ``--world ideal``; writes
``report.md`` and PNG plots into ``--out`` (default ``out/reproduce_hade``), or with
``--format json`` prints the results as one JSON object. Every sentence of the report that
states a result is generated from the numbers by :mod:`hade_impedance.reproduce_text`.

- Tables 2-4: mean and std of k and b per ground over the contacts of ``--experiments``
  experiments of Sec. 4 per ground (two contacts each), against the paper's truth (the
  manufacturer's springs: 3,113 N/m on rigid ground, 2,639 N/m on the box) and against the
  world's effective impedance under each contact, measured by a separate small-signal
  experiment (:func:`~hade_impedance.simulator.small_signal_impedance`) of the same run on the
  step that contact stood on;
- Table 1: normalized error (eq. 18) of the three forms of eqs. (9)-(11), on the force
  square-wave experiment of [4] (box and sand), 200 Hz, lambda = 0.996;
- Figs. 5-8: mean square modelling error against the sampling time and against lambda, on the
  same square-wave data, ``--repetitions`` repetitions, and lambda on the contacts of Sec. 4;
- Figs. 10-11: histograms of k and b with eq. (20)'s scaled normal bells;
- Figs. 12-13: 1/k and b/k against time since touchdown averaged over the steps (sand, rigid),
  convergence with the estimator's 5 % band and a 1 % band;
- the issue's targets on the realistic world.

JSON keys: ``world``, ``estimator``, ``grounds`` (per ground ``k_mean``, ``k_std``, ``b_mean``,
``b_std``, ``k_truth``, ``k_error_pct``, ``k_mean_offset_pct`` (the mean k less the truth, %),
``k_world``, ``b_world``,
``convergence_s`` (5 % band), ``convergence_1pct_s``,
``n``), ``table1`` (per form: ``box``, ``sand``, ``mean``), ``lambda_minimum`` and
``rate_minimum`` (per ground of the square wave, lambda and Hz), ``targets``. Unknown numbers
are ``null``.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import math
import os
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np

from hade_impedance import reproduce_text as text
from hade_impedance.contact import ContactConfig
from hade_impedance.contact_model import FORMS
from hade_impedance.identification import (
    STATUS_FINAL,
    STATUS_UNRELIABLE,
    IdentificationConfig,
    LegIdentifier,
    convergence,
)
from hade_impedance.rls import batch_least_squares
from hade_impedance.simulator import (
    LegConfig,
    ground_named,
    paper_truth,
    simulate_experiment,
    simulate_force_rig,
    small_signal_impedance,
    step_at,
)
from hade_impedance.world import WORLDS

GROUND_NAMES = ('rigid', 'box', 'sand', 'rocks')
RATES_HZ = (2000.0, 1000.0, 500.0, 333.3, 250.0, 200.0, 100.0, 50.0, 25.0)
LAMBDAS = (0.89, 0.91, 0.93, 0.95, 0.97, 0.98, 0.99, 0.994, 0.996, 0.998, 1.0)
QUICK_RATES_HZ = (2000.0, 500.0, 200.0, 50.0)
QUICK_LAMBDAS = (0.95, 0.99, 0.996, 1.0)
CONTACT_LAMBDAS = (0.95, 0.98, 0.99, 0.996, 1.0)
EARLY_S = text.EARLY_S


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the reproduction's options to ``parser``."""
    parser.add_argument('--out', default='out/reproduce_hade', metavar='DIR',
                        help='output folder (default out/reproduce_hade)')
    parser.add_argument('--quick', action='store_true',
                        help='a fast smoke run: one experiment per ground, short square wave')
    parser.add_argument('--experiments', type=int, default=10, metavar='N',
                        help='experiments per ground for Tables 2-4 (default 10)')
    parser.add_argument('--repetitions', type=int, default=10, metavar='N',
                        help='repetitions of the square-wave experiment for Figs. 5-8 (10)')
    parser.add_argument('--jobs', type=int, default=min(2, os.cpu_count() or 1), metavar='N',
                        help='worker processes (default 2)')
    parser.add_argument('--seed', type=int, default=0, help='base random seed (default 0)')
    parser.add_argument('--world', choices=tuple(WORLDS), default='realistic',
                        help='simulated world: realistic (default; friction, lever arm, '
                             'tolerances, ...) or ideal (the linear chain)')
    parser.add_argument('--estimator', choices=tuple(ESTIMATORS), default='paper',
                        help="estimator of the contacts of Sec. 4: paper (default; eq. 10's "
                             'two parameters) or offset (with a constant regressor)')
    parser.add_argument('--format', choices=('markdown', 'json'), default='markdown',
                        help='markdown: write the report into --out (default); json: print '
                             'the results as one JSON object')


def hade_config(leg: LegConfig | None = None, **changes: object) -> IdentificationConfig:
    """Return the identification configuration for the simulated HADE leg."""
    lg = leg or LegConfig()
    contact = ContactConfig(initial_phase='contact', initial_load_n=lg.mass_kg * lg.gravity)
    base = {'contact': contact, 'keep_trace': True}
    base.update(changes)
    return IdentificationConfig(**base)  # type: ignore[arg-type]


def _identify(sim: Any, config: IdentificationConfig) -> list:
    ident = LegIdentifier(config)
    ident.push_arrays(sim.t, sim.force, sim.delta_measured())
    ident.finish()
    return [e for e in ident.results if e.status == STATUS_FINAL and e.trace is not None]


#: The estimators the reproduction can run on the contacts of Sec. 4 (``--estimator``):
#: 'paper', the two-parameter displacement form of eq. (10) as the paper writes it; 'offset',
#: the same form with a constant regressor (IdentificationConfig.offset_regressor).
ESTIMATORS: dict[str, dict[str, object]] = {'paper': {}, 'offset': {'offset_regressor': True}}


def run_experiment(job: tuple) -> dict:
    """Simulate one experiment, identify its contacts, measure its world (worker).

    ``job`` is ``(ground, seed, world)`` or ``(ground, seed, world, estimator)``, the estimator
    one of :data:`ESTIMATORS` ('paper' by default).
    """
    ground, seed, world = job[:3]
    changes = ESTIMATORS[job[3] if len(job) > 3 else 'paper']
    sim = simulate_experiment(ground, seed=seed, world=world)
    measurable = world != 'ideal' or ground in ('rigid', 'box')
    steps = []
    # The simulated touchdowns, to measure how early the detector dates each contact.
    touchdowns = sim.t[1:][np.diff(sim.in_contact.astype(int)) == 1]
    for e in _identify(sim, hade_config(**changes)):
        tr = e.trace
        phi = tr.phi
        if changes.get('offset_regressor'):
            phi = np.column_stack([phi, np.ones(len(phi))])
        k_hist = 1.0 / tr.theta[:, 1]
        _, conv_1 = convergence(tr.t, k_hist, e.stiffness, 0.01, e.t_start)
        early = math.nan
        if len(touchdowns):
            nearest = touchdowns[int(np.argmin(np.abs(touchdowns - e.t_start)))]
            early = float(nearest - e.t_start)
        # The world's impedance under this contact: the step it stood on (its contact point
        # and, on sand and rocks, its draw of the ground), by the small-signal experiment.
        small = None
        if measurable:
            small = small_signal_impedance(ground, world, seed=seed,
                                           step=step_at(sim.steps, e.t_start))
        steps.append({'k_world': small.stiffness if small else math.nan,
                      'b_world': small.damping if small else math.nan,
                      'k': e.stiffness, 'b': e.damping, 'conv': e.convergence_time,
                      'early_s': early,
                      'conv_1pct': conv_1, 't': tr.t - e.t_start, 'theta': tr.theta,
                      'theta_final': e.theta,
                      'batch_weighted': batch_least_squares(phi, tr.y, 0.996)})
    by_lambda = {}
    if ground in ('rigid', 'box'):
        for lam in CONTACT_LAMBDAS:
            by_lambda[str(lam)] = [e.stiffness for e in
                                   _identify(sim, hade_config(forgetting_factor=lam,
                                                              **changes))]
    return {'ground': ground, 'seed': seed, 'steps': steps, 'by_lambda': by_lambda,
            'k_world': _mean([s['k_world'] for s in steps]),
            'b_world': _mean([s['b_world'] for s in steps])}


def _rig_identify(t: np.ndarray, f: np.ndarray, d: np.ndarray,
                  config: IdentificationConfig) -> tuple[float, float]:
    """Identify the whole square-wave recording as one contact; return (MSE, normalized)."""
    pre = np.arange(200) / 2000.0
    tt = np.r_[pre, t + 0.1, t[-1] + 0.1 + (1 + np.arange(40)) / 2000.0]
    ff = np.r_[np.zeros(200), f, np.zeros(40)]
    dd = np.r_[np.zeros(200), d, np.zeros(40)]
    ident = LegIdentifier(config)
    ident.push_arrays(tt, ff, dd)
    ident.finish()
    # Table 1 measures every form's error, also above the judgement's bound (UNRELIABLE).
    finals = [e for e in ident.results if e.status in (STATUS_FINAL, STATUS_UNRELIABLE)]
    if not finals:
        return math.nan, math.nan
    longest = max(finals, key=lambda e: e.n_samples)
    return longest.mean_square_error, longest.normalized_error


def _rig_job(job: tuple[str, int, float, tuple, tuple, str]) -> dict:
    """Simulate one square-wave repetition and run the sweeps on it (worker)."""
    ground, seed, scale, rates, lambdas, world = job
    rig = simulate_force_rig(ground, seed=seed, scale=scale, world=world)
    contact = ContactConfig(initial_phase='swing')
    base = {'rereference': False, 'contact': contact}
    by_rate = [_rig_identify(rig.t, rig.force, rig.delta,
                             IdentificationConfig(rate_hz=r, **base))[0] for r in rates]
    by_lambda = [_rig_identify(rig.t, rig.force, rig.delta,
                               IdentificationConfig(forgetting_factor=lam, **base))[0]
                 for lam in lambdas]
    by_form = {form: _rig_identify(rig.t, rig.force, rig.delta,
                                   IdentificationConfig(model_form=form, **base))[1]
               for form in FORMS}
    return {'ground': ground, 'rate': by_rate, 'lambda': by_lambda, 'form': by_form}


def mean_trace(steps: list[dict], horizon_s: float, dt: float = 0.005) -> tuple:
    """Return (grid s, mean 1/k m/N, mean b/k s) over the steps that last ``horizon_s``."""
    grid = np.arange(0.0, horizon_s, dt)
    inv_k, b_over_k = [], []
    for s in steps:
        if s['t'][-1] < grid[-1]:
            continue
        inv_k.append(np.interp(grid, s['t'], s['theta'][:, 1]))
        b_over_k.append(np.interp(grid, s['t'], s['theta'][:, 0]))
    if not inv_k:
        return grid, np.full_like(grid, np.nan), np.full_like(grid, np.nan)
    return grid, np.mean(inv_k, axis=0), np.mean(b_over_k, axis=0)


def _trace_convergence(grid: np.ndarray, inv_k: np.ndarray, band: float) -> float:
    """Return when the averaged 1/k trace enters and stays within ``band`` of its end, s."""
    if not np.all(np.isfinite(inv_k)):
        return math.nan
    return convergence(grid, inv_k, float(inv_k[-1]), band, 0.0)[1]


def _mean(xs: Any) -> float:
    xs = np.asarray(xs, dtype=float)
    xs = xs[np.isfinite(xs)]
    return float(np.mean(xs)) if len(xs) else math.nan


def _std(xs: Any) -> float:
    xs = np.asarray(xs, dtype=float)
    xs = xs[np.isfinite(xs)]
    return float(np.std(xs, ddof=1)) if len(xs) > 1 else math.nan


def ground_stats(ground: str, runs: list[dict]) -> dict[str, Any]:
    """Return one ground's statistics over its runs (each with steps and its world's k, b)."""
    pairs = [(s, s['k_world'], s['b_world']) for r in runs for s in r['steps']]
    ks = [s['k'] for s, _, _ in pairs]
    truth = paper_truth(ground)
    err = [abs(k - truth) / truth * 100.0 for k in ks] if math.isfinite(truth) else []
    err_w = [abs(s['k'] - kw) / kw * 100.0 for s, kw, _ in pairs if math.isfinite(kw)]
    conv1 = [s['conv_1pct'] for s, _, _ in pairs]
    return {
        'n': len(ks), 'k_mean': _mean(ks), 'k_std': _std(ks),
        'b_mean': _mean([s['b'] for s, _, _ in pairs]),
        'b_std': _std([s['b'] for s, _, _ in pairs]),
        'k_truth': truth, 'k_error_pct': _mean(err) if err else math.nan,
        'k_mean_offset_pct': (_mean(ks) - truth) / truth * 100.0 if err else math.nan,
        'k_world': _mean([kw for _, kw, _ in pairs]),
        'k_world_std': _std([kw for _, kw, _ in pairs]),
        'b_world': _mean([bw for _, _, bw in pairs]),
        'k_error_world_pct': _mean(err_w) if err_w else math.nan,
        'convergence_s': _mean([s['conv'] for s, _, _ in pairs]),
        'convergence_max_s': float(np.nanmax([s['conv'] for s, _, _ in pairs]))
        if any(math.isfinite(s['conv']) for s, _, _ in pairs) else math.nan,
        'convergence_1pct_s': _mean(conv1),
        'convergence_1pct_max_s': float(np.nanmax(conv1))
        if any(math.isfinite(c) for c in conv1) else math.nan,
        'early_count': sum(1 for s, _, _ in pairs if s.get('early_s', 0.0) > EARLY_S),
        'early_max_s': max((s['early_s'] for s, _, _ in pairs
                            if math.isfinite(s.get('early_s', math.nan))), default=math.nan),
        'ks': ks, 'bs': [s['b'] for s, _, _ in pairs]}


def contact_lambda_stats(runs: list[dict]) -> dict[str, dict[str, float]]:
    """Return per lambda the spread (% of mean) and error against the world on rigid and box."""
    out = {}
    for lam in CONTACT_LAMBDAS:
        key = str(lam)
        spreads, errors = [], []
        for g in ('rigid', 'box'):
            gr = [r for r in runs if r['ground'] == g and key in r['by_lambda']]
            ks = [k for r in gr for k in r['by_lambda'][key]]
            if len(ks) > 1:
                spreads.append(100.0 * _std(ks) / _mean(ks))
            errors += [abs(k - r['k_world']) / r['k_world'] * 100.0 for r in gr
                       for k in r['by_lambda'][key] if math.isfinite(r['k_world'])]
        out[key] = {'spread_pct': _mean(spreads), 'error_pct': _mean(errors)}
    return out


def collect(args: argparse.Namespace, progress: Any = None) -> dict[str, Any]:
    """Run the experiments and the sweeps; return every number of the report."""
    quick = bool(args.quick)
    n_exp = 1 if quick else max(1, args.experiments)
    n_rep = 1 if quick else max(1, args.repetitions)
    scale = 0.1 if quick else 1.0
    rates = QUICK_RATES_HZ if quick else RATES_HZ
    lambdas = QUICK_LAMBDAS if quick else LAMBDAS
    world = args.world
    jobs = max(1, args.jobs)
    say = progress or (lambda msg: None)
    estimator = getattr(args, 'estimator', 'paper')
    exp_jobs = [(g, args.seed + 1000 * i + j, world, estimator)
                for i, g in enumerate(GROUND_NAMES) for j in range(n_exp)]
    rig_jobs = [(g, args.seed + 5000 + 100 * i + j, scale, rates, lambdas, world)
                for i, g in enumerate(('box', 'sand')) for j in range(n_rep)]
    say(f'{len(exp_jobs)} HADE experiments ({world} world) and {len(rig_jobs)} square-wave '
        f'repetitions on {jobs} process(es)')
    if jobs == 1:
        runs = [run_experiment(job) for job in exp_jobs]
        say('experiments done')
        rig = [_rig_job(job) for job in rig_jobs]
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            rig_futures = [pool.submit(_rig_job, job) for job in rig_jobs]
            runs = list(pool.map(run_experiment, exp_jobs))
            say('experiments done')
            rig = [f.result() for f in rig_futures]
    say('square-wave sweeps done')
    grounds = {g: ground_stats(g, [r for r in runs if r['ground'] == g]) for g in GROUND_NAMES}
    table1 = {}
    for form in FORMS:
        vals = {g: _mean([r['form'][form] for r in rig if r['ground'] == g])
                for g in ('box', 'sand')}
        vals['mean'] = (vals['box'] + vals['sand']) / 2.0
        table1[form] = vals
    sweeps = {}
    for key, xs in (('rate', rates), ('lambda', lambdas)):
        curves = {}
        for g in ('box', 'sand'):
            vals = np.array([r[key] for r in rig if r['ground'] == g], dtype=float)
            curves[g] = [float(v) for v in np.nanmean(vals, axis=0)]
        sweeps[key] = {'x': list(xs), **curves}
    traces = {}
    for g in ('sand', 'rigid'):
        steps = [s for r in runs if r['ground'] == g for s in r['steps']]
        grid, inv_k, b_k = mean_trace(steps, 0.5)
        traces[g] = {'t': grid, 'inv_k': inv_k, 'b_over_k': b_k,
                     'convergence_1pct_s': _trace_convergence(grid, inv_k, 0.01)}
    all_steps = [s for r in runs for s in r['steps']]
    rel_w = [abs(1.0 / s['theta_final'][1] - 1.0 / s['batch_weighted'][1])
             / abs(1.0 / s['batch_weighted'][1]) for s in all_steps]
    return {
        'world': world, 'estimator': estimator, 'seed': args.seed, 'experiments': n_exp,
        'repetitions': n_rep,
        'quick': quick, 'grounds': grounds, 'table1': table1, 'sweeps': sweeps,
        'lambda_minimum': {g: text.minimum_of(lambdas, sweeps['lambda'][g])
                           for g in ('box', 'sand')},
        'rate_minimum': {g: text.minimum_of(rates, sweeps['rate'][g]) for g in ('box', 'sand')},
        'contact_lambda': contact_lambda_stats(runs), 'traces': traces,
        'rls_vs_batch_pct': 100.0 * max(rel_w, default=math.nan)}


def _clean(x: Any) -> Any:
    """Return ``x`` with NaN and infinities as None, numpy scalars as floats (strict JSON)."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


JSON_GROUND_KEYS = ('n', 'k_mean', 'k_std', 'b_mean', 'b_std', 'k_truth', 'k_error_pct',
                    'k_mean_offset_pct', 'k_world', 'b_world', 'k_error_world_pct',
                    'convergence_s',
                    'convergence_1pct_s', 'early_count')


def to_json(results: dict[str, Any]) -> dict[str, Any]:
    """Return the JSON object of ``legged-terrain reproduce hade --format json``."""
    rows = text.target_lines(results['grounds'])
    return _clean({
        'world': results['world'], 'estimator': results.get('estimator', 'paper'),
        'seed': results['seed'], 'experiments': results['experiments'],
        'grounds': {g: {k: r[k] for k in JSON_GROUND_KEYS}
                    for g, r in results['grounds'].items()},
        'table1': results['table1'], 'lambda_minimum': results['lambda_minimum'],
        'rate_minimum': results['rate_minimum'],
        'targets': [{'target': t, 'ours': o, 'reference': p, 'met': m} for t, o, p, m in rows]})


def findings(results: dict[str, Any]) -> list[str]:
    """Return the report's result sentences, each generated from ``results``."""
    g = results['grounds']
    sw = results['sweeps']
    lines = [text.table1_text({f: v['mean'] for f, v in results['table1'].items()}),
             text.rate_sweep_text(sw['rate']['x'], sw['rate']),
             text.lambda_sweep_text(sw['lambda']['x'], sw['lambda'],
                                    results['contact_lambda'])]
    lines += [text.ground_text(name, g[name]) for name in GROUND_NAMES]
    lines.append(text.separation_text(g['sand'], g['rocks']))
    lines.append(text.dating_text(g))
    lines += [text.convergence_text(name, g[name],
                                    results['traces'][name]['convergence_1pct_s'])
              for name in ('rigid', 'sand')]
    lines.append(text.targets_summary(text.target_lines(g)))
    return lines


def scaled_bell(values: list[float], bins: int = 10) -> tuple:
    """Return eq. (20)'s scaled normal bell of ``values`` and their histogram.

    ``G = f * sum(n) / sum(f(centres))``: the normal density f of the values' mean and std,
    scaled so that it has as many steps as the histogram n (its sum over the bin centres
    equals the count). Returns (x, G(x), bin centres, counts); empty arrays for < 2 values.
    """
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if len(v) < 2 or np.std(v) == 0.0:
        return (np.zeros(0),) * 4
    counts, edges = np.histogram(v, bins=bins)
    centres = 0.5 * (edges[1:] + edges[:-1])
    mu, sd = float(np.mean(v)), float(np.std(v, ddof=1))

    def density(x: np.ndarray) -> np.ndarray:
        return np.exp(-0.5 * ((x - mu) / sd) ** 2) / (sd * math.sqrt(2.0 * math.pi))

    x = np.linspace(mu - 4 * sd, mu + 4 * sd, 200)
    scale = counts.sum() / density(centres).sum()
    return x, scale * density(x), centres, counts


def _fmt(x: float, digits: int = 1) -> str:
    return text.fmt(x, digits)


def render(results: dict[str, Any], out: Path, command: str) -> list[str]:
    """Write the plots into ``out`` and return the report's markdown lines."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    g = results['grounds']
    world = results['world']
    lines = ['# Reproduction of Arevalo et al. 2015 (HADE leg) from the simulator', '',
             f'Command: `{command}` ({results["experiments"]} experiment(s) per ground, two '
             f'contacts each; {results["repetitions"]} square-wave repetition(s); seed '
             f'{results["seed"]}; **{world} world**; estimator '
             f'`{results.get("estimator", "paper")}`). Everything below is computed by '
             "`hade_impedance.reproduce` from `hade_impedance.simulator`; the paper's "
             'numbers are quoted next to ours, and every sentence stating a result is '
             'generated from the numbers.', '', '## Findings', '']
    lines += [f'- {s}' for s in findings(results)] + ['']

    lines += ['## Targets on the realistic world', '', '| target | ours | reference | met |',
              '| --- | --- | --- | --- |']
    lines += [f'| {t} | {o} | {p} | {"yes" if m else "**no**"} |'
              for t, o, p, m in text.target_lines(g)]
    lines += ['', '## Table 2: stiffness of the box and the rigid ground', '',
              "Truth as the paper defines it: the manufacturer's springs (3,113 N/m, the ankle "
              'spring, on rigid ground; 2,639 N/m for the box), the series combination of the '
              'known springs the joint-side displacement spans (eq. 19). Error: the mean of '
              "the contacts' |k - truth| / truth, as the paper's; mean offset: the mean k less "
              'the truth (a spread around the truth makes an error without an offset). '
              'World: the effective stiffness under each contact (the same run, the step '
              'that contact stood on), measured by a separate small-signal experiment '
              '(2 mm at 1 Hz around the resting load, least squares on the true force and '
              'the compression the displacement spans), mean +/- std over the contacts.', '',
              '| ground | truth (N/m) | world (N/m) | mean (N/m) | std (N/m) | '
              'error vs truth (%) | mean offset (%) | error vs world (%) | contacts | '
              'paper: truth / mean / std / error / mean offset |',
              '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for name in ('box', 'rigid'):
        r, pt = g[name], text.PAPER_STIFFNESS[name]
        lines.append(f'| {name} | {_fmt(r["k_truth"], 0)} | '
                     f'{_fmt(r["k_world"], 0)} +/- '
                     f'{_fmt(r["k_world_std"], 0)} | {_fmt(r["k_mean"])} | {_fmt(r["k_std"], 2)}'
                     f' | {_fmt(r["k_error_pct"], 2)} | {text.signed(r["k_mean_offset_pct"])} | '
                     f'{_fmt(r["k_error_world_pct"], 2)} | '
                     f'{r["n"]} | {_fmt(pt[0], 0)} / {_fmt(pt[1])} / {_fmt(pt[2], 2)} / '
                     f'{pt[3]} % / {text.signed(text.paper_mean_offset_pct(name))} % |')
    lines += ['', '## Table 3: damping of the box and the rigid ground', '',
              '| ground | world (N s/m) | mean (N s/m) | std | paper: mean / std |',
              '| --- | --- | --- | --- | --- |']
    for name in ('box', 'rigid'):
        r, pb = g[name], text.PAPER_DAMPING[name]
        lines.append(f'| {name} | {_fmt(r["b_world"], 3)} | {_fmt(r["b_mean"], 3)} | '
                     f'{_fmt(r["b_std"], 3)} | {pb[0]} / {pb[1]} |')
    lines += ['', '## Table 4: sand and rocks', '',
              '| ground | k mean (N/m) | k std | b mean (N s/m) | b std | world k / b | '
              'paper: k mean / std | paper: b mean / std |',
              '| --- | --- | --- | --- | --- | --- | --- | --- |']
    for name in ('rocks', 'sand'):
        r, pk, pb = g[name], text.PAPER_STIFFNESS[name], text.PAPER_DAMPING[name]
        lines.append(f'| {name} | {_fmt(r["k_mean"])} | {_fmt(r["k_std"])} | '
                     f'{_fmt(r["b_mean"], 2)} | {_fmt(r["b_std"], 2)} | {_fmt(r["k_world"], 0)} '
                     f'/ {_fmt(r["b_world"], 1)} | {pk[1]} / {pk[2]} | {pb[0]} / {pb[1]} |')
    lines += ['', text.separation_text(g['sand'], g['rocks']), '',
              f'RLS at lift-off against exponentially weighted batch least squares on the same '
              f'regression samples: max relative difference of k '
              f'{results["rls_vs_batch_pct"]:.1e} %.', '']

    lines += ['## Table 1: normalized error (eq. 18) of the three forms', '',
              'Square-wave experiment of [4] (Sec. 4.1), 200 Hz, lambda = 0.996, a-priori '
              'residuals.', '', '| form | box | sand | mean | paper |',
              '| --- | --- | --- | --- | --- |']
    for form, label in (('displacement', 'delta = F/k - delta_dot b/k (eqs. 5-7)'),
                        ('force', 'F = k delta + b delta_dot (eq. 9)'),
                        ('velocity', 'delta_dot = F/b - delta k/b (eq. 11)')):
        v = results['table1'][form]
        lines.append(f'| {label} | {v["box"]:.4g} | {v["sand"]:.4g} | {v["mean"]:.4g} | '
                     f'{text.PAPER_TABLE1[form]} |')
    lines += ['', text.table1_text({f: v['mean'] for f, v in results['table1'].items()}), '']

    sw = results['sweeps']
    for key, xlabel, name, title, sentence in (
            ('rate', 'sampling time (s)', 'fig05_06_mse_vs_ts.png',
             'Figs. 5-6: mean square error vs sampling time',
             text.rate_sweep_text(sw['rate']['x'], sw['rate'])),
            ('lambda', 'forgetting factor lambda', 'fig07_08_mse_vs_lambda.png',
             'Figs. 7-8: mean square error vs lambda',
             text.lambda_sweep_text(sw['lambda']['x'], sw['lambda'],
                                    results['contact_lambda']))):
        xs = [1.0 / x for x in sw[key]['x']] if key == 'rate' else sw[key]['x']
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        lines += [f'## {title}', '', f'| {xlabel} | box MSE (m^2) | sand MSE (m^2) |',
                  '| --- | --- | --- |']
        for ax, gname, fig_no in zip(axes, ('box', 'sand'),
                                     (5, 6) if key == 'rate' else (7, 8), strict=True):
            ax.plot(xs, sw[key][gname], 'o-')
            ax.set_xlabel(xlabel)
            ax.set_ylabel('mean square error (m^2)')
            ax.set_title(f'{gname} (Fig. {fig_no})')
            if key == 'rate':
                ax.set_xscale('log')
            ax.grid(True, alpha=0.3)
        for i, x in enumerate(xs):
            lines.append(f'| {x:.4g} | {sw[key]["box"][i]:.3e} | {sw[key]["sand"][i]:.3e} |')
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        lines += ['', sentence, '', f'![{title}]({name})', '']
    if results['contact_lambda']:
        lines += ['| lambda (contacts of Sec. 4, rigid and box) | error vs world (%) | '
                  'spread (% of mean) |', '| --- | --- | --- |']
        lines += [f'| {k} | {_fmt(v["error_pct"], 2)} | {_fmt(v["spread_pct"], 2)} |'
                  for k, v in results['contact_lambda'].items()] + ['']

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    styles = {'box': '-', 'rigid': '--', 'rocks': '-', 'sand': '--'}
    for row, pair, fig_no in ((0, ('box', 'rigid'), 10), (1, ('rocks', 'sand'), 11)):
        for col, (key, unit) in enumerate((('ks', 'stiffness k (N/m)'),
                                           ('bs', 'damping b (N s/m)'))):
            ax = axes[row, col]
            for i, name in enumerate(pair):
                x, bell, centres, counts = scaled_bell(g[name][key])
                if len(x):
                    width = (centres[1] - centres[0]) if len(centres) > 1 else 1.0
                    ax.bar(centres, counts, width=width, alpha=0.25, color=f'C{i}')
                    ax.plot(x, bell, styles[name], color=f'C{i}', label=name)
            ax.set_xlabel(unit)
            ax.set_ylabel('contacts')
            ax.set_title(f'Fig. {fig_no}')
            if ax.get_legend_handles_labels()[0]:
                ax.legend()
    fig.tight_layout()
    fig.savefig(out / 'fig10_11_distributions.png', dpi=110)
    plt.close(fig)
    lines += ['## Figs. 10-11: distributions of the estimates, eq. (20) scaled bells', '',
              "The normal density of each ground's estimates scaled by eq. (20) "
              '(G = f sum(n) / sum(f) over the histogram bins) over the histogram itself; '
              'box and rocks continuous, rigid and sand dashed.', '',
              '![Figs. 10-11](fig10_11_distributions.png)', '']

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    lines += ['## Figs. 12-13: convergence', '',
              'The paper reads convergence off the averaged traces of 1/k and b/k (about '
              '0.3 s on sand, 0.15 s on rigid ground) and states no band. The estimator '
              'reports per contact the time k enters and stays within +/-5 % of its '
              'lift-off value; beside it the same with +/-1 %, and the time the averaged '
              '1/k trace stays within 1 % of its end value.', '']
    for ax, name, fig_no in zip(axes, ('sand', 'rigid'), (12, 13), strict=True):
        tr = results['traces'][name]
        ax.plot(tr['t'], tr['inv_k'], 'C0--', label='1/k (m/N), left axis')
        ax.set_ylabel('1/k (m/N)')
        right = ax.twinx()
        right.plot(tr['t'], tr['b_over_k'], 'C1-', label='b/k (s), right axis')
        right.set_ylabel('b/k (s)')
        ax.set_xlabel('time since touchdown (s)')
        ax.set_title(f'Fig. {fig_no}: {name}, mean over the contacts')
        ax.legend(handles=ax.get_lines() + right.get_lines(), loc='lower right')
        ax.grid(True, alpha=0.3)
        lines += [f'- Fig. {fig_no}: ' + text.convergence_text(name, g[name],
                                                               tr['convergence_1pct_s'])]
    fig.tight_layout()
    fig.savefig(out / 'fig12_13_traces.png', dpi=110)
    plt.close(fig)
    lines += ['', '![Figs. 12-13](fig12_13_traces.png)', '']
    lines += _world_section(world)
    return lines


def _world_section(world: str) -> list[str]:
    """Return the report's description of the simulated world (its parameters, not results)."""
    w = WORLDS[world]
    lines = ['## The simulated world', '',
             f'World `{w.name}` (`hade_impedance.world.WorldConfig`; see docs/hade_impedance.md '
             'for why each value):', '', '| effect | value |', '| --- | --- |']
    lines += [f'| {name} | {getattr(w, name)} |' for name in w.__dataclass_fields__
              if name != 'name']
    side = ('motor side: the displacement spans the SEA springs too' if w.is_ideal else
            'joint side (motor less SEA deflection): the displacement spans ankle, sole and '
            'ground')
    lines.append(f'| hip and knee encoders | {side} |')
    for name in GROUND_NAMES:
        gr = ground_named(name, w)
        if gr.kind == 'kelvin_voigt':
            lines.append(f'| ground {name} | Kelvin-Voigt k {gr.stiffness:.0f} N/m, b '
                         f'{gr.damping:g} N s/m |')
        if gr.kind == 'hunt_crossley':
            lines.append(f'| ground {name} | Hunt-Crossley k {gr.stiffness:g} N/m^{gr.exponent:g}'
                         f', alpha {gr.damping:g} s/m, plastic share {gr.plastic_ratio:g}, '
                         f'step-to-step log-std {gr.variability:g} |')
    return lines + ['']


def run(args: argparse.Namespace) -> int:
    """Run the reproduction; return the exit status."""
    t_start = time.perf_counter()
    as_json = getattr(args, 'format', 'markdown') == 'json'
    if not hasattr(args, 'world'):
        args.world = 'realistic'

    def progress(msg: str) -> None:
        print(f'[{time.perf_counter() - t_start:6.1f} s] {msg}',
              file=sys.stderr if as_json else sys.stdout, flush=True)

    results = collect(args, progress)
    if as_json:
        print(json.dumps(to_json(results), indent=1, allow_nan=False))
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = 'legged-terrain reproduce hade' + (' --quick' if results['quick'] else '') + \
        (f' --world {results["world"]}' if results['world'] != 'realistic' else '')
    lines = render(results, out, command)
    (out / 'report.md').write_text('\n'.join(lines) + '\n', encoding='utf-8')
    progress(f'wrote {out / "report.md"} and 4 plots')
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the reproduction as a script."""
    parser = argparse.ArgumentParser(prog='python -m hade_impedance.reproduce',
                                     description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


__all__ = ['add_arguments', 'collect', 'findings', 'ground_stats', 'hade_config', 'main',
           'run_experiment', 'contact_lambda_stats',
           'mean_trace', 'render', 'run', 'scaled_bell', 'to_json']

if __name__ == '__main__':
    sys.exit(main())
