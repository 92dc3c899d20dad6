"""Event-driven identification of the combined ground-robot impedance, one leg (Figs. 1-2).

:class:`LegIdentifier` takes the control-loop stream (time s, raw foot force N, displacement d m
from a :class:`~hade_impedance.displacement.DisplacementModel`, optionally the displacement rate)
sample by sample, runs the :class:`~hade_impedance.contact.ContactDetector` on the same samples
(sample-exact gating), and for each contact:

1. **Reference** ("compute COM position", Fig. 2): ``delta = d - d(touchdown)``, the touchdown
   being dated back to the last sample of zero force; the force offset learned in the air is
   removed from the force.
2. **Resampling** to the identification rate (Sec. 4.1, 200 Hz default) on a grid that starts
   at the touchdown: ``'mean'`` averages the control samples of each bin (an anti-alias boxcar
   that also averages the encoder quantization), ``'decimate'`` keeps the first sample of each
   bin (plain down-sampling). When the input is slower than the identification rate, every
   input sample is used.
3. **Displacement rate**: unless given, estimated from consecutive resampled points as
   ``delta_dot = (delta_k - delta_(k-1)) / (t_k - t_(k-1))`` and paired with the midpoint values
   ``F = (F_k + F_(k-1))/2``, ``delta = (delta_k + delta_(k-1))/2``, so that the three signals
   of a regression sample refer to the same instant (a backward difference paired with
   ``delta_k`` would lag by half a sample and bias b).
4. **RLS** (U-D by default, eqs. 2-4) on the chosen form of eqs. (9)-(11); reset at each
   touchdown (idle state of Fig. 1) or, with ``warm_start``, keeping the previous contact's
   estimate with a fresh covariance.
5. **Lift-off**: a FINAL estimate (k, b, their standard deviations from ``sigma^2 P``, the
   normalized error of eq. 18 over the a-priori residuals of the contact, the convergence time)
   or REJECTED with a reason.

Convergence: the stiffness estimate has converged once it enters a band of
``+/- convergence_band`` around its final value and stays in it until lift-off (at least
``convergence_min_points`` points); the convergence time is counted from the touchdown. During
contact the provisional test uses the current value instead of the final one and requires the
estimate to have stayed in the band for ``convergence_hold_s``.

Compiled kernel
---------------
The per-sample pipeline above (the detector step, the touchdown ring, the lift-off run held
back, the bins, the regression row, the RLS update, the trailing convergence run, the records
of the estimates) is one numba function, ``_push`` (``@njit(cache=True)``, no fastmath), the
single implementation. It calls the detector's kernel
(:func:`hade_impedance.contact.contact_step`) and the RLS kernel
(:func:`hade_impedance.rls.rls_update2`) on the state arrays of ``detector`` and ``rls``, and
works on the identifier's own arrays: ``_fs`` / ``_ist`` (float and integer slots ``P_*``,
``F_*``, ``K_*``, ``I_*``; counters with the order of their first count, from which the
``counts`` and ``rls_counts`` Counters are built), ``_smp`` (the ring of the last ``RING``
samples, a deque before, then the pending lift-off run), ``_pts`` (per point of the contact:
its time, the two monotonic stacks of :class:`TrailingRun`, the ``StepTrace`` columns with
``keep_trace``; grown on demand up to ``max_points`` rows) and ``_rec`` (one record per
estimate: the kernel computes every number, Python formats the reason, builds the
:class:`Estimate` and its standard deviations with :func:`contact_model.kb_std`, as before).

- :meth:`LegIdentifier.push` (the live ``impedance_estimator`` node): ``push_kernel``, one call
  per sample; the estimates go to ``provisional`` and ``results``.
- :meth:`LegIdentifier.push_many` (offline processing): ``push_many_kernel``, one compiled loop
  over a batch, returning an :class:`IdentBatch`: the code of every sample and the estimates as
  ``(sample_index, estimate, is_result)`` in the order ``push`` would have produced them.
  ``push_arrays`` is ``push_many`` with the estimates appended to the lists.

Every floating-point operation is that of the Python version it replaced, in the same order.
The pure-Python version is kept as ``test/hade_impedance/reference_identification.py``;
``test/hade_impedance/test_identification_kernel.py`` runs both over many streams (the sample
bags, random and hand-made contacts, every configuration variant, NaN, stamps not increasing,
input gaps, touchdown at the first samples, warm start) and compares every code, every
estimate, the counters and the state bit for bit, per sample and in batches cut anywhere
(mid-contact, mid-lift-off run).
"""

from collections import Counter
from dataclasses import dataclass, field
import hashlib
import math
from pathlib import Path
from typing import NamedTuple

from numba import njit, types
import numpy as np
import numpy.typing as npt

from hade_impedance import contact_model
from hade_impedance.contact import (
    EV_LIFTOFF,
    EV_NON_FINITE,
    EV_NOT_INCREASING,
    EV_TOUCHDOWN,
    EV_WINDOW_FULL,
    ContactConfig,
    ContactDetector,
    contact_step,
)
from hade_impedance.contact import F_LIFTOFF_T as D_LIFTOFF_T
from hade_impedance.contact import F_OFFSET as D_OFFSET
from hade_impedance.contact import I_LIFTOFF_PENDING as D_LIFTOFF_PENDING
from hade_impedance.contact import I_STEP_INDEX as D_STEP_INDEX
from hade_impedance.contact import I_TOUCHDOWN_BACK as D_TOUCHDOWN_BACK
from hade_impedance.errors import ConfigError, InputFormatError
from hade_impedance.rls import (
    KIND_COVARIANCE,
    KIND_UD,
    OUTCOMES,
    R_UPDATED,
    CovarianceRls,
    RlsConfig,
    UdRls,
    count_event,
    counter_of,
    rls_reset,
    rls_update2,
)

FloatArray = npt.NDArray[np.float64]

STATUS_IDENTIFYING = 0
STATUS_FINAL = 1
STATUS_REJECTED = 2
STATUS_NAMES = {0: 'identifying', 1: 'final', 2: 'rejected'}


