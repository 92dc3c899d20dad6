"""Contact detection and impedance on synthetic real-sensor sessions; nothing is asserted.

    python benchmarks/contact_benchmark.py [--seeds N] [--first-seed S] [--duration-s D]

Sessions from ``hade_impedance.foot_force_traces`` (unknown, drifting in-air reading in raw
counts, a 500 Hz stream held at 50 Hz, taps after standing, bounces, trot stances of
0.3-0.45 s, three surfaces, four feet or a single foot), by default at seeds 5-14, which were
not used while developing the detector (0-4 were; the tests use 101-104). Each foot runs through
its own ``ContactDetector`` with the defaults of ``mode: adaptive`` (what a robot whose in-air
reading is unknown uses), then for comparison with HADE's documented setting for such a sensor
(``mode: fig2``, ``offset_known: false``) and with FROG-I's (``offset_known: true``, 0 in the
air). Printed per seed and overall: recall, precision (targets >= 0.98), touchdown error against
the true start of the force (median, 95th percentile, max of |error|, share within 10 ms;
target 10 ms), the same against the start of the rise the held signal shows
(``FootTrace.touchdown_visible_s``: the true touchdown, or the landing after a bounce when every
held value missed the impact), how many contacts the sensor hid that way and how many of them
by more than 10 ms (above 5 % of the contacts, no detector dating on the signal can reach a
p95 of 10 ms against the true touchdown), lift-off error, and the detector's samples/s on one
core; then the same defaults on 500 Hz and 2 kHz streams without hold and 2 kHz held at 50 Hz.

Then the impedance of the same sessions: each foot's force and the planar extension of the
generic quadruped's thigh and calf (``leg_joint_angles``: the body level, the foot sinking into
its surface's Kelvin-Voigt ground, whose k and b are the truth) through the impedance
estimator's core (``LegIdentifier``, adaptive detection), in the paper's two-parameter form
and with an offset regressor, with the force held at 50 Hz and not held. Printed per surface:
contacts, FINAL estimates, their median k and b against the truth, the IQR of k, and how many
FINAL estimates are off by more than 25 %.
"""

import argparse
import math
import time

import numpy as np
import perfpage

from hade_impedance.contact import EV_LIFTOFF, EV_TOUCHDOWN, ContactConfig, ContactDetector
from hade_impedance.displacement import PlanarLegModel
from hade_impedance.foot_force_traces import (
    LINK_LENGTHS_M,
    QUADRUPED_LEGS,
    ContactScore,
    FootTrace,
    SessionConfig,
    leg_joint_angles,
    make_session,
    score_contacts,
)
from hade_impedance.foot_force_traces import SURFACES as GROUNDS
from hade_impedance.identification import STATUS_FINAL, IdentificationConfig, LegIdentifier

SURFACES = ('stiff', 'soft', 'damped')
ADAPTIVE = ContactConfig(mode='adaptive')
BASELINES = {
    'fig2, offset_known false': ContactConfig(initial_phase='auto'),
    'fig2, offset_known true (0)': ContactConfig(initial_phase='auto', offset_known=True,
                                                 min_threshold_n=100.0, settle_s=0.05,
                                                 steady_window_s=0.1),
}


def run_trace(trace: FootTrace, config: ContactConfig) -> tuple[ContactScore, float]:
    """Return the score of one foot's detection and the detector's time, s."""
    det = ContactDetector(config)
    td: list[float] = []
    lo: list[float] = []
    times = trace.t_s.tolist()
    values = trace.counts.tolist()
    start = time.perf_counter()
    for t, v in zip(times, values, strict=True):
        ev = det.step(t, v)
        if ev == EV_TOUCHDOWN:
            td.append(det.touchdown_t)
            lo.append(math.nan)
        elif ev == EV_LIFTOFF and td:
            lo[-1] = det.liftoff_t
    elapsed = time.perf_counter() - start
    return score_contacts(trace.touchdown_s, trace.liftoff_s, np.array(td), np.array(lo),
                          true_seen_s=trace.touchdown_visible_s), elapsed


LEG = PlanarLegModel(joints=('thigh', 'calf'), link_lengths_m=LINK_LENGTHS_M)
"""The generic quadruped's sagittal chain (robots/generic_quadruped.yaml)."""


