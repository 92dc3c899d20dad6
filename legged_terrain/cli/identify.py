"""``legged-terrain identify``: identify the ground-robot impedance of each contact in a CSV."""

import argparse
import sys
from typing import Any

from hade_impedance import contact_model
from hade_impedance.contact import ContactConfig
from hade_impedance.errors import HadeImpedanceError
from hade_impedance.identification import IdentificationConfig
from legged_terrain.cli.checks import CliError, bounded_float, refuse_overwrite

FINITE = bounded_float()
"""argparse type of the numeric options: any finite number (the ranges are the core's)."""


def register(subparsers: Any) -> None:
    """Add the ``identify`` subcommand to the ``legged-terrain`` command line."""
    p = subparsers.add_parser(
        'identify', help='identify stiffness and damping per contact from a CSV file',
        description='Identify the combined ground-robot impedance F = k*delta + b*delta_dot '
                    'of every contact in a recording (HADE paper method: contact detection, '
                    'resampling, RLS with forgetting in U-D form). INPUT is a CSV with a header '
                    'row and at least the columns t (s), force (N, positive pressing into the '
                    'ground) and delta (m, positive into the ground), optionally delta_dot '
                    '(m/s). Prints one record per detected contact, with its status: final; '
                    'truncated (cut by the end of the data: the estimate of the part seen); '
                    'unreliable (it failed a check: saturated force, stuck displacement, '
                    'normalized error above 0.5, k <= 0, b < 0, unknown std, implausible k, delta '
                    'moving over more than 0.5 m; '
                    'the reason says which; never converged); rejected (no estimate). A '
                    'contact seen but not identified (a leg taken as standing at the start that '
                    'was in the air) is counted and explained on standard error.')
    p.add_argument('input', metavar='INPUT.csv', help='the recording')
    p.add_argument('--rate', type=FINITE, default=200.0, metavar='HZ',
                   help='identification rate, Hz (default 200)')
    p.add_argument('--forgetting-factor', type=FINITE, default=0.996, metavar='L',
                   help='RLS forgetting factor lambda in (0, 1] (default 0.996)')
    p.add_argument('--format', choices=('csv', 'json'), default='csv',
                   help='output format (default csv)')
    p.add_argument('--model-form', choices=contact_model.FORMS,
                   default=contact_model.DEFAULT_FORM,
                   help='regression form of eqs. (9)-(11) (default displacement, eqs. 5-7)')
    p.add_argument('--algorithm', choices=('ud', 'covariance'), default='ud',
                   help='RLS implementation (default ud: Bierman U-D factorization)')
    p.add_argument('--resample', choices=('mean', 'decimate'), default='mean',
                   help='how the input is brought to the identification rate (default mean)')
    p.add_argument('--threshold', type=FINITE, default=None, metavar='N',
                   help='lower bound of the touchdown force threshold, N (default: 2 %% of '
                        'the large forces of the file, at most 2 N)')
    p.add_argument('--debounce', type=int, default=3, metavar='SAMPLES',
                   help='samples needed to confirm touchdown or lift-off (default 3)')
    p.add_argument('--initial-phase', choices=('auto', 'contact', 'swing'), default='auto',
                   help='leg state at the start of the data (default auto)')
    p.add_argument('--delta-reference', choices=('data', 'touchdown'), default='data',
                   help="'data': delta is used as given; 'touchdown': delta is measured from "
                        'its value at each touchdown (default data)')
    p.add_argument('--warm-start', action='store_true',
                   help="start each contact from the previous contact's estimate")
    p.add_argument('--convergence-band', type=FINITE, default=0.05, metavar='FRACTION',
                   help='relative band around the final stiffness for convergence (0.05)')
    p.add_argument('--output', '-o', default='-', metavar='FILE',
                   help='write the records here instead of standard output')
    p.set_defaults(func=run_identify)