@dataclass(frozen=True)
class IdentificationConfig:
    """Parameters of the identification of one leg.

    Attributes:
        rate_hz: identification rate, Hz (> 0; 200 in the paper).
        forgetting_factor: RLS lambda in (0, 1] (0.996 in the paper).
        model_form: regression form, one of contact_model.FORMS.
        algorithm: 'ud' (Bierman, the paper's) or 'covariance'.
        resample: 'mean' or 'decimate'.
        warm_start: keep the previous contact's estimate at touchdown (reset P only).
        initial_variance: diagonal of P0 (> 0).
        convergence_band: relative half-width of the convergence band, in (0, 1).
        convergence_hold_s: time in band for provisional convergence during contact, s (>= 0).
        convergence_min_points: points in band needed at lift-off (>= 1).
        min_samples: fewest regression samples for a FINAL estimate (>= 2).
        min_contact_s: shortest contact for a FINAL estimate, s (>= 0).
        max_points: longest contact kept, in identification samples (>= 10).
        max_gap_factor: a step between input samples longer than this many nominal sample
            periods is a gap (lost input) (> 1).
        max_gap_share: a contact with a gap at its touchdown, or with more than this share of
            its duration in gaps, is REJECTED ('input gap'): the touchdown reference or the
            regression would be wrong, and a wrong estimate must never pass silently, [0, 1].
        rereference: measure delta from its value at touchdown (True: d is a displacement-model
            output with an arbitrary zero, as on HADE); False: take the input as delta itself.
        keep_trace: keep per-contact histories (time, theta, k, b, phi, y) in the results.
        emit_provisional: produce an IDENTIFYING estimate at every identification sample.
        contact: contact detector parameters.
    """

    rate_hz: float = 200.0
    forgetting_factor: float = 0.996
    model_form: str = contact_model.DEFAULT_FORM
    algorithm: str = 'ud'
    resample: str = 'mean'
    warm_start: bool = False
    initial_variance: float = 1e6
    convergence_band: float = 0.05
    convergence_hold_s: float = 0.05
    convergence_min_points: int = 3
    min_samples: int = 5
    min_contact_s: float = 0.02
    max_points: int = 100_000
    rereference: bool = True
    max_gap_factor: float = 4.0
    max_gap_share: float = 0.1
    keep_trace: bool = False
    emit_provisional: bool = False
    contact: ContactConfig = field(default_factory=ContactConfig)

    def __post_init__(self) -> None:
        """Validate the ranges."""
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0.0):
            raise ConfigError(f'identification rate must be > 0 Hz, got {self.rate_hz}')
        lam = self.forgetting_factor
        if not (math.isfinite(lam) and 0.0 < lam <= 1.0):
            raise ConfigError(f'forgetting factor must be in (0, 1], got {lam}')
        contact_model.check_form(self.model_form)
        if self.algorithm not in ('ud', 'covariance'):
            raise ConfigError(f"algorithm must be 'ud' or 'covariance', got {self.algorithm!r}")
        if self.resample not in ('mean', 'decimate'):
            raise ConfigError(f"resample must be 'mean' or 'decimate', got {self.resample!r}")
        if not (0.0 < self.convergence_band < 1.0):
            raise ConfigError(f'convergence_band must be in (0, 1), got {self.convergence_band}')
        if not self.convergence_hold_s >= 0.0:
            raise ConfigError(f'convergence_hold_s must be >= 0, got {self.convergence_hold_s}')
        if self.convergence_min_points < 1:
            raise ConfigError('convergence_min_points must be >= 1')
        if self.min_samples < 2:
            raise ConfigError(f'min_samples must be >= 2, got {self.min_samples}')
        if not self.min_contact_s >= 0.0:
            raise ConfigError(f'min_contact_s must be >= 0, got {self.min_contact_s}')
        if not self.max_gap_factor > 1.0 or not 0.0 <= self.max_gap_share <= 1.0:
            raise ConfigError('max_gap_factor must be > 1 and max_gap_share in [0, 1]')
        if self.max_points < 10:
            raise ConfigError(f'max_points must be >= 10, got {self.max_points}')
        RlsConfig(forgetting_factor=lam, initial_variance=self.initial_variance)

    def rls_config(self, theta0: tuple[float, ...] = ()) -> RlsConfig:
        """Return the RLS configuration."""
        return RlsConfig(n_params=2, forgetting_factor=self.forgetting_factor,
                         initial_variance=self.initial_variance, initial_theta=theta0)


@dataclass(frozen=True)
class StepTrace:
    """Histories of one contact at the identification rate (shapes (M,) or (M, 2))."""

    t: FloatArray
    theta: FloatArray
    stiffness: FloatArray
    damping: FloatArray
    phi: FloatArray
    y: FloatArray
    force: FloatArray
    delta: FloatArray
    delta_dot: FloatArray


@dataclass(frozen=True)
class Estimate:
    """Impedance estimate of one contact (provisional or final). SI units.

    ``status`` is one of STATUS_IDENTIFYING, STATUS_FINAL, STATUS_REJECTED.
    ``normalized_error`` is eq. (18) over the a-priori (one-step prediction) residuals of the
    contact, ``mean_square_error`` their mean square (in the output unit of the form, squared).
    """

    leg: str
    step: int
    status: int
    reason: str
    t_start: float
    t_end: float
    stiffness: float
    damping: float
    stiffness_std: float
    damping_std: float
    normalized_error: float
    converged: bool
    convergence_time: float
    n_samples: int
    model_form: str
    theta: tuple[float, float]
    mean_square_error: float = math.nan
    trace: StepTrace | None = None

    @property
    def duration(self) -> float:
        """Return the contact duration so far, s."""
        return self.t_end - self.t_start

    def as_record(self) -> dict[str, object]:
        """Return a flat dict of the estimate (for CSV / JSON)."""
        return {
            'leg': self.leg, 'step': self.step, 'status': STATUS_NAMES[self.status],
            'reason': self.reason, 't_start': self.t_start, 't_end': self.t_end,
            'stiffness': self.stiffness, 'damping': self.damping,
            'stiffness_std': self.stiffness_std, 'damping_std': self.damping_std,
            'normalized_error': self.normalized_error, 'converged': self.converged,
            'convergence_time': self.convergence_time, 'n_samples': self.n_samples,
            'model_form': self.model_form,
        }


def convergence(t: list[float] | FloatArray, k: list[float] | FloatArray, k_ref: float,
                band: float, t_start: float) -> tuple[int, float]:
    """Return ``(points_in_final_run, time)`` of a k history against a band around ``k_ref``.

    The run is the trailing run of points with ``|k - k_ref| <= band * |k_ref|``; ``time`` is
    the time of its first point minus ``t_start`` (NaN when the run is empty).
    """
    if not math.isfinite(k_ref) or len(k) == 0:
        return 0, math.nan
    tol = band * abs(k_ref)
    n = len(k)
    i = n
    while i > 0 and abs(k[i - 1] - k_ref) <= tol:
        i -= 1
    run = n - i
    return run, (t[i] - t_start) if run else math.nan


class TrailingRun:
    """:func:`convergence`'s trailing run, kept as a history grows: O(log n) per query.

    The provisional estimates ask for the run against the newest k after every update; walking
    the history back each time made a contact of n points cost O(n^2) (tens of microseconds per
    estimate after a second of contact, more the longer the foot stands). Two monotonic stacks
    keep the points that no later point exceeds (resp. undercuts); the last point outside the band
    is on one of them, found by bisection with the very test :func:`convergence` uses, so the
    answer is the same to the bit.
    """

    def __init__(self) -> None:
        self._high: list[tuple[float, int]] = []  # values decreasing bottom -> top
        self._low: list[tuple[float, int]] = []   # values increasing bottom -> top
        self._n = 0
        self._after_nan = 0  # a NaN point is outside every band: the run starts after it

    def __len__(self) -> int:
        return self._n

    def append(self, k: float) -> None:
        """Add the newest point of the history."""
        i = self._n
        self._n += 1
        if math.isnan(k):
            self._after_nan = i + 1
            return
        high, low = self._high, self._low
        while high and high[-1][0] <= k:
            high.pop()
        high.append((k, i))
        while low and low[-1][0] >= k:
            low.pop()
        low.append((k, i))

    def start(self, k_ref: float, tol: float) -> int:
        """Return the index of the run's first point (``len(self)`` when the run is empty)."""
        start = self._after_nan
        for stack, above in ((self._high, True), (self._low, False)):
            # Outside the band on this side is monotonic along the stack: a bottom prefix.
            lo, hi = 0, len(stack)
            while lo < hi:
                mid = (lo + hi) // 2
                v = stack[mid][0]
                if (v > k_ref if above else v < k_ref) and abs(v - k_ref) > tol:
                    lo = mid + 1
                else:
                    hi = mid
            if lo:
                start = max(start, stack[lo - 1][1] + 1)
        return start