def identify_trace(trace: FootTrace, surface: str,
                   offset: bool) -> list[tuple[int, float, float]]:
    """Return (status, k, b) of each contact the impedance estimator finds in one foot's trace.

    The displacement is the leg's planar extension from ``leg_joint_angles`` (the body level,
    the foot sinking into the surface's ground), the angles rounded to 1e-5 rad as the sample
    bag stores them; the force is the held raw stream in newtons; adaptive contact detection.
    """
    positions, _ = leg_joint_angles(trace, surface)
    d = LEG.evaluate_array(np.round(positions[:, 1:], 5))
    ident = LegIdentifier(IdentificationConfig(contact=ADAPTIVE, offset_regressor=offset))
    ident.push_arrays(trace.t_s, trace.counts / SessionConfig().counts_per_n, d)
    ident.finish()
    return [(e.status, e.stiffness, e.damping) for e in ident.results]


def impedance_line(name: str, surface: str, rows: list[tuple[int, float, float]]) -> str:
    """Return one printed line of the impedance identified on one surface's sessions."""
    ground = GROUNDS[surface]
    truth_k, truth_b = ground.stiffness_n_per_m, ground.damping_n_s_per_m
    k = np.array([r[1] for r in rows if r[0] == STATUS_FINAL])
    b = np.array([r[2] for r in rows if r[0] == STATUS_FINAL])
    share = 100 * len(k) / max(len(rows), 1)
    head = f'{name}: {len(rows):4d} contacts, FINAL {len(k):4d} ({share:3.0f} %)'
    if not len(k):
        return head
    off = int(np.sum(np.abs(k / truth_k - 1.0) > 0.25))
    k_error = 100 * (np.median(k) / truth_k - 1)
    b_error = 100 * (np.median(b) / truth_b - 1)
    return (f'{head}; k median {np.median(k):7.0f} N/m ({k_error:+5.1f} %), IQR '
            f'{np.percentile(k, 25):6.0f}-{np.percentile(k, 75):6.0f}, FINAL off by > 25 %: '
            f'{off:3d} ({100 * off / len(k):3.0f} %); b median {np.median(b):6.1f} N s/m '
            f'({b_error:+5.1f} %)')


def line(name: str, score: ContactScore, hold_s: float | None) -> str:
    """Return one printed line of figures."""
    e = np.abs(score.touchdown_errors_s) * 1e3
    lo = np.abs(score.liftoff_errors_s) * 1e3
    if not len(e):
        return (f'{name}: {score.true_contacts} true, {score.detected} detected, 0 matched: '
                f'recall 0.000, precision {score.precision:.3f}')
    seen = ''
    if hold_s is not None:
        v = np.abs(score.seen_errors_s) * 1e3
        hidden = score.touchdown_errors_s - score.seen_errors_s
        seen = (f'; against the rise shown: median {np.median(v):4.1f} ms, p95 '
                f'{np.percentile(v, 95):4.1f}, max {v.max():5.1f}, '
                f'{np.mean(v <= 10.0) * 100:5.1f} % within 10 ms; hidden by a bounce '
                f'{int(np.sum(hidden > 1e-6))} ({int(np.sum(hidden > 0.01))} by > 10 ms)')
    return (f'{name}: {score.true_contacts:4d} true, {score.detected:4d} detected; '
            f'recall {score.recall:.3f}, precision {score.precision:.3f}; touchdown |error| '
            f'median {np.median(e):4.1f} ms, p95 {np.percentile(e, 95):4.1f}, max {e.max():5.1f}, '
            f'{np.mean(e <= 10.0) * 100:5.1f} % within 10 ms{seen}; lift-off |error| median '
            f'{np.median(lo):4.1f} ms, p95 {np.percentile(lo, 95):4.1f}, max {lo.max():5.1f}')