def build_config(args: argparse.Namespace, threshold_n: float = 2.0) -> IdentificationConfig:
    """Return the identification configuration of the parsed arguments."""
    threshold = args.threshold if args.threshold is not None else threshold_n
    contact = ContactConfig(initial_phase=args.initial_phase, min_threshold_n=threshold,
                            debounce_samples=args.debounce)
    return IdentificationConfig(
        rate_hz=args.rate, forgetting_factor=args.forgetting_factor,
        model_form=args.model_form, algorithm=args.algorithm, resample=args.resample,
        warm_start=args.warm_start, convergence_band=args.convergence_band,
        rereference=args.delta_reference == 'touchdown', contact=contact)


def run_identify(args: argparse.Namespace) -> int:
    """Run ``identify``; return 0 on success, 2 on invalid input or parameters."""
    from hade_impedance import offline

    try:
        refuse_overwrite([('--output', args.output)], [args.input])
    except CliError as error:
        print(f'legged-terrain identify: error: {error}', file=sys.stderr)
        return 2
    try:
        build_config(args)     # invalid parameters are reported before reading the file
        data = offline.read_contact_csv(args.input)
        config = build_config(args, offline.auto_threshold_n(data.force))
        result = offline.identify(data, config)
        text = offline.format_records(result.estimates, args.format)
    except HadeImpedanceError as error:
        print(f'legged-terrain identify: error: {error}', file=sys.stderr)
        return 2
    if args.output == '-':
        sys.stdout.write(text)
    else:
        try:
            with open(args.output, 'w', encoding='utf-8') as stream:
                stream.write(text)
        except OSError as error:
            print(f'legged-terrain identify: error: cannot write {args.output}: '
                  f'{error.strerror}', file=sys.stderr)
            return 2
    by_status = result.status_counts()
    summary = f'{result.samples} samples, {len(result.estimates)} contacts'
    if by_status:
        summary += ' (' + ', '.join(f'{n} {name}' for name, n in by_status.items()) + ')'
    if result.dropped:
        summary += '; dropped: ' + ', '.join(f'{k}={v}' for k, v in sorted(result.dropped.items()))
    lost = result.not_identified
    if lost:
        summary += '; not identified: ' + ', '.join(f'{k}={v}' for k, v in sorted(lost.items()))
    print(f'legged-terrain identify: {summary}', file=sys.stderr)
    if lost.get('started_in_air'):
        print('legged-terrain identify: note: the first contact was not identified '
              '(started_in_air): the force at the start was above the touchdown threshold, so '
              'the leg was taken as standing on the ground, but it came back there, steady, '
              'after a contact: the leg was in the air (a force offset in the air?) and that '
              'contact ended before its in-air force was known. If the leg was in the air at '
              'the start, rerun with --initial-phase swing', file=sys.stderr)
    if lost.get('offset_relearned'):
        print('legged-terrain identify: note: the in-air force offset was learned again '
              f"{lost['offset_relearned']} time(s) (offset_relearned: the force stayed, steady, "
              'far below it: it had been learned with the foot on the ground); contacts before '
              'may not have been detected', file=sys.stderr)
    data_hz = data_rate_hz(data.t)
    if data_hz < 0.99 * args.rate:
        print(f"legged-terrain identify: note: --rate {args.rate:g} Hz is above the data's "
              f'{data_hz:.4g} Hz: every input sample was used, at the data rate', file=sys.stderr)
    if not result.estimates:
        print('legged-terrain identify: no contact detected (the foot never touched down '
              'after being in the air, or never left the ground)', file=sys.stderr)
    return 0


def data_rate_hz(t) -> float:
    """Return the rate of sample times ``t`` (s), from their median step (inf with < 2)."""
    import numpy as np

    steps = np.diff(np.asarray(t, dtype=float))
    steps = steps[steps > 0.0]
    return float(1.0 / np.median(steps)) if len(steps) else float('inf')


__all__ = ['build_config', 'data_rate_hz', 'register', 'run_identify']