# -- the compiled per-sample pipeline ------------------------------------------------------------
FORM_CODES = {form: code for code, form in enumerate(contact_model.FORMS)}
_FORM_DISPLACEMENT, _FORM_FORCE, _FORM_VELOCITY = 0, 1, 2
RING = 2048                 # the samples kept for dating a touchdown back (a deque before)
EV_GROW = -4                # kernel only: nothing done, grow the point arrays and pass it again

# fs slots (float64): configuration (P_*), then state (F_*).
(P_PERIOD, P_GAP_FACTOR, P_BAND, P_HOLD, P_MIN_POINTS, P_MIN_SAMPLES, P_MIN_CONTACT,
 P_GAP_SHARE, P_MAX_POINTS, P_TWO,
 F_DT_NOMINAL, F_T_PREV, F_D_REF, F_T0, F_BIN_END, F_BIN_T, F_BIN_F, F_BIN_D, F_BIN_V,
 F_PREV_T, F_PREV_F, F_PREV_D, F_PREV_V, F_SUM_E2, F_SUM_Y2, F_T_LAST, F_GAP_S,
 F_LAST_TH1, F_LAST_TH2, N_FS) = range(30)
# ist slots (int64): configuration (K_*), state (I_*), counters (I_N_*, their first ranks in
# I_FIRST_*, the next rank in I_SEQ; then the same for the RLS outcomes).
(K_FORM, K_KIND, K_MEAN, K_REREFERENCE, K_WARM_START, K_KEEP_TRACE, K_PROVISIONAL,
 K_MARGIN, K_POINTS_LIMIT,
 I_ACTIVE, I_GAP_AT_TOUCHDOWN, I_BIN_N, I_HAS_PREV, I_N_POINTS, I_HAS_LAST_THETA,
 I_RING_HEAD, I_RING_LEN, I_PENDING, I_AFTER_NAN, I_HIGH, I_LOW, I_N_RECORDS, I_RESULTS,
 I_N_COUNT, I_N_FIRST, I_SEQ, I_R_COUNT, I_R_FIRST, I_R_SEQ, N_IS) = (
    *range(23), 23, 27, 31, 32, 36, 40, 41)
# Counters of LegIdentifier.counts, in slot order.
COUNT_NAMES = ('non_finite', 'stamp_not_increasing', 'input_gap', 'contact_too_long')
_C_NON_FINITE, _C_NOT_INCREASING, _C_INPUT_GAP, _C_TOO_LONG = 0, 1, 2, 3
# Columns of the sample rows (ring of the last RING samples, then the pending lift-off run).
_ST, _SF, _SD, _SV = 0, 1, 2, 3
# Columns of the point array: times of the points, the two monotonic stacks of TrailingRun
# (value, index), then with keep_trace the StepTrace histories.
(_PT, _PHV, _PHI, _PLV, _PLI, _PTR_T, _PTR_TH1, _PTR_TH2, _PTR_K, _PTR_B, _PTR_P1, _PTR_P2,
 _PTR_Y, _PTR_F, _PTR_D, _PTR_V) = range(16)
N_POINT_COLUMNS, N_TRACE_POINT_COLUMNS = 5, 16
# Columns of an emission record (an Estimate to build in Python).
(R_SAMPLE, R_IS_RESULT, R_STATUS, R_REASON, R_STEP, R_T_START, R_T_END, R_TH1, R_TH2, R_K,
 R_B, R_K_STD, R_B_STD, R_ERROR, R_CONVERGED, R_T_CONV, R_N_POINTS, R_MSE, R_GAP_S, R_DURATION,
 R_K_RAW, N_RECORD) = range(22)
# Reasons of a rejection (R_REASON); the text is formatted in Python.
(REASON_NONE, REASON_FORCED, REASON_GAP_AT_TOUCHDOWN, REASON_GAPS, REASON_SHORT_S,
 REASON_SHORT_N, REASON_NON_PHYSICAL) = range(7)

_F1 = types.float64[::1]
_I1 = types.int64[::1]
_F2 = types.float64[:, ::1]
_W3 = types.float64[:, :, ::1]
_STATE_TYPES = (_F1, _I1, _W3, _F1, _F1, _I1, _F1, _I1, _F1, _I1, _F2, _F2, _F2)
# The kernels never allocate: numba's reference counting (NRT) of the caller-held arrays, an
# atomic increment and decrement per array argument of every inner call, cost two thirds of
# the sample loop, so the kernels are compiled without it (``_nrt=False``).
_KERNEL = {'cache': True, '_nrt': False}


@njit(**_KERNEL)
def _theta_to_kb(form, t1, t2):
    """Return (k, b) of a parameter vector, as contact_model.theta_to_kb."""
    if form == _FORM_DISPLACEMENT:     # theta = [b/k, 1/k]
        k = 1.0 / t2 if t2 != 0.0 else math.nan
        return k, t1 * k
    if form == _FORM_FORCE:            # theta = [k, b]
        return t1, t2
    b = 1.0 / t1 if t1 != 0.0 else math.nan   # theta = [1/b, k/b]
    return t2 * b, b


@njit(**_KERNEL)
def _run_append(ist, pts, i, k):
    """TrailingRun.append: add point i with stiffness k to the monotonic stacks."""
    if math.isnan(k):
        ist[I_AFTER_NAN] = i + 1
        return
    h = ist[I_HIGH]
    while h and pts[h - 1, _PHV] <= k:
        h -= 1
    pts[h, _PHV] = k
    pts[h, _PHI] = i
    ist[I_HIGH] = h + 1
    lo = ist[I_LOW]
    while lo and pts[lo - 1, _PLV] >= k:
        lo -= 1
    pts[lo, _PLV] = k
    pts[lo, _PLI] = i
    ist[I_LOW] = lo + 1


@njit(**_KERNEL)
def _run_start(ist, pts, k_ref, tol):
    """TrailingRun.start: the index of the run's first point (the point count when empty)."""
    start = ist[I_AFTER_NAN]
    for side in range(2):
        above = side == 0
        col = _PHV if above else _PLV
        lo = 0
        hi = ist[I_HIGH] if above else ist[I_LOW]
        while lo < hi:
            mid = (lo + hi) // 2
            v = pts[mid, col]
            if (v > k_ref if above else v < k_ref) and abs(v - k_ref) > tol:
                lo = mid + 1
            else:
                hi = mid
        if lo:
            first = int(pts[lo - 1, col + 1]) + 1
            if first > start:
                start = first
    return start


@njit(**_KERNEL)
def _square(x, two):
    """Return Python's ``x ** 2`` and whether it did not overflow (OverflowError)."""
    if math.isnan(x):
        return x, True
    if math.isinf(x):
        return abs(x), True
    if x == 0.0:
        return 0.0, True
    x = abs(x)
    if x == 1.0:
        return 1.0, True
    # C pow, as Python calls it (it differs from x * x in the last bit for a few values): the
    # exponent comes from the state so that the compiler cannot turn it into a product.
    r = math.pow(x, two)
    return r, not math.isinf(r)