def main() -> int:
    """Run the sessions and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=10)
    parser.add_argument('--first-seed', type=int, default=5)
    parser.add_argument('--duration-s', type=float, default=15.0)
    args = parser.parse_args()
    hold_s = 1.0 / SessionConfig().hold_hz
    print(f'== adaptive mode defaults: {args.seeds} sessions of {args.duration_s:.0f} s, '
          f'500 Hz held at 50 Hz, counts (10 per N), seeds {args.first_seed}-'
          f'{args.first_seed + args.seeds - 1}; a match is a detected touchdown within 50 ms')
    total: ContactScore | None = None
    baseline: dict[str, ContactScore | None] = dict.fromkeys(BASELINES)
    samples = 0
    spent = 0.0
    for index in range(args.seeds):
        seed = args.first_seed + index
        surface = SURFACES[index % 3]
        legs = ('FR',) if index % 4 == 3 else QUADRUPED_LEGS
        session = make_session(seed, SessionConfig(surface=surface, legs=legs,
                                                   duration_s=args.duration_s))
        score: ContactScore | None = None
        for trace in session.values():
            s, elapsed = run_trace(trace, ADAPTIVE)
            samples += len(trace.t_s)
            spent += elapsed
            score = s if score is None else score + s
            for name, config in BASELINES.items():
                b, _ = run_trace(trace, config)
                baseline[name] = b if baseline[name] is None else baseline[name] + b
        assert score is not None
        total = score if total is None else total + score
        kind = 'single foot' if len(legs) == 1 else 'four feet  '
        print(line(f'seed {seed} {surface:6s} {kind}', score, hold_s))
    assert total is not None
    print(line('overall                    ', total, hold_s))
    errors = np.abs(total.touchdown_errors_s)
    shown = np.abs(total.seen_errors_s)
    late = total.touchdown_errors_s - total.seen_errors_s
    hidden_share = float(np.mean(late > 0.01))
    verdict = {True: 'met', False: 'NOT met'}
    print(f'targets: recall >= 0.98 {verdict[total.recall >= 0.98]}, precision >= 0.98 '
          f'{verdict[total.precision >= 0.98]}, touchdown within 10 ms of the true one: median '
          f'{verdict[bool(np.median(errors) <= 0.01)]}, p95 '
          f'{verdict[bool(np.percentile(errors, 95) <= 0.01)]}; of the rise shown: median '
          f'{verdict[bool(np.median(shown) <= 0.01)]}, p95 '
          f'{verdict[bool(np.percentile(shown, 95) <= 0.01)]}')
    reach = 'reachable' if hidden_share <= 0.05 else 'not reachable'
    print(f'the sensor hid {hidden_share * 100:.1f} % of the impacts by more than 10 ms (they '
          f'bounced between two held values): a p95 of 10 ms against the true touchdown is '
          f'{reach} by dating what the held signal shows')
    print(f'adaptive detector, one core: {samples / spent:,.0f} samples/s')
    print('== the same defaults on other streams (the first three sessions)')
    for rate_hz, hold_hz in ((500.0, 0.0), (2000.0, 0.0), (2000.0, 50.0)):
        other: ContactScore | None = None
        for index in range(min(3, args.seeds)):
            session = make_session(args.first_seed + index, SessionConfig(
                surface=SURFACES[index % 3], duration_s=args.duration_s, rate_hz=rate_hz,
                hold_hz=hold_hz))
            for trace in session.values():
                s, _ = run_trace(trace, ADAPTIVE)
                other = s if other is None else other + s
        assert other is not None
        held = f'held at {hold_hz:.0f} Hz' if hold_hz else 'no hold'
        print(line(f'{rate_hz:6.0f} Hz, {held:15s}', other, 1.0 / hold_hz if hold_hz else None))
    print('== the same sessions with the fig2 mode (HADE) and the settings documented before')
    for name, score in baseline.items():
        assert score is not None
        print(line(f'{name:27s}', score, hold_s))
    print("== impedance of the same sessions: the impedance estimator's defaults (adaptive "
          'contact detection, 200 Hz, lambda 0.996) on the force and the planar extension of '
          "the generic quadruped's thigh and calf, the body level and each foot sinking into "
          "its surface's Kelvin-Voigt ground (foot_force_traces.leg_joint_angles); the paper's "
          'form and with an offset regressor; the force held at 50 Hz as above, and not held')
    for hold_hz in (SessionConfig().hold_hz, 0.0):
        for offset in (False, True):
            rows: dict[str, list[tuple[int, float, float]]] = {name: [] for name in SURFACES}
            for index in range(args.seeds):
                surface = SURFACES[index % 3]
                legs = ('FR',) if index % 4 == 3 else QUADRUPED_LEGS
                session = make_session(args.first_seed + index, SessionConfig(
                    surface=surface, legs=legs, duration_s=args.duration_s, hold_hz=hold_hz))
                for trace in session.values():
                    rows[surface] += identify_trace(trace, surface, offset)
            held = f'held at {hold_hz:.0f} Hz' if hold_hz else 'not held'
            form = 'offset' if offset else 'paper '
            for surface in SURFACES:
                ground = GROUNDS[surface]
                name = (f'{surface:6s} (k {ground.stiffness_n_per_m:5.0f}, b '
                        f'{ground.damping_n_s_per_m:3.0f}), {held:13s}, {form}')
                print(impedance_line(name, surface, rows[surface]))
    return 0


if __name__ == '__main__':
    with perfpage.recorded('contact', 'Contact detection (`benchmarks/contact_benchmark.py`)'):
        raise SystemExit(main())
