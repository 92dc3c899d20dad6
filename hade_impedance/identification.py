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
   or REJECTED with a reason. A contact cut by the end of the data (or a restarted source) is
   TRUNCATED: the estimate of the part that was seen, with the reason.
6. **Judgement** (:func:`judge`): a FINAL or TRUNCATED estimate that fails one of the checks
   (force saturated, displacement not moving, normalized error above ``max_normalized_error``,
   k <= 0, b < 0, an unknown standard deviation, k outside ``stiffness_range_n_per_m``, delta
   moving over more than ``max_delta_span_m``) becomes
   UNRELIABLE with every failed check in its reason, never converged. IDENTIFYING estimates
   carry the same reason and are not converged while a check fails.

A force sensor that holds its value (sample-and-hold: a 500 Hz stream whose value changes at
50 Hz, as the adaptive contact detector learns, ``ContactDetector.hold_period_s`` above 1.5
sample periods) repeats a measurement taken up to one hold period earlier: paired with the
displacement of the moment, that force lags it, which biases b by about ``-k * hold / 2`` (a
spring-damper of 6000 N/m read through a 20 ms hold shows b of about -60 N s/m, and its contacts
are judged unreliable). Such repeats are no measurement: only the samples where the held value
changed enter the regression and the judgement, each with the displacement of its own instant
and, unless given, the displacement rate there from the displacement samples on either side
(the displacement is not held; a difference between two held values 20 ms apart smears a fast
ground's motion: on a ground of b / k = 75 ms it put k 14 % high with an offset regressor).
The gaps between them are no input gaps.

Input gaps (lost samples) inside a contact are bridged: no regression row is built across a gap
(the displacement rate there is unknown) and the estimate's reason says how much input was
missing; a gap at the touchdown up to ``max_touchdown_gap_s`` is bridged too (the displacement
reference interpolated); only a longer one (the reference is then unknown) or gaps over more
than ``max_gap_share`` of the contact reject it. A force sample far below zero while the
foot is in contact (a foot cannot pull on the ground: a sensor glitch) breaks no contact: it is
dropped and counted (``force_glitch``); so is a single force sample far above both its
neighbours while they agree (``force_spike``, see ``spike_factor``): each contact sample is held
until the next one arrives to tell.

Convergence: the stiffness estimate has converged once it enters a band of
``+/- convergence_band`` around its final value and stays in it until lift-off (at least
``convergence_min_points`` points); the convergence time is counted from the touchdown. During
contact the provisional test uses the current value instead of the final one and requires the
estimate to have stayed in the band for ``convergence_hold_s``.
"""

from collections import Counter, deque
from dataclasses import dataclass, field, replace
import math

import numpy as np
import numpy.typing as npt

from hade_impedance import contact_model
from hade_impedance.contact import (
    EV_LIFTOFF,
    EV_TOUCHDOWN,
    MAX_ABS_FORCE_N,
    ContactConfig,
    ContactDetector,
)
from hade_impedance.errors import ConfigError
from hade_impedance.rls import UPDATED, CovarianceRls, RlsConfig, UdRls

FloatArray = npt.NDArray[np.float64]

STATUS_IDENTIFYING = 0
STATUS_FINAL = 1
STATUS_REJECTED = 2
STATUS_TRUNCATED = 3    # the data ended (or the source restarted) before lift-off
STATUS_UNRELIABLE = 4   # an estimate that failed a judgement check (see reason)
STATUS_NAMES = {0: 'identifying', 1: 'final', 2: 'rejected', 3: 'truncated', 4: 'unreliable'}

# Largest displacement (and rate) taken, m (m/s): beyond it a reading is no displacement of a
# leg: refused and counted 'out_of_range', as forces beyond MAX_ABS_FORCE_N are.
MAX_ABS_DISPLACEMENT_M = 1e3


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
        offset_regressor: add a constant regressor to the form (``phi = [phi_1, phi_2, 1]``,
            theta's third element an offset in the output's unit): the line ``F = k delta +
            b delta_dot`` is then fitted without being forced through the touchdown point, so
            an error of the displacement reference (a touchdown dated a few ms early), the
            foot's weight and the friction the leg carries at touchdown, and the intercept of
            a stiffening spring go into the offset instead of k. False (default): the paper's
            two-parameter forms of eqs. (9)-(11), as it writes them. See docs/hade_impedance.md
            for the figures before and after on the realistic world.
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
            its duration in gaps, is REJECTED ('input gap'): the touchdown reference would be
            wrong, or the estimate would describe less than the rest of the contact; shorter
            gaps are bridged and reported in the reason, [0, 1] (0.5).
        max_normalized_error: largest eq. (18) normalized error of a FINAL estimate (> 0;
            0.5: the model then explains less than half of the output's energy; the paper's
            chosen form gives 0.16 on HADE's data, the worst form of its Table 1 0.45).
        flat_share: a force flat at its maximum while delta moves over more than this share of
            its contact range is saturated; a displacement flat while the force moves over more
            than this share of its range does not move, (0, 1] (0.25).
        stiffness_range_n_per_m: (low, high) plausible identified stiffness, N/m: outside it
            the units or the scale of the input are wrong (1e-3 to 1e10).
        max_delta_span_m: largest plausible range of delta over one contact, m: a foot's
            penetration and its leg's compression stay well below it, a displacement in mm
            (k 1000 times too small, but inside ``stiffness_range_n_per_m``) goes beyond (> 0;
            0.5).
        max_touchdown_gap_s: input lost at the touchdown up to this long, s, is bridged: the
            displacement reference is interpolated to where the force, extrapolated back
            from the samples after the gap, left its offset, and the reason reports the gap;
            a longer one rejects the contact (>= 0; 0.01: the foot moves a few mm meanwhile).
        spike_factor: a force sample in contact above the mean of its two neighbours by more
            than this many times the typical sample-to-sample change (a running mean of
            ``|F_i - F_(i-1)|``, at least the contact threshold), while the neighbours agree
            with each other, is a one-sample sensor glitch: dropped, counted ``force_spike``
            (> 1; 20).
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
    offset_regressor: bool = False
    initial_variance: float = 1e6
    convergence_band: float = 0.05
    convergence_hold_s: float = 0.05
    convergence_min_points: int = 3
    min_samples: int = 5
    min_contact_s: float = 0.02
    max_points: int = 100_000
    rereference: bool = True
    max_gap_factor: float = 4.0
    max_gap_share: float = 0.5
    max_normalized_error: float = 0.5
    flat_share: float = 0.25
    stiffness_range_n_per_m: tuple[float, float] = (1e-3, 1e10)
    max_delta_span_m: float = 0.5
    spike_factor: float = 20.0
    max_touchdown_gap_s: float = 0.01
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
        if not (math.isfinite(self.max_normalized_error) and self.max_normalized_error > 0.0):
            raise ConfigError('max_normalized_error must be > 0, got '
                              f'{self.max_normalized_error}')
        if not (math.isfinite(self.max_touchdown_gap_s) and self.max_touchdown_gap_s >= 0.0):
            raise ConfigError(f'max_touchdown_gap_s must be >= 0, got {self.max_touchdown_gap_s}')
        if not (math.isfinite(self.spike_factor) and self.spike_factor > 1.0):
            raise ConfigError(f'spike_factor must be > 1, got {self.spike_factor}')
        if not 0.0 < self.flat_share <= 1.0:
            raise ConfigError(f'flat_share must be in (0, 1], got {self.flat_share}')
        low, high = self.stiffness_range_n_per_m
        if not 0.0 < low < high:
            raise ConfigError('stiffness_range_n_per_m must be (low, high) with 0 < low < high, '
                              f'got {self.stiffness_range_n_per_m}')
        if not (math.isfinite(self.max_delta_span_m) and self.max_delta_span_m > 0.0):
            raise ConfigError(f'max_delta_span_m must be > 0, got {self.max_delta_span_m}')
        if self.max_points < 10:
            raise ConfigError(f'max_points must be >= 10, got {self.max_points}')
        RlsConfig(forgetting_factor=lam, initial_variance=self.initial_variance)

    @property
    def n_params(self) -> int:
        """Return the number of RLS parameters: 2 (the paper's forms), 3 with the offset."""
        return 3 if self.offset_regressor else 2

    def rls_config(self, theta0: tuple[float, ...] = ()) -> RlsConfig:
        """Return the RLS configuration."""
        return RlsConfig(n_params=self.n_params, forgetting_factor=self.forgetting_factor,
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

    ``status`` is one of STATUS_IDENTIFYING, STATUS_FINAL, STATUS_REJECTED, STATUS_TRUNCATED,
    STATUS_UNRELIABLE; ``reason`` says why it is not FINAL, or what a FINAL one bridged.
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


@dataclass(frozen=True)
class ContactSignals:
    """What :func:`judge` needs of a contact's control samples (offset removed; N, m, s).

    Attributes:
        force_span_n: max - min of the force over the contact.
        delta_span_m: max - min of delta over the contact.
        force_max_n: the largest force.
        at_max: samples at the largest force (within 1e-9 of it, relative).
        delta_span_at_max_m: max - min of delta over those samples.
        still_force_span_n: the largest force span during one run of a constant delta.
        still_delta_m: delta of that run.
        still_s: duration of that run.
    """

    force_span_n: float = 0.0
    delta_span_m: float = 0.0
    force_max_n: float = -math.inf
    at_max: int = 0
    delta_span_at_max_m: float = 0.0
    still_force_span_n: float = 0.0
    still_delta_m: float = math.nan
    still_s: float = 0.0


class _SignalTracker:
    """Build :class:`ContactSignals` sample by sample (O(1) per sample)."""

    def __init__(self) -> None:
        self.f_min = self.d_min = math.inf
        self.f_max = self.d_max = -math.inf
        self.at_max = 0
        self.d_lo_max = self.d_hi_max = math.nan
        self.run_d = math.nan
        self.run_t0 = self.run_t1 = 0.0
        self.run_f_lo = self.run_f_hi = 0.0
        self.best = (0.0, math.nan, 0.0)   # force span, delta, duration of the stillest run

    def add(self, t: float, f: float, d: float) -> None:
        """Add one control sample (s, N, m)."""
        tol = 1e-9 * abs(self.f_max)
        if not self.at_max or f > self.f_max + tol:
            self.f_max = f
            self.at_max = 1
            self.d_lo_max = self.d_hi_max = d
        elif f >= self.f_max - tol:
            self.at_max += 1
            self.d_lo_max = min(self.d_lo_max, d)
            self.d_hi_max = max(self.d_hi_max, d)
        self.f_min = min(self.f_min, f)
        self.d_min = min(self.d_min, d)
        self.d_max = max(self.d_max, d)
        if d == self.run_d:
            self.run_f_lo = min(self.run_f_lo, f)
            self.run_f_hi = max(self.run_f_hi, f)
            self.run_t1 = t
        else:
            self._close_run()
            self.run_d = d
            self.run_t0 = self.run_t1 = t
            self.run_f_lo = self.run_f_hi = f

    def _close_run(self) -> None:
        span = self.run_f_hi - self.run_f_lo
        if span > self.best[0]:
            self.best = (span, self.run_d, self.run_t1 - self.run_t0)

    def signals(self) -> ContactSignals:
        """Return the signals of the samples so far."""
        if self.at_max == 0:
            return ContactSignals()
        self._close_run()
        span, d, seconds = self.best
        return ContactSignals(
            force_span_n=self.f_max - self.f_min, delta_span_m=self.d_max - self.d_min,
            force_max_n=self.f_max, at_max=self.at_max,
            delta_span_at_max_m=self.d_hi_max - self.d_lo_max, still_force_span_n=span,
            still_delta_m=d, still_s=seconds)


#: How many standard deviations below 0 a damping estimate must be to be judged negative (with
#: more than ``k T / 2`` below it, :func:`judge`): the estimate of a spring without damping
#: (rigid ground measured from the joints) is 0 plus noise, and half of such contacts would
#: otherwise be lost.
NEGATIVE_DAMPING_SIGMAS = 3.0


def judge(stiffness: float, damping: float, stiffness_std: float, damping_std: float,
          normalized_error: float, signals: ContactSignals,
          config: 'IdentificationConfig') -> list[str]:
    """Return why an estimate must not be trusted (empty: it passes every check).

    The checks (docs/hade_impedance.md, "Judgement"): the force flat at its maximum while delta
    moves (a saturated sensor: the regression then fits a force that is not the ground's); delta
    flat while the force moves (a stuck or non-moving displacement); the normalized error of
    eq. (18) above ``config.max_normalized_error`` (the model does not explain the data); a
    non-positive k or a negative b (a passive ground stores and dissipates energy; b counts as
    negative when it is below 0 both by more than :data:`NEGATIVE_DAMPING_SIGMAS` of its
    standard deviations and by more than ``k T / 2``, T the identification period: an undamped
    spring's estimate scatters around 0, and half a sample of skew between the force and the
    displacement, or a spring that stiffens under load, shows as a damping of that order); a
    standard deviation that is not a finite number >= 0; k outside
    ``config.stiffness_range_n_per_m``; delta moving over more than ``config.max_delta_span_m``
    in the contact (no foot penetrates so far: the displacement is in another unit than m).

    Args:
        stiffness: k, N/m.
        damping: b, N s/m.
        stiffness_std: one-sigma of k, N/m.
        damping_std: one-sigma of b, N s/m.
        normalized_error: eq. (18), dimensionless.
        signals: the contact's :class:`ContactSignals`.
        config: the bounds.
    """
    out: list[str] = []
    share = config.flat_share
    s = signals
    if (s.at_max >= 3 and s.delta_span_m > 0.0
            and s.delta_span_at_max_m > share * s.delta_span_m):
        out.append(f'force saturated at {s.force_max_n:.6g} N ({s.at_max} samples at the '
                   f'maximum while delta moved {s.delta_span_at_max_m / s.delta_span_m:.0%} '
                   'of its range)')
    if s.force_span_n > 0.0 and s.still_force_span_n > share * s.force_span_n:
        out.append(f'displacement does not move (delta stuck at {s.still_delta_m:.6g} m for '
                   f'{s.still_s:.3f} s while the force changed by {s.still_force_span_n:.6g} '
                   'N)')
    if s.delta_span_m > config.max_delta_span_m:
        out.append(f'delta moved {s.delta_span_m:.3g} m in the contact, more than a foot '
                   f'penetrates ({config.max_delta_span_m:g} m): is it in m?')
    err = normalized_error
    if not (err <= config.max_normalized_error):   # NaN fails too
        out.append(f'normalized error {err:.3g} above {config.max_normalized_error:g}')
    k, b = stiffness, damping
    if not (math.isfinite(k) and k > 0.0):
        out.append(f'non-physical stiffness estimate ({k:.6g} N/m)')
    else:
        low, high = config.stiffness_range_n_per_m
        if not low <= k <= high:
            out.append(f'stiffness {k:.3g} N/m outside the plausible {low:g} to {high:g} N/m '
                       '(units or scale of the input?)')
    if not math.isfinite(b):
        out.append(f'non-physical damping estimate ({b} N s/m)')
    elif b < 0.0 and not (b >= -NEGATIVE_DAMPING_SIGMAS * damping_std
                          or (k > 0.0 and b >= -0.5 * k / config.rate_hz)):
        out.append(f'negative damping ({b:.6g} N s/m)')
    if not (math.isfinite(stiffness_std) and stiffness_std >= 0.0
            and math.isfinite(damping_std) and damping_std >= 0.0):
        out.append(f'uncertainty unknown (std of k {stiffness_std}, of b {damping_std})')
    return out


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


class LegIdentifier:
    """Contact detection and per-contact RLS identification of one leg (module docstring).

    Feed samples with :meth:`push`; finished estimates (FINAL / REJECTED) accumulate in
    ``results`` and, with ``emit_provisional``, IDENTIFYING estimates in ``provisional`` (the
    caller drains these lists). ``counts`` holds the dropped samples by reason.
    """

    def __init__(self, config: IdentificationConfig | None = None, leg: str = 'leg') -> None:
        self.config = config or IdentificationConfig()
        self.leg = leg
        c = self.config
        self.detector = ContactDetector(c.contact)
        self._period = 1.0 / c.rate_hz
        self._form = c.model_form
        self._mean = c.resample == 'mean'
        self._offset = c.offset_regressor
        rls_type = UdRls if c.algorithm == 'ud' else CovarianceRls
        self.rls = rls_type(c.rls_config())
        self.results: list[Estimate] = []
        self.provisional: list[Estimate] = []
        self.counts: Counter[str] = Counter()
        self.rls_counts: Counter[str] = Counter()
        self._buffer: deque[tuple[float, float, float, float]] = deque(maxlen=2048)
        self._pending: list[tuple[float, float, float, float]] = []
        self._active = False
        self._last_theta: list[float] | None = None
        self._dt_nominal = math.nan
        self._t_prev = math.nan
        self._held_force = False       # the force sensor holds its value (per contact)
        self._f_seen = math.nan
        self._before: tuple[float, float] | None = None   # (t, raw d) of the sample fed last

    # -- contact pipeline --------------------------------------------------------------------
    def _start_contact(self, samples: list[tuple[float, float, float, float]]) -> None:
        c = self.config
        if c.warm_start and self._last_theta is not None:
            self.rls.reset(theta=list(self._last_theta))
        else:
            self.rls.reset()
        self._active = True
        # samples[0] is the last sample of zero force: the displacement reference; the contact
        # (and its resampling grid) starts at the next sample.
        self._d_ref = samples[0][2] if c.rereference else 0.0
        f_ref = samples[0][1]
        given = samples
        limit = c.max_gap_factor * self._dt_nominal
        gaps = [i for i, (a, b) in enumerate(zip(samples[:-1], samples[1:], strict=True))
                if b[0] - a[0] > limit]
        self._touchdown_gap_s = 0.0
        self._gap_at_touchdown = bool(gaps) and (
            len(gaps) > 1 or samples[gaps[0] + 1][0] - samples[gaps[0]][0]
            > c.max_touchdown_gap_s)
        if gaps and not self._gap_at_touchdown:
            # Samples lost at the touchdown (one short gap, bridged): the touchdown is where
            # the force, extrapolated back from the two samples after the gap, left its offset;
            # the reference is d interpolated there between the samples around the gap, and the
            # contact starts after the gap (the samples before it were in the air).
            j = gaps[0]
            (ta, _, da, _), (tb, fb, db, _) = samples[j], samples[j + 1]
            t_touch = ta
            if len(samples) > j + 2 and samples[j + 2][0] > tb:
                slope = (samples[j + 2][1] - fb) / (samples[j + 2][0] - tb)
                if slope > 0.0:
                    t_touch = min(max(tb - (fb - self.detector.offset_n) / slope, ta), tb)
            if c.rereference:
                self._d_ref = da + (db - da) * (t_touch - ta) / (tb - ta)
            self._touchdown_gap_s = tb - ta
            samples = samples[j:]
        if len(samples) > 1:
            samples = samples[1:]
        if not c.rereference:
            # delta given as data: leading samples with delta <= 0 are still in the air (the
            # force between zero and the threshold is noise there), whatever the force says.
            first = next((i for i, s in enumerate(samples) if s[2] > 0.0), len(samples) - 1)
            samples = samples[first:]
        self._t0 = samples[0][0]
        self._bin_end = self._t0 + self._period
        self._bin = [0, 0.0, 0.0, 0.0, 0.0]   # n, sum t, sum F, sum delta, sum delta_dot
        self._prev: tuple[float, float, float, float] | None = None
        self._t: list[float] = []
        self._run = TrailingRun()  # of the k history, for the convergence test
        self._sum_e2 = 0.0
        self._sum_y2 = 0.0
        self._n_points = 0
        self._t_last = self._t0
        self._gap_s = self._touchdown_gap_s
        self._n_gaps = int(self._touchdown_gap_s > 0.0)
        self._signals = _SignalTracker()
        # A sensor that holds its value (module docstring): its repeats are no new measurement.
        dt = self._dt_nominal if math.isfinite(self._dt_nominal) else 0.0
        hold = self.detector.hold_period_s
        self._held_force = dt > 0.0 and hold > 1.5 * dt
        self._f_seen = f_ref   # the raw force value last seen (a repeat of it is stale)
        # (t, raw d) of the sample before the contact's first: the displacement rate's start.
        first = next(i for i, x in enumerate(given) if x is samples[0])
        self._before = (given[first - 1][0], given[first - 1][2]) if first else None
        # Resampled points further apart than this straddle a gap: no difference across it.
        self._max_point_step = c.max_gap_factor * max(self._period, dt,
                                                      hold if self._held_force else 0.0)
        self._trace: dict[str, list] | None = (
            {key: [] for key in ('t', 'theta', 'k', 'b', 'phi', 'y', 'f', 'd', 'v')}
            if c.keep_trace else None)
        # The spike filter (_accept): the sample held for its successor, the last accepted
        # force (raw, N) and the running mean of |F_i - F_(i-1)|, N.
        self._held: tuple[float, float, float, float] | None = None
        self._f_prev = f_ref
        self._step_mean = 0.0
        for s in samples:
            self._accept(s)

    def _accept(self, s: tuple[float, float, float, float]) -> None:
        """Hold ``s`` and feed the sample held before it, unless that one is a force spike."""
        held, self._held = self._held, s
        if held is None:
            return
        f_prev, f, f_next = self._f_prev, held[1], s[1]
        excess = f - 0.5 * (f_prev + f_next)
        scale = self.config.spike_factor * max(self._step_mean, self.detector.threshold_n)
        if excess > scale and abs(f_next - f_prev) < 0.5 * excess:
            self.counts['force_spike'] += 1
            return
        self._step_mean += 0.05 * (abs(f - f_prev) - self._step_mean)
        self._f_prev = f
        self._feed(held, s)

    def _flush_held(self) -> None:
        """Feed the held sample: no successor will come to judge it by, it is taken as is."""
        if self._held is not None:
            self._feed(self._held)
            self._held = None

    def _feed(self, s: tuple[float, float, float, float],
              after: tuple[float, float, float, float] | None = None) -> None:
        """Add one control sample (t, raw force, d, delta_dot) of the current contact.

        ``after``: the raw sample that follows it, when known (its displacement, with the one
        before, gives a held force's sample its displacement rate).
        """
        t, f, d, v = s
        if t - self._t_last > self.config.max_gap_factor * self._dt_nominal:
            self._gap_s += t - self._t_last
            self._n_gaps += 1
        self._t_last = t
        before, self._before = self._before, (t, d)
        if self._held_force:
            if f == self._f_seen:
                return      # the held value repeated: measured before, not now
            self._f_seen = f
            if math.isnan(v) and after is not None and before is not None:
                # The displacement is not held: its rate at this very sample, from the samples
                # on either side (a difference between held values 20 ms apart would smear it).
                span = after[0] - before[0]
                if 0.0 < span <= 2.0 * self.config.max_gap_factor * self._dt_nominal:
                    v = (after[2] - before[1]) / span
        f -= self.detector.offset_n
        d -= self._d_ref
        self._signals.add(t, f, d)
        b = self._bin
        if self._mean:
            if t >= self._bin_end and b[0]:
                n = b[0]
                self._point(b[1] / n, b[2] / n, b[3] / n, b[4] / n)
                b[0] = 0
                b[1] = b[2] = b[3] = b[4] = 0.0
            if t >= self._bin_end:
                self._bin_end += self._period * (1 + math.floor((t - self._bin_end)
                                                                / self._period))
            b[0] += 1
            b[1] += t
            b[2] += f
            b[3] += d
            b[4] += v
        else:
            if b[0] == 0 or t >= self._bin_end:
                if b[0]:
                    self._bin_end += self._period * (1 + math.floor((t - self._bin_end)
                                                                    / self._period))
                b[0] = 1
                self._point(t, f, d, v)

    def _point(self, t: float, f: float, d: float, v: float) -> None:
        """Process one resampled point: build the regression sample and update the RLS."""
        prev = self._prev
        self._prev = (t, f, d, v)
        if math.isnan(v):
            if prev is None:
                return
            dt = t - prev[0]
            if dt <= 0.0 or dt > self._max_point_step:
                return      # a gap (bridged): the displacement rate across it is unknown
            v = (d - prev[2]) / dt             # midpoint difference (module docstring)
            f = 0.5 * (f + prev[1])
            d = 0.5 * (d + prev[2])
            t = 0.5 * (t + prev[0])
        if self._n_points >= self.config.max_points:
            self.counts['contact_too_long'] += 1
            return
        p1, p2, y = contact_model.regression_row(self._form, f, d, v)
        theta = self.rls.theta
        if self._offset:
            e_prior = y - (p1 * theta[0] + p2 * theta[1] + theta[2])
            outcome = self.rls.update([p1, p2, 1.0], y)
        else:
            e_prior = y - (p1 * theta[0] + p2 * theta[1])
            outcome = self.rls.update([p1, p2], y)
        self.rls_counts[outcome] += 1
        if outcome != UPDATED:
            return
        self._n_points += 1
        self._sum_e2 += e_prior * e_prior
        self._sum_y2 += y * y
        k, b = contact_model.theta_to_kb(self._form, self.rls.theta)
        self._t.append(t)
        self._run.append(k)
        tr = self._trace
        if tr is not None:
            tr['t'].append(t)
            tr['theta'].append(tuple(self.rls.theta[:2]))
            tr['k'].append(k)
            tr['b'].append(b)
            tr['phi'].append((p1, p2))
            tr['y'].append(y)
            tr['f'].append(f)
            tr['d'].append(d)
            tr['v'].append(v)
        if self.config.emit_provisional:
            est = self._estimate(STATUS_IDENTIFYING, '', self._t_last)
            failed = judge(est.stiffness, est.damping, est.stiffness_std, est.damping_std,
                           est.normalized_error, self._signals.signals(), self.config)
            if failed:
                est = replace(est, reason='; '.join(failed), converged=False,
                              convergence_time=math.nan)
            self.provisional.append(est)

    def _convergence(self, k: float) -> tuple[int, float]:
        """Return :func:`convergence` of the contact's k history against ``k``."""
        if not math.isfinite(k) or not len(self._run):
            return 0, math.nan
        i = self._run.start(k, self.config.convergence_band * abs(k))
        run = len(self._run) - i
        return run, (self._t[i] - self._t0) if run else math.nan

    def _estimate(self, status: int, reason: str, t_end: float) -> Estimate:
        c = self.config
        theta = (float(self.rls.theta[0]), float(self.rls.theta[1]))
        k, b = contact_model.theta_to_kb(self._form, theta)
        k_std, b_std = contact_model.kb_std(self._form, theta,
                                            self.rls.parameter_covariance()[:2, :2])
        err = self._sum_e2 / self._sum_y2 if self._sum_y2 > 0.0 else math.nan
        run, tconv = self._convergence(k)
        if status == STATUS_IDENTIFYING:
            converged = run >= 1 and (self._t[-1] - self._t[-run]) >= c.convergence_hold_s
        else:
            converged = (run >= c.convergence_min_points
                         and status in (STATUS_FINAL, STATUS_TRUNCATED))
        if not converged:
            tconv = math.nan
        if status == STATUS_REJECTED:
            # Never hand out a number for a contact that was rejected.
            k = b = k_std = b_std = math.nan
        trace = None
        if self._trace is not None and status != STATUS_IDENTIFYING:
            tr = self._trace
            trace = StepTrace(
                t=np.array(tr['t']), theta=np.array(tr['theta']).reshape(-1, 2),
                stiffness=np.array(tr['k']), damping=np.array(tr['b']),
                phi=np.array(tr['phi']).reshape(-1, 2), y=np.array(tr['y']),
                force=np.array(tr['f']), delta=np.array(tr['d']), delta_dot=np.array(tr['v']))
        return Estimate(
            leg=self.leg, step=self.detector.step_index, status=status, reason=reason,
            t_start=self._t0, t_end=t_end, stiffness=k, damping=b, stiffness_std=k_std,
            damping_std=b_std, normalized_error=err, converged=converged,
            convergence_time=tconv, n_samples=self._n_points, model_form=self._form,
            theta=theta, trace=trace,
            mean_square_error=self._sum_e2 / self._n_points if self._n_points else math.nan)

    def _finish_contact(self, t_end: float, truncated: str = '') -> Estimate:
        """End the contact: FINAL, or TRUNCATED (``truncated``: why it was cut), judged."""
        c = self.config
        self._active = False
        self._flush_held()
        # The last (possibly partial) bin of the contact.
        if self._mean and self._bin[0]:
            n = self._bin[0]
            b = self._bin
            self._point(b[1] / n, b[2] / n, b[3] / n, b[4] / n)
        duration = t_end - self._t0
        gap = self._gap_s
        reason = ''
        if self._gap_at_touchdown:
            reason = ('input gap at touchdown (lost samples, more than '
                      f'{c.max_touchdown_gap_s:g} s): displacement reference unknown')
        elif gap > c.max_gap_share * max(duration, 1e-12):
            reason = (f'input gaps: {gap:.3f} s of {duration:.3f} s of contact lost (more than '
                      f'{c.max_gap_share:.0%})')
        elif duration < c.min_contact_s:
            reason = f'contact too short ({duration:.4f} s < {c.min_contact_s} s)'
        elif self._n_points < c.min_samples:
            reason = (f'contact too short ({self._n_points} identification samples < '
                      f'{c.min_samples})')
        if reason:
            est = self._estimate(STATUS_REJECTED, '; '.join(filter(None, (truncated, reason))),
                                 t_end)
        else:
            status = STATUS_TRUNCATED if truncated else STATUS_FINAL
            est = self._estimate(status, '', t_end)
            notes = [truncated] if truncated else []
            if gap > 0.0:
                notes.append(f'input gaps bridged: {gap:.3f} s of {duration:.3f} s of contact '
                             f'missing ({self._n_gaps} gap(s))')
            failed = judge(est.stiffness, est.damping, est.stiffness_std, est.damping_std,
                           est.normalized_error, self._signals.signals(), c)
            if failed:
                # Never converged, never FINAL: the numbers stay for the user to see.
                est = replace(est, status=STATUS_UNRELIABLE, converged=False,
                              convergence_time=math.nan)
            est = replace(est, reason='; '.join(notes + failed))
            if est.status == STATUS_FINAL:
                self._last_theta = list(self.rls.theta)
        self.results.append(est)
        return est

    # -- public ------------------------------------------------------------------------------
    @property
    def in_contact(self) -> bool:
        """Return whether a contact is being identified."""
        return self._active

    def push(self, t: float, force_n: float, d_m: float,
             delta_dot_m_per_s: float = math.nan) -> int:
        """Process one control-loop sample; return the detector's ``EV_*`` code.

        Args:
            t: message time, s (strictly increasing).
            force_n: raw foot normal force, N (positive pressing into the ground).
            d_m: displacement-model output d (or delta itself), m, positive into the ground.
            delta_dot_m_per_s: displacement rate if measured, m/s; NaN to estimate it.
        """
        if not (math.isfinite(d_m) and (math.isnan(delta_dot_m_per_s)
                                        or math.isfinite(delta_dot_m_per_s))):
            self.counts['non_finite'] += 1
            return -1
        if abs(force_n) > MAX_ABS_FORCE_N or abs(d_m) > MAX_ABS_DISPLACEMENT_M or (
                abs(delta_dot_m_per_s) > MAX_ABS_DISPLACEMENT_M):
            self.counts['out_of_range'] += 1
            return -1
        det = self.detector
        ev = det.step(t, force_n)
        if ev < 0:
            self.counts['non_finite' if ev == -1 else 'stamp_not_increasing'] += 1
            return ev
        # Nominal sample period: a slow average of the periods that are not gaps.
        dt = t - self._t_prev
        self._t_prev = t
        if dt > 0.0:
            nominal = self._dt_nominal
            if math.isnan(nominal):
                self._dt_nominal = dt
            elif dt < 2.0 * nominal:
                self._dt_nominal = nominal + 0.01 * (dt - nominal)
            elif dt > self.config.max_gap_factor * nominal:
                self.counts['input_gap'] += 1
        sample = (t, force_n, d_m, delta_dot_m_per_s)
        self._buffer.append(sample)
        if ev == EV_TOUCHDOWN:
            back = min(det.touchdown_back, len(self._buffer) - 1)
            self._pending = []
            self._start_contact(list(self._buffer)[-1 - back:])
        elif ev == EV_LIFTOFF:
            self._pending = []
            if self._active:
                self._finish_contact(det.liftoff_t)
        elif self._active:
            if det.liftoff_pending:
                self._pending.append(sample)
            else:
                if self._pending:
                    # The lift-off run broke. A foot cannot pull on the ground: a force this far
                    # below zero, between samples in contact, is a sensor glitch: dropped, counted.
                    floor = det.offset_n - det.threshold_n
                    for s in self._pending:
                        if s[1] < floor:
                            self.counts['force_glitch'] += 1
                        else:
                            self._accept(s)
                    self._pending = []
                self._accept(sample)
        return ev

    def push_arrays(self, t: FloatArray, force_n: FloatArray, d_m: FloatArray,
                    delta_dot_m_per_s: FloatArray | None = None) -> list[Estimate]:
        """Process whole arrays (shape (N,)); return the estimates finished meanwhile."""
        n0 = len(self.results)
        push = self.push
        if delta_dot_m_per_s is None:
            for ti, fi, di in zip(np.asarray(t, dtype=float).tolist(),
                                  np.asarray(force_n, dtype=float).tolist(),
                                  np.asarray(d_m, dtype=float).tolist(), strict=True):
                push(ti, fi, di)
        else:
            for ti, fi, di, vi in zip(np.asarray(t, dtype=float).tolist(),
                                      np.asarray(force_n, dtype=float).tolist(),
                                      np.asarray(d_m, dtype=float).tolist(),
                                      np.asarray(delta_dot_m_per_s, dtype=float).tolist(),
                                      strict=True):
                push(ti, fi, di, vi)
        return self.results[n0:]

    def finish(self, reason: str = 'data ended before lift-off') -> Estimate | None:
        """End of data: end a contact still open (no lift-off seen); return it or None.

        The estimate of what was seen of the contact is TRUNCATED with ``reason`` (or REJECTED,
        or UNRELIABLE, as at a lift-off, with ``reason`` first in its reason).
        """
        if not self._active:
            return None
        self._pending = []
        self._flush_held()
        return self._finish_contact(self._t_last, reason)


__all__ = ['MAX_ABS_DISPLACEMENT_M', 'MAX_ABS_FORCE_N', 'NEGATIVE_DAMPING_SIGMAS', 'STATUS_FINAL',
           'STATUS_IDENTIFYING', 'STATUS_NAMES', 'STATUS_REJECTED', 'STATUS_TRUNCATED',
           'STATUS_UNRELIABLE', 'ContactSignals', 'Estimate', 'IdentificationConfig',
           'LegIdentifier', 'StepTrace', 'TrailingRun', 'convergence', 'judge']