@njit(**_KERNEL)
def _kb_std(form, t1, t2, c00, c01, c10, c11, two):
    """Return contact_model.kb_std of theta and its covariance (NaN where Python raised)."""
    if not (math.isfinite(c00) and math.isfinite(c01) and math.isfinite(c10)
            and math.isfinite(c11)):
        return math.nan, math.nan
    if form == _FORM_DISPLACEMENT:     # k = 1/t2, b = t1/t2
        sq, ok = _square(t2, two)
        if not ok or sq == 0.0:        # OverflowError, ZeroDivisionError
            return math.nan, math.nan
        a0 = 0.0
        b0 = -1.0 / sq
        a1 = 1.0 / t2
        b1 = -t1 / sq
    elif form == _FORM_FORCE:
        a0 = 1.0
        b0 = 0.0
        a1 = 0.0
        b1 = 1.0
    else:                              # b = 1/t1, k = t2/t1
        sq, ok = _square(t1, two)
        if not ok or sq == 0.0:
            return math.nan, math.nan
        a0 = -t2 / sq
        b0 = 1.0 / t1
        a1 = -1.0 / sq
        b1 = 0.0
    var0 = a0 * (a0 * c00 + b0 * c01) + b0 * (a0 * c10 + b0 * c11)
    var1 = a1 * (a1 * c00 + b1 * c01) + b1 * (a1 * c10 + b1 * c11)
    s0 = math.sqrt(var0) if var0 >= 0.0 and math.isfinite(var0) else math.nan
    s1 = math.sqrt(var1) if var1 >= 0.0 and math.isfinite(var1) else math.nan
    return s0, s1


@njit(**_KERNEL)
def _record(dfs, dist, rst, fs, ist, pts, rec, index, status, reason, t_end):
    """Write the record of an estimate (LegIdentifier._estimate) as row I_N_RECORDS of rec.

    Every number of the Estimate; the parameter covariance is the RLS's ``sigma^2 P``
    (residual_variance() * covariance() of n = 2).
    """
    r = ist[I_N_RECORDS]
    ist[I_N_RECORDS] = r + 1
    th1 = rst[2]
    th2 = rst[3]
    k, b = _theta_to_kb(ist[K_FORM], th1, th2)
    # RLS.parameter_covariance(): the residual variance times P (n = 2 slots of rls).
    dof = rst[1] - 2.0
    rv = rst[0] / dof if dof > 0.0 else math.nan
    if ist[K_KIND] == KIND_UD:
        u = rst[7]
        d1 = rst[4]
        d2 = rst[5]
        c00 = d1 + (u * d2) * u
        c01 = u * d2
        c10 = u * d2
        c11 = d2
    else:
        c00 = rst[6]
        c01 = rst[7]
        c10 = rst[8]
        c11 = rst[9]
    n = ist[I_N_POINTS]
    sum_y2 = fs[F_SUM_Y2]
    err = fs[F_SUM_E2] / sum_y2 if sum_y2 > 0.0 else math.nan
    run = 0
    t_conv = math.nan
    if math.isfinite(k) and n:
        i = _run_start(ist, pts, k, fs[P_BAND] * abs(k))
        run = n - i
        if run:
            t_conv = pts[i, _PT] - fs[F_T0]
    if status == STATUS_IDENTIFYING:
        converged = run >= 1 and (pts[n - 1, _PT] - pts[n - run, _PT]) >= fs[P_HOLD]
    else:
        converged = run >= fs[P_MIN_POINTS] and status == STATUS_FINAL
    if not converged:
        t_conv = math.nan
    k_std, b_std = _kb_std(ist[K_FORM], th1, th2, rv * c00, rv * c01, rv * c10, rv * c11,
                           fs[P_TWO])
    k_raw = k
    if status == STATUS_REJECTED:
        # Never hand out a number for a contact that was rejected.
        k = b = k_std = b_std = math.nan
    row = rec[r]
    row[R_SAMPLE] = index
    row[R_IS_RESULT] = 0.0 if status == STATUS_IDENTIFYING else 1.0
    row[R_STATUS] = status
    row[R_REASON] = reason
    row[R_STEP] = dist[D_STEP_INDEX]
    row[R_T_START] = fs[F_T0]
    row[R_T_END] = t_end
    row[R_TH1] = th1
    row[R_TH2] = th2
    row[R_K] = k
    row[R_B] = b
    row[R_K_STD] = k_std
    row[R_B_STD] = b_std
    row[R_ERROR] = err
    row[R_CONVERGED] = 1.0 if converged else 0.0
    row[R_T_CONV] = t_conv
    row[R_N_POINTS] = n
    row[R_MSE] = fs[F_SUM_E2] / n if n else math.nan
    row[R_GAP_S] = fs[F_GAP_S]
    row[R_DURATION] = t_end - fs[F_T0]
    row[R_K_RAW] = k_raw


@njit(**_KERNEL)
def _point(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, index, t, f, d, v):
    """Process one resampled point: build the regression sample and update the RLS."""
    had_prev = ist[I_HAS_PREV]
    pt = fs[F_PREV_T]
    pf = fs[F_PREV_F]
    pd = fs[F_PREV_D]
    fs[F_PREV_T] = t
    fs[F_PREV_F] = f
    fs[F_PREV_D] = d
    fs[F_PREV_V] = v
    ist[I_HAS_PREV] = 1
    if math.isnan(v):
        if not had_prev:
            return
        dt = t - pt
        if dt <= 0.0:
            return
        v = (d - pd) / dt             # midpoint difference (module docstring)
        f = 0.5 * (f + pf)
        d = 0.5 * (d + pd)
        t = 0.5 * (t + pt)
    n = ist[I_N_POINTS]
    if n >= fs[P_MAX_POINTS]:
        count_event(ist, I_N_COUNT, _C_TOO_LONG)
        return
    form = ist[K_FORM]
    if form == _FORM_DISPLACEMENT:
        p1 = -v
        p2 = f
        y = d
    elif form == _FORM_FORCE:
        p1 = d
        p2 = v
        y = f
    else:
        p1 = f
        p2 = -d
        y = v
    e_prior = y - (p1 * rst[2] + p2 * rst[3])
    outcome = rls_update2(ist[K_KIND], rcfg, rst, rist, rwork, riw, p1, p2, y)
    count_event(ist, I_R_COUNT, outcome)
    if outcome != R_UPDATED:
        return
    ist[I_N_POINTS] = n + 1
    fs[F_SUM_E2] += e_prior * e_prior
    fs[F_SUM_Y2] += y * y
    k, b = _theta_to_kb(form, rst[2], rst[3])
    pts[n, _PT] = t
    _run_append(ist, pts, n, k)
    if ist[K_KEEP_TRACE]:
        row = pts[n]
        row[_PTR_T] = t
        row[_PTR_TH1] = rst[2]
        row[_PTR_TH2] = rst[3]
        row[_PTR_K] = k
        row[_PTR_B] = b
        row[_PTR_P1] = p1
        row[_PTR_P2] = p2
        row[_PTR_Y] = y
        row[_PTR_F] = f
        row[_PTR_D] = d
        row[_PTR_V] = v
    if ist[K_PROVISIONAL]:
        _record(dfs, dist, rst, fs, ist, pts, rec, index, STATUS_IDENTIFYING, REASON_NONE,
                fs[F_T_LAST])


@njit(**_KERNEL)
def _one_plus_floor(x):
    """Return ``1 + math.floor(x)`` as the float it becomes in Python's product.

    Python rounds the exact integer; ``1.0 + floor(x)`` rounds the same. Raises where
    math.floor raises.
    """
    if math.isinf(x):
        raise OverflowError('cannot convert float infinity to integer')
    if math.isnan(x):
        raise ValueError('cannot convert float NaN to integer')
    return 1.0 + np.floor(x)


@njit(**_KERNEL)
def _feed(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, index, t, f, d, v):
    """Add one control sample (t, raw force, d, delta_dot) of the current contact."""
    if t - fs[F_T_LAST] > fs[P_GAP_FACTOR] * fs[F_DT_NOMINAL]:
        fs[F_GAP_S] += t - fs[F_T_LAST]
    fs[F_T_LAST] = t
    f -= dfs[D_OFFSET]
    d -= fs[F_D_REF]
    period = fs[P_PERIOD]
    if ist[K_MEAN]:
        if t >= fs[F_BIN_END] and ist[I_BIN_N]:
            m = ist[I_BIN_N]
            _point(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, index,
                   fs[F_BIN_T] / m, fs[F_BIN_F] / m, fs[F_BIN_D] / m, fs[F_BIN_V] / m)
            ist[I_BIN_N] = 0
            fs[F_BIN_T] = 0.0
            fs[F_BIN_F] = 0.0
            fs[F_BIN_D] = 0.0
            fs[F_BIN_V] = 0.0
        if t >= fs[F_BIN_END]:
            fs[F_BIN_END] += period * _one_plus_floor((t - fs[F_BIN_END]) / period)
        ist[I_BIN_N] += 1
        fs[F_BIN_T] += t
        fs[F_BIN_F] += f
        fs[F_BIN_D] += d
        fs[F_BIN_V] += v
    elif ist[I_BIN_N] == 0 or t >= fs[F_BIN_END]:
        if ist[I_BIN_N]:
            fs[F_BIN_END] += period * _one_plus_floor((t - fs[F_BIN_END]) / period)
        ist[I_BIN_N] = 1
        _point(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, index, t, f, d, v)


@njit(**_KERNEL)
def _start_contact(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, smp, pts, rec, index,
                   back):
    """Start a contact on the last back + 1 samples of the ring (the first dates it)."""
    kind = ist[K_KIND]
    rls_reset(kind, rcfg, rst, rist, 2)
    if ist[K_WARM_START] and ist[I_HAS_LAST_THETA]:
        rst[2] = fs[F_LAST_TH1]
        rst[3] = fs[F_LAST_TH2]
    ist[I_ACTIVE] = 1
    count = back + 1
    first_row = ist[I_RING_HEAD] + ist[I_RING_LEN] - count   # ring row of samples[0], mod RING
    fs[F_D_REF] = smp[first_row % RING, _SD] if ist[K_REREFERENCE] else 0.0
    limit = fs[P_GAP_FACTOR] * fs[F_DT_NOMINAL]
    gap = False
    for j in range(count - 1):
        if smp[(first_row + j + 1) % RING, _ST] - smp[(first_row + j) % RING, _ST] > limit:
            gap = True
            break
    ist[I_GAP_AT_TOUCHDOWN] = 1 if gap else 0
    first = 1 if count > 1 else 0
    if not ist[K_REREFERENCE]:
        # delta given as data: leading samples with delta <= 0 are still in the air.
        j = first
        while j < count and not smp[(first_row + j) % RING, _SD] > 0.0:
            j += 1
        first = j if j < count else count - 1
    t0 = smp[(first_row + first) % RING, _ST]
    fs[F_T0] = t0
    fs[F_BIN_END] = t0 + fs[P_PERIOD]
    ist[I_BIN_N] = 0
    fs[F_BIN_T] = 0.0
    fs[F_BIN_F] = 0.0
    fs[F_BIN_D] = 0.0
    fs[F_BIN_V] = 0.0
    ist[I_HAS_PREV] = 0
    ist[I_N_POINTS] = 0
    ist[I_AFTER_NAN] = 0
    ist[I_HIGH] = 0
    ist[I_LOW] = 0
    fs[F_SUM_E2] = 0.0
    fs[F_SUM_Y2] = 0.0
    fs[F_T_LAST] = t0
    fs[F_GAP_S] = 0.0
    for j in range(first, count):
        row = (first_row + j) % RING
        _feed(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, index,
              smp[row, _ST], smp[row, _SF], smp[row, _SD], smp[row, _SV])


@njit(**_KERNEL)
def _finish_contact(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, index, t_end,
                    forced):
    """End the contact: the last partial bin, then a FINAL or REJECTED record."""
    ist[I_ACTIVE] = 0
    if ist[K_MEAN] and ist[I_BIN_N]:
        m = ist[I_BIN_N]
        _point(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, index,
               fs[F_BIN_T] / m, fs[F_BIN_F] / m, fs[F_BIN_D] / m, fs[F_BIN_V] / m)
    k, _ = _theta_to_kb(ist[K_FORM], rst[2], rst[3])
    duration = t_end - fs[F_T0]
    longest = duration
    if 1e-12 > longest:    # max(duration, 1e-12)
        longest = 1e-12
    if forced:
        reason = REASON_FORCED
    elif ist[I_GAP_AT_TOUCHDOWN]:
        reason = REASON_GAP_AT_TOUCHDOWN
    elif fs[F_GAP_S] > fs[P_GAP_SHARE] * longest:
        reason = REASON_GAPS
    elif duration < fs[P_MIN_CONTACT]:
        reason = REASON_SHORT_S
    elif ist[I_N_POINTS] < fs[P_MIN_SAMPLES]:
        reason = REASON_SHORT_N
    elif not (math.isfinite(k) and k > 0.0):
        reason = REASON_NON_PHYSICAL
    else:
        reason = REASON_NONE
    status = STATUS_REJECTED if reason != REASON_NONE else STATUS_FINAL
    _record(dfs, dist, rst, fs, ist, pts, rec, index, status, reason, t_end)
    ist[I_RESULTS] += 1
    if status == STATUS_FINAL:
        fs[F_LAST_TH1] = rst[2]
        fs[F_LAST_TH2] = rst[3]
        ist[I_HAS_LAST_THETA] = 1


@njit(**_KERNEL, inline='always')
def _push(dfs, dist, dwin, rcfg, rst, rist, rwork, riw, fs, ist, smp, pts, rec, index, t, f, d,
          v):
    """Push one sample (LegIdentifier.push) on the state arrays; return its EV_* code.

    EV_GROW and EV_WINDOW_FULL: nothing done, the caller grows the arrays and passes the
    sample again.
    """
    margin = ist[K_MARGIN]
    n = ist[I_N_POINTS] if ist[I_ACTIVE] else 0
    if n + margin > pts.shape[0] and pts.shape[0] < ist[K_POINTS_LIMIT]:
        return EV_GROW
    if not (math.isfinite(d) and (math.isnan(v) or math.isfinite(v))):
        count_event(ist, I_N_COUNT, _C_NON_FINITE)
        return EV_NON_FINITE
    ev = contact_step(dfs, dist, dwin, t, f)
    if ev == EV_WINDOW_FULL:
        return ev
    if ev < 0:
        count_event(ist, I_N_COUNT, _C_NON_FINITE if ev == EV_NON_FINITE else _C_NOT_INCREASING)
        return ev
    # Nominal sample period: a slow average of the periods that are not gaps.
    dt = t - fs[F_T_PREV]
    fs[F_T_PREV] = t
    if dt > 0.0:
        nominal = fs[F_DT_NOMINAL]
        if math.isnan(nominal):
            fs[F_DT_NOMINAL] = dt
        elif dt < 2.0 * nominal:
            fs[F_DT_NOMINAL] = nominal + 0.01 * (dt - nominal)
        elif dt > fs[P_GAP_FACTOR] * nominal:
            count_event(ist, I_N_COUNT, _C_INPUT_GAP)
    length = ist[I_RING_LEN]
    head = ist[I_RING_HEAD]
    if length < RING:
        row = (head + length) % RING
        length += 1
        ist[I_RING_LEN] = length
    else:
        row = head
        ist[I_RING_HEAD] = (head + 1) % RING
    smp[row, _ST] = t
    smp[row, _SF] = f
    smp[row, _SD] = d
    smp[row, _SV] = v
    if ev == EV_TOUCHDOWN:
        back = dist[D_TOUCHDOWN_BACK]
        if length - 1 < back:
            back = length - 1
        ist[I_PENDING] = 0
        _start_contact(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, smp, pts, rec, index,
                       back)
    elif ev == EV_LIFTOFF:
        ist[I_PENDING] = 0
        if ist[I_ACTIVE]:
            _finish_contact(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, index,
                            dfs[D_LIFTOFF_T], False)
    elif ist[I_ACTIVE]:
        if dist[D_LIFTOFF_PENDING]:
            p = RING + ist[I_PENDING]
            if p < smp.shape[0]:       # never full: the run is shorter than the debounce
                smp[p, _ST] = t
                smp[p, _SF] = f
                smp[p, _SD] = d
                smp[p, _SV] = v
            ist[I_PENDING] += 1
        else:
            for p in range(RING, RING + ist[I_PENDING]):
                _feed(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, index,
                      smp[p, _ST], smp[p, _SF], smp[p, _SD], smp[p, _SV])
            ist[I_PENDING] = 0
            _feed(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, index, t, f, d, v)
    return ev


@njit(**_KERNEL)
def push_kernel(dfs, dist, dwin, rcfg, rst, rist, rwork, riw, fs, ist, smp, pts, rec, t, f, d,
                v):
    """Push one sample (the live path); records go to rec from row ist[I_N_RECORDS]."""
    return _push(dfs, dist, dwin, rcfg, rst, rist, rwork, riw, fs, ist, smp, pts, rec, 0, t, f,
                 d, v)


@njit(**_KERNEL)
def push_many_kernel(dfs, dist, dwin, rcfg, rst, rist, rwork, riw, fs, ist, smp, pts, rec, t, f,
                     d, v, start, codes):
    """Push samples start.. of (t, f, d, v) in order, codes[i] the code of sample i.

    Returns the index of the next sample to push: n when done; earlier when ``rec`` is nearly
    full or, with keep_trace, right after a result (whose trace is in ``pts``); ``-(i + 1)``
    when the arrays must grow before sample i (``codes[i]`` says which: EV_GROW, the points,
    or EV_WINDOW_FULL, the detector's windows; sample i not pushed).
    """
    n = t.shape[0]
    margin = ist[K_MARGIN]
    for i in range(start, n):
        results = ist[I_RESULTS]
        ev = _push(dfs, dist, dwin, rcfg, rst, rist, rwork, riw, fs, ist, smp, pts, rec, i,
                   t[i], f[i], d[i], v[i])
        codes[i] = ev
        if ev == EV_GROW or ev == EV_WINDOW_FULL:
            return -(i + 1)
        if ist[I_N_RECORDS] + margin > rec.shape[0]:
            return i + 1
        if ist[K_KEEP_TRACE] and ist[I_RESULTS] != results:
            return i + 1
    return n


@njit(**_KERNEL)
def finish_kernel(dfs, dist, dwin, rcfg, rst, rist, rwork, riw, fs, ist, smp, pts, rec, forced):
    """End the open contact (LegIdentifier.finish) at the last fed sample; forced: REJECTED."""
    _finish_contact(dfs, dist, rcfg, rst, rist, rwork, riw, fs, ist, pts, rec, 0, fs[F_T_LAST],
                    forced)


_SIGNATURES = (
    (push_kernel, types.int64(*_STATE_TYPES, types.float64, types.float64, types.float64,
                              types.float64)),
    (push_many_kernel, types.int64(*_STATE_TYPES, _F1, _F1, _F1, _F1, types.int64, _I1)),
    (finish_kernel, types.void(*_STATE_TYPES, types.boolean)),
)
# The source files whose kernels the cached machine code of this module embeds.
_KERNEL_SOURCES = ('contact.py', 'rls.py')


def _drop_stale_cache() -> None:
    """Delete this module's numba cache when a kernel it embeds has changed since.

    numba validates a cache by the stamp of the function's own file only, but this module's
    kernels contain the code of contact_step and the RLS updates: after an edit of contact.py
    or rls.py alone they would go on running the old code.
    """
    try:
        from numba.core.caching import FunctionCache

        folder = Path(FunctionCache(push_kernel.py_func)._cache_path)
        here = Path(__file__).resolve().parent
        digest = hashlib.sha256()
        for name in _KERNEL_SOURCES:
            digest.update((here / name).read_bytes())
        marker = folder / 'identification.kernel-sources'
        if marker.exists() and marker.read_text(encoding='ascii') == digest.hexdigest():
            return
        for stale in folder.glob('identification.*.nb[ic]'):
            stale.unlink()
        folder.mkdir(parents=True, exist_ok=True)
        marker.write_text(digest.hexdigest(), encoding='ascii')
    except (OSError, ImportError, AttributeError):   # no cache to guard (read-only, API)
        pass


def _compile() -> None:
    """Compile (or load from numba's cache) the kernels, one signature each.

    Done by the first LegIdentifier, not at import. Afterwards the dispatchers take no other
    signature: a Python int passed as a sample value is converted to float64.
    """
    global _compiled
    _drop_stale_cache()
    for kernel, signature in _SIGNATURES:
        kernel.compile(signature)
        kernel.disable_compile()
    _compiled = True


_compiled = False


class ProvisionalFields(NamedTuple):
    """Provisional estimates of one leg as columns: each the Estimate attribute of that name.

    float64 arrays (p,) but ``converged`` (bool); ``step`` and ``n_samples`` are the floats
    that ``int()`` makes the Estimate's integers of. ``leg`` and ``model_form`` are those of
    every estimate of the leg; every provisional estimate has status STATUS_IDENTIFYING and
    reason ''.
    """

    leg: str
    model_form: str
    step: npt.NDArray[np.float64]
    t_start: npt.NDArray[np.float64]
    t_end: npt.NDArray[np.float64]
    stiffness: npt.NDArray[np.float64]
    damping: npt.NDArray[np.float64]
    stiffness_std: npt.NDArray[np.float64]
    damping_std: npt.NDArray[np.float64]
    normalized_error: npt.NDArray[np.float64]
    converged: npt.NDArray[np.bool_]
    convergence_time: npt.NDArray[np.float64]
    n_samples: npt.NDArray[np.float64]


class IdentBatch(NamedTuple):
    """What :meth:`LegIdentifier.push_many` returns.

    Attributes:
        codes: int64 array (n,), what ``push`` returns for each sample.
        emissions: ``(sample_index, estimate, is_result)`` in the order in which ``push`` would
            have appended the estimates to ``provisional`` (``is_result`` False) and to
            ``results`` (True): per sample, the provisional ones, then the result. With
            ``push_many(..., provisional_rows=True)`` a provisional estimate is None here, its
            fields in ``provisional`` instead.
        provisional: with ``provisional_rows=True``, the fields of the provisional estimates,
            in order (:class:`ProvisionalFields`); else None.
    """

    codes: npt.NDArray[np.int64]
    emissions: list[tuple[int, Estimate | None, bool]]
    provisional: ProvisionalFields | None = None


def _provisional_fields(leg: str, form: str, rows: npt.NDArray[np.float64]) -> ProvisionalFields:
    """Return the fields of kernel records (provisional estimates), as ``_estimate`` reads them."""
    return ProvisionalFields(
        leg=leg, model_form=form, step=rows[:, R_STEP], t_start=rows[:, R_T_START],
        t_end=rows[:, R_T_END],
        stiffness=rows[:, R_K], damping=rows[:, R_B], stiffness_std=rows[:, R_K_STD],
        damping_std=rows[:, R_B_STD], normalized_error=rows[:, R_ERROR],
        converged=rows[:, R_CONVERGED] != 0.0, convergence_time=rows[:, R_T_CONV],
        n_samples=rows[:, R_N_POINTS])


_new_object = object.__new__


def _points_limit(max_points: float) -> int:
    """Return the most points a contact can hold (the point arrays never need more rows)."""
    if not math.isfinite(max_points) or max_points > 2.0 ** 62:
        return 2 ** 62
    return max(1, math.ceil(max_points))


class LegIdentifier:
    """Contact detection and per-contact RLS identification of one leg (module docstring).

    Feed samples with :meth:`push` (one compiled kernel call per sample) or :meth:`push_many`
    (one compiled loop per batch); finished estimates (FINAL / REJECTED) accumulate in
    ``results`` and, with ``emit_provisional``, IDENTIFYING estimates in ``provisional`` (the
    caller drains these lists). ``counts`` holds the dropped samples by reason, ``rls_counts``
    the RLS outcomes (both Counters built from the kernel's slots). ``detector`` and ``rls``
    are the contact detector and the estimator whose state arrays the kernel steps.
    """

    def __init__(self, config: IdentificationConfig | None = None, leg: str = 'hade') -> None:
        if not _compiled:
            _compile()
        self.config = config or IdentificationConfig()
        self.leg = leg
        c = self.config
        self.detector = ContactDetector(c.contact)
        self._period = 1.0 / c.rate_hz
        self._form = c.model_form
        self._mean = c.resample == 'mean'
        rls_type = UdRls if c.algorithm == 'ud' else CovarianceRls
        self.rls = rls_type(c.rls_config())
        self.results: list[Estimate] = []
        self.provisional: list[Estimate] = []
        self._forced_reason = ''
        fs = np.zeros(N_FS)
        fs[P_PERIOD] = self._period
        fs[P_GAP_FACTOR] = c.max_gap_factor
        fs[P_BAND] = c.convergence_band
        fs[P_HOLD] = c.convergence_hold_s
        fs[P_MIN_POINTS] = c.convergence_min_points
        fs[P_MIN_SAMPLES] = c.min_samples
        fs[P_MIN_CONTACT] = c.min_contact_s
        fs[P_GAP_SHARE] = c.max_gap_share
        fs[P_MAX_POINTS] = c.max_points
        fs[P_TWO] = 2.0
        fs[F_DT_NOMINAL] = math.nan
        fs[F_T_PREV] = math.nan
        ist = np.zeros(N_IS, dtype=np.int64)
        ist[K_FORM] = FORM_CODES[c.model_form]
        ist[K_KIND] = KIND_UD if c.algorithm == 'ud' else KIND_COVARIANCE
        ist[K_MEAN] = self._mean
        ist[K_REREFERENCE] = bool(c.rereference)
        ist[K_WARM_START] = bool(c.warm_start)
        ist[K_KEEP_TRACE] = bool(c.keep_trace)
        ist[K_PROVISIONAL] = bool(c.emit_provisional)
        # A lift-off run being confirmed is shorter than the debounce; one sample feeds at most
        # the ring (a touchdown) or the run and itself, one point each, and one record each.
        pending = math.ceil(c.contact.debounce_samples) + 1
        margin = RING + pending + 4
        ist[K_MARGIN] = margin
        limit = _points_limit(c.max_points)
        ist[K_POINTS_LIMIT] = limit
        self._fs = fs
        self._ist = ist
        self._iv = memoryview(ist)
        self._smp = np.zeros((RING + pending, 4))
        columns = N_TRACE_POINT_COLUMNS if c.keep_trace else N_POINT_COLUMNS
        self._pts = np.zeros((min(limit, 2 * margin), columns))
        self._rec = np.zeros((margin + 4096, N_RECORD))
        self._refresh()

    def __getstate__(self) -> dict:
        """Return the state to pickle or copy (the arrays; not their views)."""
        state = self.__dict__.copy()
        del state['_iv'], state['_kargs']
        return state

    def __setstate__(self, state: dict) -> None:
        """Restore a pickled or copied identifier."""
        if not _compiled:
            _compile()
        self.__dict__.update(state)
        self._iv = memoryview(self._ist)
        self._refresh()

    def _refresh(self) -> None:
        """Collect the state arrays the kernels take (after one of them was replaced)."""
        r = self.rls
        self._kargs = (*self.detector.kernel_state(), r._cfg, r._st, r._ist, r._work, r._iw,
                       self._fs, self._ist, self._smp, self._pts, self._rec)

    def _grow(self, code: int) -> None:
        """Grow what the kernel asked for (EV_WINDOW_FULL: the detector's windows)."""
        if code == EV_WINDOW_FULL:
            self.detector.grow_windows()
        else:
            old = self._pts
            need = int(self._ist[I_N_POINTS]) + int(self._ist[K_MARGIN])
            rows = min(int(self._ist[K_POINTS_LIMIT]), max(2 * old.shape[0], need))
            new = np.zeros((rows, old.shape[1]))
            new[:old.shape[0]] = old
            self._pts = new
        self._refresh()

    # -- estimates from the kernel's records --------------------------------------------------
    def _reason(self, code: int, row: list[float]) -> str:
        c = self.config
        if code == REASON_NONE:
            return ''
        if code == REASON_FORCED:
            return self._forced_reason
        if code == REASON_GAP_AT_TOUCHDOWN:
            return 'input gap at touchdown (lost samples): displacement reference unknown'
        duration = row[R_DURATION]
        if code == REASON_GAPS:
            return (f'input gaps: {row[R_GAP_S]:.3f} s of {duration:.3f} s of contact '
                    'lost')
        if code == REASON_SHORT_S:
            return f'contact too short ({duration:.4f} s < {c.min_contact_s} s)'
        if code == REASON_SHORT_N:
            return (f'contact too short ({int(row[R_N_POINTS])} identification samples < '
                    f'{c.min_samples})')
        return f'non-physical stiffness estimate ({row[R_K_RAW]} N/m)'

    def _trace(self, n: int) -> StepTrace:
        p = self._pts[:n]
        return StepTrace(
            t=p[:, _PTR_T].copy(), theta=p[:, _PTR_TH1:_PTR_TH2 + 1].copy(),
            stiffness=p[:, _PTR_K].copy(), damping=p[:, _PTR_B].copy(),
            phi=p[:, _PTR_P1:_PTR_P2 + 1].copy(), y=p[:, _PTR_Y].copy(),
            force=p[:, _PTR_F].copy(), delta=p[:, _PTR_D].copy(),
            delta_dot=p[:, _PTR_V].copy())

    def _estimate(self, row: list[float]) -> Estimate:
        """Build the Estimate of one record (what the Python LegIdentifier._estimate built)."""
        status = int(row[R_STATUS])
        n = int(row[R_N_POINTS])
        reason = ''
        trace = None
        if status != STATUS_IDENTIFYING:
            reason = self._reason(int(row[R_REASON]), row)
            if self.config.keep_trace:
                trace = self._trace(n)
        # The dataclass's own __init__ (an object.__setattr__ per field of the frozen class)
        # cost more than the kernel's whole sample loop; the fields are set in their order.
        est = _new_object(Estimate)
        est.__dict__.update(
            leg=self.leg, step=int(row[R_STEP]), status=status, reason=reason,
            t_start=row[R_T_START], t_end=row[R_T_END], stiffness=row[R_K],
            damping=row[R_B], stiffness_std=row[R_K_STD], damping_std=row[R_B_STD],
            normalized_error=row[R_ERROR], converged=row[R_CONVERGED] != 0.0,
            convergence_time=row[R_T_CONV], n_samples=n, model_form=self._form,
            theta=(row[R_TH1], row[R_TH2]), mean_square_error=row[R_MSE], trace=trace)
        return est

    def _drain(self, emissions: list[tuple[int, Estimate | None, bool]] | None,
               provisional: list[npt.NDArray[np.float64]] | None = None) -> None:
        """Turn the kernel's records into Estimates: into the lists, or into ``emissions``.

        With ``provisional``, the records of provisional estimates are appended there instead
        (one array of rows per call), their emissions None.
        """
        n = self._iv[I_N_RECORDS]
        records = self._rec[:n]
        rows = records.tolist()
        self._ist[I_N_RECORDS] = 0
        if provisional is not None:
            provisional.append(records[records[:, R_IS_RESULT] == 0.0].copy())
        for row in rows:
            is_result = row[R_IS_RESULT] != 0.0
            if provisional is not None and not is_result:
                emissions.append((int(row[R_SAMPLE]), None, False))
                continue
            est = self._estimate(row)
            if emissions is not None:
                emissions.append((int(row[R_SAMPLE]), est, is_result))
            elif is_result:
                self.results.append(est)
            else:
                self.provisional.append(est)

    # -- public ------------------------------------------------------------------------------
    @property
    def in_contact(self) -> bool:
        """Return whether a contact is being identified."""
        return bool(self._iv[I_ACTIVE])

    @property
    def counts(self) -> Counter[str]:
        """Dropped samples by reason (a new Counter, built from the kernel's slots)."""
        return counter_of(self._ist, I_N_COUNT, COUNT_NAMES)

    @property
    def rls_counts(self) -> Counter[str]:
        """RLS update outcomes of the identification points (a new Counter)."""
        return counter_of(self._ist, I_R_COUNT, OUTCOMES)

    def push(self, t: float, force_n: float, d_m: float,
             delta_dot_m_per_s: float = math.nan) -> int:
        """Process one control-loop sample; return the detector's ``EV_*`` code.

        Args:
            t: message time, s (strictly increasing).
            force_n: raw foot normal force, N (positive pressing into the ground).
            d_m: displacement-model output d (or delta itself), m, positive into the ground.
            delta_dot_m_per_s: displacement rate if measured, m/s; NaN to estimate it.
        """
        ev = push_kernel(*self._kargs, t, force_n, d_m, delta_dot_m_per_s)
        while ev < EV_NOT_INCREASING:       # EV_GROW or EV_WINDOW_FULL: nothing done yet
            self._grow(ev)
            ev = push_kernel(*self._kargs, t, force_n, d_m, delta_dot_m_per_s)
        if self._iv[I_N_RECORDS]:
            self._drain(None)
        return ev

    def push_many(self, t: FloatArray, force_n: FloatArray, d_m: FloatArray,
                  delta_dot_m_per_s: FloatArray | None = None,
                  provisional_rows: bool = False) -> IdentBatch:
        """Process samples (arrays of shape (n,)) as ``push`` on each in order, in one loop.

        The estimates are returned in the batch's ``emissions`` (``provisional`` and
        ``results`` are left as they were); ``delta_dot_m_per_s`` defaults to NaN (estimated).
        With ``provisional_rows`` the provisional estimates come as columns instead of objects
        (the batch's ``provisional``; what a caller that only serializes them needs, for a
        fraction of the cost). Every other state is left as ``push`` on each sample would leave
        it. Where ``push`` would raise on a sample, this raises too, the samples before it
        pushed and their estimates in ``provisional`` and ``results``.
        """
        t = np.ascontiguousarray(t, dtype=np.float64)
        force_n = np.ascontiguousarray(force_n, dtype=np.float64)
        d_m = np.ascontiguousarray(d_m, dtype=np.float64)
        if delta_dot_m_per_s is None:
            v = np.full(t.shape, math.nan)
        else:
            v = np.ascontiguousarray(delta_dot_m_per_s, dtype=np.float64)
        if t.ndim != 1 or not t.shape == force_n.shape == d_m.shape == v.shape:
            raise InputFormatError('push_many needs arrays of one shape (n,), got '
                                   f'{t.shape}, {force_n.shape}, {d_m.shape} and {v.shape}')
        n = t.shape[0]
        codes = np.empty(n, dtype=np.int64)
        emissions: list[tuple[int, Estimate | None, bool]] = []
        rows: list[npt.NDArray[np.float64]] | None = [] if provisional_rows else None
        start = 0
        try:
            while True:
                nxt = push_many_kernel(*self._kargs, t, force_n, d_m, v, start, codes)
                if self._iv[I_N_RECORDS]:
                    self._drain(emissions, rows)
                if nxt < 0:                # sample -nxt - 1 not pushed: grow, then push it
                    start = -nxt - 1
                    self._grow(int(codes[start]))
                elif nxt < n:
                    start = nxt
                else:
                    if rows is None:
                        return IdentBatch(codes, emissions)
                    return IdentBatch(codes, emissions, _provisional_fields(
                        self.leg, self._form,
                        np.concatenate(rows) if rows else np.empty((0, N_RECORD))))
        except Exception:
            # A sample raised (as push raises, e.g. an overflowing force in the detector): the
            # samples before it were pushed; their estimates go where push would put them.
            pending = iter(np.concatenate(rows).tolist() if rows else ())
            for _, est, is_result in emissions:
                if est is None:
                    est = self._estimate(next(pending))
                (self.results if is_result else self.provisional).append(est)
            if self._iv[I_N_RECORDS]:
                self._drain(None)
            raise

    def push_arrays(self, t: FloatArray, force_n: FloatArray, d_m: FloatArray,
                    delta_dot_m_per_s: FloatArray | None = None) -> list[Estimate]:
        """Process whole arrays (shape (N,)); return the estimates finished meanwhile.

        The estimates also go to ``results`` and ``provisional``, as with ``push``.
        """
        n0 = len(self.results)
        for _, est, is_result in self.push_many(t, force_n, d_m, delta_dot_m_per_s).emissions:
            (self.results if is_result else self.provisional).append(est)
        return self.results[n0:]

    def finish(self, reason: str = 'data ended before lift-off') -> Estimate | None:
        """End of data: reject a contact still open (no lift-off seen); return it or None."""
        if not self.in_contact:
            return None
        self._forced_reason = reason
        finish_kernel(*self._kargs, bool(reason))
        self._drain(None)
        return self.results[-1]


__all__ = ['STATUS_FINAL', 'STATUS_IDENTIFYING', 'STATUS_NAMES', 'STATUS_REJECTED', 'Estimate',
           'IdentBatch', 'IdentificationConfig', 'LegIdentifier', 'ProvisionalFields',
           'StepTrace', 'TrailingRun', 'convergence', 'finish_kernel', 'push_kernel',
           'push_many_kernel']
