"""Contact detection from the foot (ankle-spring) force, and the states of Fig. 2.

The HADE leg has no sole sensor; contact is detected by monitoring the ankle spring (Sec. 4.1).
Its incremental encoder starts at zero with the leg resting on the ground, so the raw force has
an offset (the pre-compression by the leg's weight). The detector therefore works as follows:

- **initialization** (Fig. 2): the first ``init_duration_s`` of data measure the initial force.
  The initial phase is given (``'contact'``: the leg rests on the ground under
  ``initial_load_n``, so ``offset = f_init - initial_load_n``; ``'swing'``: ``offset = f_init``)
  or decided (``'auto'``: contact if ``f_init - initial_offset_n`` is above the threshold,
  else swing with ``offset = f_init``).
  The initial force is the mean of the window's samples but its glitches: those further than
  ``max(10 min_threshold_n, 10 sigma)`` from the window's median, sigma its median absolute
  deviation over 0.6745 (counted ``initialization_glitch``).
  A contact under way at the start is never identified: it has no touchdown.
- **idle** (Fig. 2: reset, wait): right after a lift-off, for ``settle_s``, the spring is
  left to settle; then, as soon as the force is steady over ``steady_window_s``, the force
  offset and its noise are learned from the samples in the air ("the threshold was computed
  when the leg left the ground", Sec. 4.1):
  ``threshold_on = max(min_threshold_n, threshold_sigma * std)``, relative to the offset, and
  refined with every further sample in the air. A glitch never sets the offset or the noise:
  the steady window's samples far from its median (as in the initialization window) are left
  out of its steadiness, mean and std, and once an offset is learned (from a steady window, or
  from the initialization window of a leg in the air) a sample further below it than
  ``max(min_threshold_n, initial_load_n / 4)`` and the threshold of that moment enters no
  statistics (both counted ``air_glitch``; with ``offset_known`` too). One -300 N sample in the
  air used to set the threshold near 180 N, above every contact.
- **compute COM position** (Fig. 2): in the air, offset learned, waiting for touchdown; the
  caller tracks the COM / displacement reference meanwhile.
- **identify ground impedance** (Fig. 2): in contact.

A detector started while the robot runs (a node restarted mid-step) may be wrong about the
initial phase, and so about the offset. Two checks recover (counted in ``counts``): started as
in contact, a force that rose well above its lowest reading and is back there, steady, shows
that the leg was in the air at start (``started_in_air``: the start reading is the offset, the
contact it saw is not identified); and a force steady far below a learned offset (more than
``max(min_threshold_n, initial_load_n / 4)`` and the threshold of that moment) shows that the
offset was learned on the ground (``offset_relearned``). At most the first contact after the
start is lost, and counted so: with ``started_in_air`` it is the contact the detector saw as
the leg standing (a leg in the air whose force reads above the threshold at the start, as with
a force offset, in ``'auto'``), which is never silently lost (``legged-terrain identify`` reports
it).

Touchdown: ``force - offset > threshold_on`` for ``debounce_samples`` consecutive samples.
Lift-off: ``force - offset < hysteresis * threshold_on`` for ``debounce_samples`` samples
(hysteresis and debounce against chatter). The touchdown is dated back to the last in-air
sample before the crossing (at most ``lookback_s`` back; see :meth:`ContactDetector._rise_start`:
at or below the offset, or the swing's lower quartile when its samples sit above the offset),
so that the displacement reference of the contact is taken where the force was still zero; the
lift-off to the first sample of the confirming run.

Contact phases (as in ContactState.msg): COLLIDING from touchdown until the force passes its
first peak (falls ``collide_drop`` and more than the threshold below its running maximum, or
after ``colliding_max_s``);
STANCE; RECOVERING when the force falls below ``recover_fraction`` of the contact's peak (back
to STANCE above ``recover_fraction + 0.2``); SWING after lift-off.

Adaptive mode (``mode='adaptive'``): for foot sensors whose in-air reading is unknown, differs
per foot and drifts (raw counts, a sole sensor whose zero moves), that may hold their value
(a 500 Hz stream changing at 50 Hz) and see impacts bounce. Nothing in it is in newtons or
samples: every level is relative to what the force itself shows, every confirmation is a time.

- **start**: the first 0.2 s (at least ``init_duration_s`` and ten held values) give the start
  level and the noise (median step between held values). With ``initial_phase`` 'auto' or
  'contact' the robot stands: the leg is in contact (not identified) until the force settles,
  steady, below every steady level seen while standing by more than
  ``max(min_threshold_n, 5 noise)`` (slow sway never is a fall between two steady windows):
  that level is the in-air one, the lift-off is dated where the force reached it, and the
  highest force seen so far is the first contact range. Settled back at the start level after a
  large rise instead, the leg was in the air at start (``started_in_air``; that contact lost).
  'swing' takes the start level as the in-air one.
- **in-air level**: relearned in the air from every steady window (``air_window_s``, at least
  five held values; spread within 8 noise deviations or 5 % of the range, halves agreeing),
  as the mean of its older half; the noise follows slowly (``air_level_updates``).
- **thresholds**, above the in-air level: touchdown ``max(min_threshold_n,
  threshold_sigma * noise, on_fraction * range)``, lift-off ``max(hysteresis * that noise part,
  off_fraction * range)``, where the range is the median peak of the last five contacts.
- **touchdown**: above the threshold for ``touchdown_confirm_s`` and one held value; dated
  where the force left the in-air level (:meth:`ContactDetector._date_rise`): within the hold
  period before the first risen held value, where the line through the first two risen values
  meets the in-air level, or the middle of that window when the line says nothing (a rise
  faster than the sensor, or one that slowed down between them). **Lift-off**: below the
  lift-off threshold for ``max(liftoff_confirm_s, 2.5 hold periods)`` (a bounce seen through
  the hold is shorter); dated likewise where the held value reached the in-air level.
- **blind legs** (``relearned_blind``): in contact, two swings between a steady dwell far below
  the contact's peak and half the range above it mean the in-air level moved above the lift-off
  threshold: the lowest dwell becomes the in-air level. In the air, three rises above half the
  touchdown threshold that never passed it mean the range is too high: their median peak
  becomes the range. With several legs, :meth:`ContactDetector.relearn_from_peers` compares a
  leg that saw no touchdown for ``blind_after_s`` with the other legs' range.
"""

import bisect
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass
import itertools
import math

from hade_impedance.errors import ConfigError

# Fig. 2 states.
INITIALIZATION = 'initialization'
IDLE = 'idle'
COMPUTE_COM = 'compute_com_position'
IDENTIFY = 'identify_ground_impedance'

# Contact phases, same values as legged_terrain_msgs/ContactState.
PHASE_UNKNOWN = 0
PHASE_SWING = 1
PHASE_COLLIDING = 2
PHASE_STANCE = 3
PHASE_RECOVERING = 4
PHASE_NAMES = {0: 'unknown', 1: 'swing', 2: 'colliding', 3: 'stance', 4: 'recovering'}

# Results of ContactDetector.step.
EV_NONE = 0
EV_PHASE = 1          # phase changed, contact unchanged
EV_TOUCHDOWN = 2
EV_LIFTOFF = 3
EV_NON_FINITE = -1    # sample refused: force or time not finite, or |force| > MAX_ABS_FORCE_N
MAX_ABS_FORCE_N = 1e9  # no leg's force sensor reads more; squares of more overflow (1e154)
EV_NOT_INCREASING = -2  # sample refused: time not after the previous sample's


@dataclass(frozen=True)
class ContactConfig:
    """Parameters of the contact detector (forces in N, times in s).

    Attributes:
        initial_phase: 'auto', 'contact' or 'swing' (see module docstring).
        initial_load_n: static contact force at start when initial_phase is 'contact' (>= 0).
        initial_offset_n: force offset assumed before it is learned ('auto', 'contact' ignore it
            once learned).
        offset_known: the force reads ``initial_offset_n`` in the air (a sole or FSR sensor, as
            FROG-I's): the offset is never learned, only the in-air noise that sets the
            threshold, and a touchdown is detected even before the leg was ever seen in the air.
            False for HADE's ankle spring, whose incremental encoder has an unknown offset.
        init_duration_s: length of the initialization window (> 0).
        threshold_sigma: touchdown threshold in standard deviations of the in-air force (> 0).
        min_threshold_n: lower bound of the touchdown threshold (> 0).
        hysteresis: lift-off threshold as a fraction of the touchdown threshold, in (0, 1].
        debounce_samples: consecutive samples needed to confirm a change (>= 1).
        settle_s: time after lift-off before the offset is learned (>= 0).
        steady_window_s: window in which the in-air force must be steady before its mean is
            taken as the offset (> 0): the means of its two halves differ by less than
            ``max(steady_tol_n, 3 sigma sqrt(2 / half))``.
        steady_tol_n: smallest tolerance of that test, N (> 0).
        initial_liftoff_fraction: a contact under way at the start ends when the force falls
            by more than this fraction of the initial load (in (0, 1)): robust to an
            ``initial_load_n`` that is only approximately known.
        lookback_s: how far back the touchdown may be dated (>= 0).
        colliding_max_s: longest COLLIDING phase (> 0).
        collide_drop: fraction below the running peak that ends COLLIDING, in (0, 1).
        recover_fraction: fraction of the contact's peak force that starts RECOVERING, (0, 1).
        mode: ``'fig2'`` (HADE, the paper's Fig. 2: the offset and threshold learned when the
            leg leaves the ground; the fields above) or ``'adaptive'`` (a sensor with an
            unknown, drifting in-air reading: see "Adaptive mode" in the module docstring;
            uses ``initial_phase``, ``threshold_sigma``, ``min_threshold_n``, ``hysteresis``,
            the phase fields and the ones below).
        on_fraction: adaptive touchdown threshold as a fraction of the typical contact peak
            above the in-air level, in (0, 1).
        off_fraction: adaptive lift-off threshold, same fraction, in (0, on_fraction].
        touchdown_confirm_s: adaptive: time above the touchdown threshold that confirms a
            touchdown, s (>= 0).
        liftoff_confirm_s: adaptive: time below the lift-off threshold that confirms a lift-off
            (longer than a bounce plus one held sample), s (> 0).
        air_window_s: adaptive: window in which the in-air force must be steady to be taken as
            the in-air level, s (> 0; at least five held values are used).
        blind_after_s: adaptive: time without a touchdown after which a leg whose force swings
            over half the other legs' contact range re-learns (:meth:`relearn_from_peers`),
            s (> 0).

    """

    initial_phase: str = 'auto'
    initial_load_n: float = 0.0
    initial_offset_n: float = 0.0
    offset_known: bool = False
    init_duration_s: float = 0.05
    threshold_sigma: float = 5.0
    min_threshold_n: float = 2.0
    hysteresis: float = 0.5
    debounce_samples: int = 3
    settle_s: float = 0.02
    steady_window_s: float = 0.05
    steady_tol_n: float = 0.5
    initial_liftoff_fraction: float = 0.5
    lookback_s: float = 0.05
    colliding_max_s: float = 0.15
    collide_drop: float = 0.05
    recover_fraction: float = 0.5
    mode: str = 'fig2'
    on_fraction: float = 0.15
    off_fraction: float = 0.08
    touchdown_confirm_s: float = 0.004
    liftoff_confirm_s: float = 0.05
    air_window_s: float = 0.06
    blind_after_s: float = 2.0

    def __post_init__(self) -> None:
        """Validate the ranges."""
        if self.initial_phase not in ('auto', 'contact', 'swing'):
            raise ConfigError("initial_phase must be 'auto', 'contact' or 'swing', got "
                              f'{self.initial_phase!r}')
        if self.mode not in ('fig2', 'adaptive'):
            raise ConfigError(f"contact parameter mode must be 'fig2' or 'adaptive', got "
                              f'{self.mode!r}')
        checks = [
            ('initial_load_n', self.initial_load_n >= 0.0),
            ('initial_offset_n', math.isfinite(self.initial_offset_n)),
            ('init_duration_s', self.init_duration_s > 0.0),
            ('threshold_sigma', self.threshold_sigma > 0.0),
            ('min_threshold_n', self.min_threshold_n > 0.0),
            ('hysteresis', 0.0 < self.hysteresis <= 1.0),
            ('debounce_samples', self.debounce_samples >= 1),
            ('settle_s', self.settle_s >= 0.0),
            ('lookback_s', self.lookback_s >= 0.0),
            ('steady_window_s', self.steady_window_s > 0.0),
            ('steady_tol_n', self.steady_tol_n > 0.0),
            ('initial_liftoff_fraction', 0.0 < self.initial_liftoff_fraction < 1.0),
            ('colliding_max_s', self.colliding_max_s > 0.0),
            ('collide_drop', 0.0 < self.collide_drop < 1.0),
            ('recover_fraction', 0.0 < self.recover_fraction < 1.0),
            ('on_fraction', 0.0 < self.on_fraction < 1.0),
            ('off_fraction', 0.0 < self.off_fraction <= self.on_fraction),
            ('touchdown_confirm_s', self.touchdown_confirm_s >= 0.0),
            ('liftoff_confirm_s', self.liftoff_confirm_s > 0.0),
            ('air_window_s', self.air_window_s > 0.0),
            ('blind_after_s', self.blind_after_s > 0.0),
        ]
        for name, ok in checks:
            if not ok or not math.isfinite(float(getattr(self, name))):
                raise ConfigError(
                    f'contact parameter {name} out of range: {getattr(self, name)!r}')
        if (self.mode == 'fig2' and self.initial_phase == 'contact'
                and self.initial_load_n <= self.min_threshold_n):
            raise ConfigError("initial_phase 'contact' needs initial_load_n (the static load on "
                              f'the foot at start) above min_threshold_n={self.min_threshold_n} N,'
                              f' got {self.initial_load_n} N')


@dataclass(frozen=True)
class ContactEvent:
    """A phase change of one leg (what ContactState.msg carries). Times in s, forces in N."""

    leg: str
    phase: int
    step_index: int
    t: float
    touchdown_t: float
    force_n: float
    threshold_n: float


class ContactDetector:
    """Per-sample contact detector and Fig. 2 state machine for one leg (see module docstring).

    Call :meth:`step` with every control-loop sample in time order. After an ``EV_TOUCHDOWN``,
    ``touchdown_back`` is the number of samples back from the current one to the sample that
    dates the touchdown; after an ``EV_LIFTOFF``, ``liftoff_back`` is the number of samples
    back to the first sample of the confirming run. ``liftoff_pending`` is true while a lift-off
    run is being confirmed (those samples must not be used for identification unless the run
    breaks).
    """

    def __init__(self, config: ContactConfig | None = None) -> None:
        self.config = config or ContactConfig()
        c = self.config
        self._deb = c.debounce_samples
        # A steady force this far below the offset shows that the offset is not the in-air one.
        self._below_air_n = max(c.min_threshold_n, 0.25 * c.initial_load_n)
        # The threshold when the offset was learned (from a steady window, or from the
        # initialization window's noise for a leg in the air; 0 before).
        self._learned_threshold_n = 0.0
        self._below: deque[tuple[float, float]] = deque()   # steady run below the offset
        self.state = INITIALIZATION
        self.phase = PHASE_UNKNOWN
        self.in_contact = False
        self.offset_n = c.initial_offset_n
        self.threshold_n = c.min_threshold_n
        self.offset_learned = c.offset_known
        self.step_index = 0
        self.touchdown_t = math.nan
        self.liftoff_t = math.nan
        self.touchdown_back = 0
        self.liftoff_back = 0
        self.liftoff_pending = False
        self.peak_n = 0.0
        self.last_force_n = math.nan   # offset removed
        self.transition_t = math.nan
        self.transition_force_n = math.nan
        self.counts: Counter[str] = Counter()
        self._i = -1
        self._t_last = -math.inf
        self._t0 = math.nan
        self._init_values: list[float] = []
        self._run = 0
        self._run_start_i = 0
        self._run_start_t = 0.0
        # Swing samples of the last lookback_s (time s, index, raw force N): the touchdown is
        # dated on them.
        self._air: deque[tuple[float, int, float]] = deque()
        self._hist_t: list[float] = []   # recent times for dating the touchdown
        self._wn = 0
        self._wmean = 0.0
        self._wm2 = 0.0
        self._win: deque[tuple[float, float]] = deque()
        self._initial_contact = False
        self._liftoff_level = math.nan
        self._initial_load_n = 0.0
        self._min_force_n = math.inf
        self._rose = False
        self._init_adaptive()

    def event(self, leg: str) -> ContactEvent:
        """Return the current phase as a :class:`ContactEvent` (after a phase change)."""
        return ContactEvent(leg=leg, phase=self.phase, step_index=self.step_index,
                            t=self.transition_t, touchdown_t=self.touchdown_t,
                            force_n=self.transition_force_n, threshold_n=self.threshold_n)

    # -- helpers ---------------------------------------------------------------------------
    def _set_phase(self, phase: int, t: float, x: float) -> None:
        self.phase = phase
        self.transition_t = t
        self.transition_force_n = x

    def _enter_swing(self, t: float) -> None:
        self.in_contact = False
        self.state = IDLE
        self._wn = 0
        self._wmean = 0.0
        self._wm2 = 0.0
        self._run = 0
        # The lift-off's samples are no in-air ones: a touchdown before the force is back at
        # zero is dated by its own rise, not onto this contact's tail.
        self._air.clear()
        self._win.clear()
        self._initial_contact = False

    def _learned_threshold(self) -> float:
        std = math.sqrt(self._wm2 / (self._wn - 1)) if self._wn > 1 else 0.0
        return max(self.config.min_threshold_n, self.config.threshold_sigma * std)

    def _inliers(self, values: list[float]) -> list[float]:
        """Return ``values`` but its glitches, in order: those far from the window's median.

        Far: more than ``max(10 min_threshold_n, 10 sigma)``, sigma the median absolute
        deviation from the median over 0.6745 (robust: one glitch sets neither). A -500 N
        sample must not shift the offset, nor inflate the noise that sets the threshold, and
        lose every contact after it; every sample of a clean window is kept.
        """
        if max(values) - min(values) <= 10.0 * self.config.min_threshold_n:
            return values       # no sample can be beyond the band: no sorting (every sample)
        ordered = sorted(values)
        median = ordered[len(ordered) // 2]
        deviations = sorted(abs(v - median) for v in ordered)
        sigma = deviations[len(deviations) // 2] / 0.6745
        band = max(10.0 * self.config.min_threshold_n, 10.0 * sigma)
        if ordered[-1] - median <= band and median - ordered[0] <= band:
            return values
        return [v for v in values if abs(v - median) <= band]

    def _finish_initialization(self, t: float) -> int:
        c = self.config
        # The mean of the window's samples but its glitches (see _inliers).
        inliers = self._inliers(self._init_values)
        if len(inliers) < len(self._init_values):
            self.counts['initialization_glitch'] += len(self._init_values) - len(inliers)
        f_init = sum(inliers) / len(inliers)
        self._init_values = []
        if c.initial_phase == 'contact':
            self.offset_n = f_init - c.initial_load_n
            contact = True
        elif c.initial_phase == 'swing':
            if not c.offset_known:
                self.offset_n = f_init
            self.offset_learned = True
            contact = False
        else:
            contact = f_init - self.offset_n > c.min_threshold_n
            if not contact and not c.offset_known:
                # In the air from the start: the initialization window gives the offset.
                self.offset_n = f_init
                self.offset_learned = True
        if not contact and self.offset_learned:
            # The offset of the window is a learned one: from here on, a sample far below it
            # (a glitch) stays out of the in-air statistics, as after a lift-off (_step_swing);
            # far: beyond the threshold the window's noise gives.
            n = len(inliers)
            var = sum((v - f_init) ** 2 for v in inliers) / (n - 1) if n > 1 else 0.0
            self._learned_threshold_n = max(c.min_threshold_n,
                                            c.threshold_sigma * math.sqrt(var))
        x = f_init - self.offset_n
        if contact:
            self.in_contact = True
            self._initial_contact = True
            load = c.initial_load_n if c.initial_phase == 'contact' else x
            self._liftoff_level = x - c.initial_liftoff_fraction * load
            self._initial_load_n = load
            self._min_force_n = f_init
            self.peak_n = x
            self._set_phase(PHASE_STANCE, t, x)
            # The leg rests in its initial position: stays in INITIALIZATION until lift-off.
        else:
            self._set_phase(PHASE_SWING, t, x)
            self.state = COMPUTE_COM if self.offset_learned else IDLE
            self.liftoff_t = t
        return EV_PHASE

    # -- the per-sample step ------------------------------------------------------------------
    def step(self, t: float, force_n: float) -> int:
        """Process one sample (time s, raw force N); return an ``EV_*`` code."""
        if not (math.isfinite(t) and math.isfinite(force_n)):
            self.counts['non_finite'] += 1
            return EV_NON_FINITE
        if abs(force_n) > MAX_ABS_FORCE_N:
            self.counts['out_of_range'] += 1
            return EV_NON_FINITE
        if t <= self._t_last:
            self.counts['not_increasing'] += 1
            return EV_NOT_INCREASING
        self._t_last = t
        self._i += 1
        i = self._i
        c = self.config
        hist = self._hist_t
        hist.append(t)
        if len(hist) > 4096:
            del hist[:2048]

        if c.mode == 'adaptive':
            return self._step_adaptive(i, t, force_n)
        if self.state == INITIALIZATION and self.phase == PHASE_UNKNOWN:
            if not self._init_values:
                self._t0 = t
            self._init_values.append(force_n)
            if t - self._t0 >= c.init_duration_s:
                return self._finish_initialization(t)
            return EV_NONE

        x = force_n - self.offset_n
        self.last_force_n = x
        if self.in_contact:
            return self._step_contact(i, t, x)
        return self._step_swing(i, t, force_n, x)

    def _step_contact(self, i: int, t: float, x: float) -> int:
        c = self.config
        if (self._initial_contact and not self.offset_learned
                and self._initial_contact_was_air(t, x + self.offset_n)):
            start_t = self._win[0][0]
            self.counts['started_in_air'] += 1
            self.liftoff_back = 0
            self.liftoff_t = start_t
            self.liftoff_pending = False
            self._learn_offset()
            self.in_contact = False
            self._initial_contact = False
            self._run = 0
            self._air.clear()
            self._set_phase(PHASE_SWING, start_t, 0.0)
            return EV_LIFTOFF
        level = c.hysteresis * self.threshold_n
        if self._initial_contact and self._liftoff_level > level and not c.offset_known:
            # The offset under the initial load is only estimated: a relative drop ends it.
            level = self._liftoff_level
        if x < level:
            if self._run == 0:
                self._run_start_i = i
                self._run_start_t = t
            self._run += 1
            self.liftoff_pending = True
            if self._run >= self._deb:
                self.liftoff_back = i - self._run_start_i
                self.liftoff_t = self._run_start_t
                self.liftoff_pending = False
                self._enter_swing(t)
                self._set_phase(PHASE_SWING, self._run_start_t, x)
                self._run = 0
                return EV_LIFTOFF
            return EV_NONE
        self._run = 0
        self.liftoff_pending = False
        return self._update_contact_phase(t, x)

    def _update_contact_phase(self, t: float, x: float) -> int:
        """Follow COLLIDING, STANCE and RECOVERING in contact; return EV_PHASE on a change."""
        c = self.config
        if x > self.peak_n:
            self.peak_n = x
        phase = self.phase
        new = phase
        if phase == PHASE_COLLIDING:
            # Past the first peak: a drop that is both relative and larger than the noise.
            if ((x < (1.0 - c.collide_drop) * self.peak_n and self.peak_n - x > self.threshold_n)
                    or t - self.touchdown_t >= c.colliding_max_s):
                new = PHASE_STANCE
        elif phase == PHASE_STANCE:
            if x < c.recover_fraction * self.peak_n and self.state == IDENTIFY:
                new = PHASE_RECOVERING
        elif phase == PHASE_RECOVERING:
            if x > (c.recover_fraction + 0.2) * self.peak_n:
                new = PHASE_STANCE
        if new != phase:
            self._set_phase(new, t, x)
            return EV_PHASE
        return EV_NONE

    def _step_swing(self, i: int, t: float, force_n: float, x: float) -> int:
        c = self.config
        if x > self.threshold_n and self.offset_learned:
            if self._run == 0:
                self._run_start_i = i
            self._run += 1
            if self._run >= self._deb:
                hist = self._hist_t
                self.touchdown_back = i - self._rise_start(self._run_start_i)
                back_index = len(hist) - 1 - self.touchdown_back
                self.touchdown_t = hist[back_index] if back_index >= 0 else t
                self.in_contact = True
                self.state = IDENTIFY
                self.step_index += 1
                self.peak_n = x
                self._run = 0
                self._set_phase(PHASE_COLLIDING, self.touchdown_t, x)
                return EV_TOUCHDOWN
            return EV_NONE
        self._run = 0
        air = self._air
        air.append((t, i, force_n))
        while t - air[0][0] > c.lookback_s:
            air.popleft()
        if self._learned_threshold_n > 0.0:
            if x < -max(self._below_air_n, self._learned_threshold_n):
                if c.offset_known:
                    # The in-air reading is known: a sample far below it is a glitch, kept
                    # out of the noise that sets the threshold.
                    self.counts['air_glitch'] += 1
                    return EV_NONE
                # Well below the in-air reading: a glitch (never steady there), or the offset
                # was learned with the foot on the ground (a node started mid-contact took a
                # stance for a lift-off). Learn it again, here in the air, once the force has
                # been steady there. Meanwhile, these samples stay out of the statistics.
                if self._steady(t, force_n, self._below):
                    self.counts['offset_relearned'] += 1
                    self._win = self._below
                    self._below = deque()
                    self._learn_offset()
                return EV_NONE
            if self._below:
                # Back at the offset: the run below it was a glitch, left out of the statistics.
                self.counts['air_glitch'] += len(self._below)
                self._below.clear()
        # Learn the in-air offset and noise once the spring has settled (Sec. 4.1).
        if self.state == COMPUTE_COM:
            self._wn += 1
            delta = force_n - self._wmean
            self._wmean += delta / self._wn
            self._wm2 += delta * (force_n - self._wmean)
            if not c.offset_known:
                self.offset_n = self._wmean
            self.threshold_n = self._learned_threshold()
        elif t - self.liftoff_t >= c.settle_s and self._steady(t, force_n):
            self._learn_offset()
        return EV_NONE

    def _rise_start(self, run_start_i: int) -> int:
        """Return the index of the last in-air sample before the touchdown's run (fig2 mode).

        The last swing sample of the last ``lookback_s`` at or below the in-air level: the
        offset, or the lower quartile of the older half of those samples when it is higher
        (the offset is a mean: quantized in-air samples read a hair above it, and a spring that
        settled higher after a lift-off reads above it until the offset is learned again). The
        quartile, not the median: a reading that dithers between two quantization levels in
        the air keeps the lower one as the in-air level (its last sample is the last one
        certainly in the air). Without one, the sample before the run.
        """
        air = [(j, v - self.offset_n) for _, j, v in self._air if j < run_start_i]
        if not air:
            return run_start_i - 1
        older = sorted(x for _, x in air[:max(1, len(air) // 2)])
        level = max(0.0, older[len(older) // 4])
        for j, x in reversed(air):
            if x <= level:
                return j
        return run_start_i - 1

    def _steady(self, t: float, force_n: float, win: deque | None = None) -> bool:
        """Add a raw sample to a window (default: the offset's); return whether it is steady."""
        c = self.config
        win = self._win if win is None else win
        win.append((t, force_n))
        while win and t - win[0][0] > c.steady_window_s:
            win.popleft()
        if len(win) < 6 or t - win[0][0] < 0.9 * c.steady_window_s:
            return False
        # A glitch neither makes nor breaks a steady window (see _inliers).
        values = self._inliers([v for _, v in win])
        n = len(values)
        if n < 6:
            return False
        half = n // 2
        m1 = sum(values[:half]) / half
        m2 = sum(values[half:]) / (n - half)
        # Noise from successive differences: insensitive to a trend or a bounce.
        noise_var = sum((b - a) ** 2 for a, b in zip(values[:-1], values[1:],
                                                      strict=True)) / (2 * (n - 1))
        tol = max(c.steady_tol_n, 3.0 * math.sqrt(noise_var * 2.0 / half))
        return abs(m2 - m1) < tol

    def _learn_offset(self) -> None:
        """Take the steady window as the foot in the air: its mean is the offset.

        The mean and the noise of the window's samples but its glitches (see _inliers),
        counted ``air_glitch``.
        """
        window = [v for _, v in self._win]
        values = self._inliers(window)
        if len(values) < len(window):
            self.counts['air_glitch'] += len(window) - len(values)
        n = len(values)
        mean = sum(values) / n
        self._wn = n
        self._wmean = mean
        self._wm2 = sum((v - mean) ** 2 for v in values)
        if not self.config.offset_known:
            self.offset_n = mean
        self.threshold_n = self._learned_threshold()
        self._learned_threshold_n = self.threshold_n
        self.offset_learned = True
        self.state = COMPUTE_COM
        self._win.clear()

    def _initial_contact_was_air(self, t: float, force_n: float) -> bool:
        """Return whether the force shows that the leg was in the air at start.

        A node started mid-step (not with the robot) may start in the air although told that
        the leg rests on the ground; the offset it assumed is then wrong by the load and the
        initial lift-off never comes. The force is lowest in the air: once it has risen well
        above its lowest reading (a landing) and is back there, steady, the leg is in the air.
        """
        c = self.config
        if force_n < self._min_force_n:
            self._min_force_n = force_n
        above = force_n - self._min_force_n
        if above > c.initial_liftoff_fraction * self._initial_load_n:
            self._rose = True
        if not self._rose or above > max(c.min_threshold_n, c.steady_tol_n):
            self._win.clear()
            return False
        return self._steady(t, force_n)

    # -- adaptive mode (see the module docstring) ----------------------------------------------
    def _init_adaptive(self) -> None:
        self.liftoff_threshold_n = self.config.hysteresis * self.threshold_n
        self.noise_n = math.nan          # in-air noise (standard deviation), force units
        self.range_n = math.nan          # typical contact peak above the in-air level
        self._peaks: deque[float] = deque(maxlen=5)
        self._cp: deque[tuple[float, float]] = deque()     # changes of the (held) value
        self._recent: deque[tuple[float, float]] = deque()  # samples of the steady window
        self._prev_value = math.nan
        self._dt = math.nan
        self._hold = 0.0                 # period of the sensor's value changes, s

        self._start_level = math.nan
        self._start_max = -math.inf
        self._init_order: list[float] = []
        self._last3: deque[float] = deque(maxlen=3)   # the last three samples (glitch filter)
        self._quiet_lo = math.inf        # peer watch: filtered force range since a touchdown
        self._quiet_hi = -math.inf
        self._last_touchdown_event_t = math.nan
        self._stand_min = math.nan       # lowest steady level while standing at start

        self._next_steady_t = -math.inf
        self._low_level = math.inf       # stuck-contact watch: lowest steady dwell (raw)
        self._low_seen = False
        self._swings = 0
        self._rises: list[float] = []    # stuck-swing watch: peaks of rises below threshold
        self._rise_max = math.nan
        self._above_t = -math.inf        # last sample above the touchdown threshold
        self._rise_t = -math.inf         # first sample above it, bounces included

    @property
    def hold_period_s(self) -> float:
        """Return the learned period of the sensor's value changes (sample-and-hold), s.

        0.0 until the adaptive mode has seen its value change a few times, and always in the
        fig2 mode (which learns none); about the sample period for a sensor without hold.
        """
        return self._hold

    def _hold_s(self) -> float:
        """Return the period of the sensor's value changes, s (the sample period if no hold)."""
        dt = self._dt if math.isfinite(self._dt) else 1e-3
        return max(dt, self._hold)

    def _update_hold(self) -> None:
        """Estimate the hold period from the last 16 value changes (when one more arrived)."""
        cp = self._cp
        if len(cp) < 4:
            return
        times = [ct for ct, _ in itertools.islice(reversed(cp), 17)]
        # The lower quartile: a quiet sensor repeats values, and plateaus have no changes.
        gaps = sorted(a - b for a, b in zip(times[:-1], times[1:], strict=True))
        self._hold = gaps[len(gaps) // 4]

    def _window_noise(self, since: float) -> float:
        """Return the noise of the held values after ``since`` from their successive steps."""
        values = [v for ct, v in self._cp if ct >= since]
        if len(values) < 5:
            return 0.0
        # Median absolute step / (sqrt(2) * 0.6745): one edge in the window does not count.
        steps = sorted(abs(b - a) for a, b in zip(values[:-1], values[1:], strict=True))
        return steps[len(steps) // 2] / 0.954

    def _set_margins(self) -> None:
        """Set the touchdown and lift-off thresholds from the noise and the observed range."""
        c = self.config
        sigma = self.noise_n if math.isfinite(self.noise_n) else 0.0
        on = max(c.min_threshold_n, c.threshold_sigma * sigma)
        off = c.hysteresis * on
        if math.isfinite(self.range_n):
            on = max(on, c.on_fraction * self.range_n)
            off = max(off, c.off_fraction * self.range_n)
        self.threshold_n = on
        self.liftoff_threshold_n = off

    def _edge_margin(self) -> float:
        """Return how far above the in-air level a held value is no longer in the air."""
        sigma = self.noise_n if math.isfinite(self.noise_n) else 0.0
        rng = self.range_n if math.isfinite(self.range_n) else 0.0
        return min(max(3.0 * sigma, 0.03 * rng), 0.8 * self.threshold_n)

    def _steady_level(self, t: float, span: float, scale: float = math.nan) -> float:
        """Return the level of the steady window (its older half's mean), or NaN.

        Steady: the window spans ``span``, its spread is within 8 noise deviations (or 5 % of
        the range; ``scale`` replaces the range before one is known) and the means of its halves
        agree within the noise of held-value means. The noise is the learned one (allowed to
        grow twofold per window): a window's own steps would take a ramp for noise.
        Evaluated at most every 10 ms (the window moves little in between).
        """
        win = self._recent
        if t < self._next_steady_t or len(win) < 4 or t - win[0][0] < 0.9 * span:
            return math.nan
        self._next_steady_t = t + 0.01
        values = [v for _, v in win]
        sigma = self.noise_n if math.isfinite(self.noise_n) else 0.0
        sigma = max(sigma, min(self._window_noise(win[0][0]), 2.0 * sigma))
        rng = self.range_n if math.isfinite(self.range_n) else scale
        if not math.isfinite(rng):
            rng = max(0.0, self._stand_min - sum(values) / len(values))
        floor = 1e-9 * max(1.0, abs(values[-1]))
        if max(values) - min(values) > max(8.0 * sigma, 0.05 * rng, floor):
            return math.nan
        distinct = 1 + sum(1 for a, b in zip(values[:-1], values[1:], strict=True) if a != b)
        half = len(values) // 2
        m1 = sum(values[:half]) / half
        m2 = sum(values[half:]) / (len(values) - half)
        if abs(m2 - m1) > max(3.0 * sigma * math.sqrt(4.0 / distinct), 0.03 * rng, floor):
            return math.nan
        # The older half: the start of a rise in the newest samples does not lift the level.
        return m1

    def _samples_back(self, when: float) -> int:
        """Return how many samples back the last sample at or before ``when`` lies."""
        hist = self._hist_t
        index = bisect.bisect_right(hist, when) - 1
        return len(hist) - 1 - max(index, 0)

    def _date_rise(self, rise_t: float) -> float:
        """Date a touchdown where the held value first rose from the in-air level, s.

        The rise: the held values above the in-air level (by the edge margin) before the first
        one above the threshold, each lower than the next by more than the noise (a value that
        is not is a plateau: the local in-air level, drifted above the learned one). A rise
        separated from it by a short stretch in the air, that rose twice the margin, is the
        impact before a bounce: the touchdown is its rise. The force left the in-air level
        between the last in-air value and the first risen one: within one hold period (the
        window). The line through the first two risen values, back to the in-air level, says
        where in it; a line that points before the window is a rise that slowed down between
        them (the impact's peak came first), and then nothing says where: the window's middle.
        """
        margin = self._edge_margin()
        level = self.offset_n + margin
        sigma = self.noise_n if math.isfinite(self.noise_n) else 0.0
        step = max(2.0 * sigma, 0.5 * margin)
        tolerance = max(self.config.liftoff_confirm_s, 2.5 * self._hold_s())
        hold = self._hold_s()
        # A held sensor: its value changes every few samples (else every sample is a value).
        held = hold > 2.5 * (self._dt if math.isfinite(self._dt) else hold)
        cp = list(self._cp)
        k = len(cp) - 1
        while k >= 0 and cp[k][0] > rise_t:
            k -= 1
        a = -1
        j = k
        plateau = False
        while j >= 0 and cp[j][1] > level:
            if held and a >= 0 and cp[a][1] - cp[j][1] <= step:
                plateau = True
                break
            a = j
            j -= 1
        if plateau and a + 1 < len(cp):
            # The value at a is on the plateau too: the rise starts after it.
            base = cp[a][1]
            a += 1
        elif a <= 0:
            return rise_t
        else:
            base = self.offset_n
            # Earlier rises separated from it by a short stretch in the air are bounces, if
            # they rose twice the margin for a held value, past the lift-off threshold for a
            # sample (a noise blip does not; one held value is all that a held impact shows).
            precursor = 2.0 * margin if held else self.liftoff_threshold_n
            while True:
                while j >= 0 and cp[j][1] <= level:
                    j -= 1
                if j < 0 or cp[a][0] - cp[j + 1][0] > tolerance:
                    break
                top = -math.inf
                first = j
                while j >= 0 and cp[j][1] > level:
                    top = max(top, cp[j][1])
                    first = j
                    j -= 1
                if top - self.offset_n <= precursor or first == 0:
                    break
                a = first

        a_t, a_v = cp[a]
        if held:
            # The last in-air value was sampled at its change, or re-sampled one hold period
            # before the risen one: the window.
            reach = far = min(a_t - cp[a - 1][0], hold)
            estimate = a_t - 0.5 * reach
        else:
            # Every sample is a value: the rise's first ones hide in the noise, up to 10 ms.
            reach = max(0.75 * hold, 0.01)
            far = 2.0 * max(hold, 0.005)
            estimate = a_t - 0.5 * hold
        later = [(bt, bv) for bt, bv in cp[a + 1:] if bt >= a_t + max(0.9 * hold, 0.004)]
        rise_a = a_v - base
        # Held: a line only through a rise clearly above the noise of the two values, and
        # allowed three standard deviations of its foot (from that noise) beyond the window.
        noise = sigma if held else 0.0
        if later and rise_a > 0.0 and later[0][1] - a_v > 3.0 * math.sqrt(2.0) * noise:
            b_t, b_v = later[0]
            since = rise_a * (b_t - a_t) / (b_v - a_v)
            ratio = since / (b_t - a_t)
            # (Linearized: valid for a small excess; a quarter of the window at most.)
            slack = min(3.0 * noise * (b_t - a_t) / (b_v - a_v) * math.hypot(1.0 + ratio, ratio),
                        0.25 * far)
            if since <= far + slack:
                estimate = a_t - min(since, reach)
        return min(a_t, estimate)

    def _date_fall(self, run_start_t: float) -> float:
        """Date a lift-off where the held value reached the in-air level, s (as _date_rise)."""
        level = self.offset_n + self._edge_margin()
        cp = list(self._cp)
        e = 0
        while e < len(cp) and (cp[e][0] < run_start_t or cp[e][1] > level):
            e += 1
        if e >= len(cp) or e == 0:
            return run_start_t
        z_t, z_v = cp[e - 1]
        hold = self._hold_s()
        # The value in effect one hold period (4 ms at least) before: a held value is seen
        # from its change on, and was last sampled one hold period before the next change.
        p_t = z_t - max(hold, 0.004)
        earlier = [pv for pt, pv in cp[:e - 1] if pt <= p_t]
        estimate = 0.5 * (z_t + cp[e][0])
        if earlier and earlier[-1] > z_v:
            estimate = z_t + (z_v - self.offset_n) * (z_t - p_t) / (earlier[-1] - z_v)
        return max(z_t, min(estimate, cp[e][0]))

    def _step_adaptive(self, i: int, t: float, force_n: float) -> int:
        c = self.config
        if i > 0:
            gap = t - self._hist_t[-2]
            self._dt = gap if not math.isfinite(self._dt) else 0.99 * self._dt + 0.01 * gap
        if force_n != self._prev_value:
            self._cp.append((t, force_n))
            while len(self._cp) > 8 and t - self._cp[0][0] > 1.0:
                self._cp.popleft()
            self._update_hold()
        self._prev_value = force_n
        hold = self._hold_s()
        span = max(c.air_window_s, 5.0 * hold)
        self._last3.append(force_n)
        if len(self._last3) == 3:
            filtered = sorted(self._last3)[1]
            self._quiet_lo = min(self._quiet_lo, filtered)
            self._quiet_hi = max(self._quiet_hi, filtered)
        if not math.isfinite(self._last_touchdown_event_t):
            self._last_touchdown_event_t = t
        win = self._recent
        win.append((t, force_n))
        while t - win[0][0] > span:
            win.popleft()
        if self.phase == PHASE_UNKNOWN:
            return self._adaptive_initialization(t, force_n, hold)
        if self.state == INITIALIZATION:
            return self._adaptive_start_contact(t, force_n, span)
        x = force_n - self.offset_n
        self.last_force_n = x
        if self.in_contact:
            return self._adaptive_contact(i, t, x, span, hold)
        return self._adaptive_swing(i, t, force_n, x, span, hold)

    def _adaptive_initialization(self, t: float, force_n: float, hold: float) -> int:
        """Collect the start window; the robot is taken as standing unless told 'swing'."""
        c = self.config
        if not self._init_values:
            self._t0 = t
        self._init_values.append(force_n)
        if t - self._t0 < max(c.init_duration_s, 0.2, 10.0 * hold):
            return EV_NONE
        self._init_order = self._init_values
        values = sorted(self._init_values)
        self._init_values = []
        self._start_level = values[len(values) // 2]
        self._stand_min = self._start_level
        # The largest median of three successive samples: one glitch does not set the range.
        raw = self._init_order
        self._start_max = max(sorted(raw[k:k + 3])[1] for k in range(max(1, len(raw) - 2))) \
            if len(raw) >= 3 else values[-1]
        self.noise_n = self._window_noise(self._t0)
        self._set_margins()
        if c.initial_phase == 'swing':
            self.offset_n = self._start_level
            self.offset_learned = True
            self.state = COMPUTE_COM
            self.liftoff_t = t
            self._set_phase(PHASE_SWING, t, 0.0)
        else:
            # Standing: the in-air reading is unknown until the foot is lifted.
            self.in_contact = True
            self._initial_contact = True
            self._set_phase(PHASE_STANCE, t, 0.0)
        return EV_PHASE

    def _adaptive_start_contact(self, t: float, force_n: float, span: float) -> int:
        """Standing at start: wait for the force to settle well below, or back at, the start.

        Settled well below every steady level seen so far: the foot was lifted; that level is
        the in-air one. Back at the start level after a large rise: the foot was in the air at
        start and the rise was a contact (lost; counted as ``started_in_air``).
        """
        c = self.config
        self._start_max = max(self._start_max, sorted(self._last3)[1])
        level = self._steady_level(t, span)
        if not math.isfinite(level):
            return EV_NONE
        sigma = self.noise_n

        drop = max(c.min_threshold_n, 5.0 * sigma)
        rose = self._start_max - self._start_level
        if level < self._stand_min - drop:
            # A fall between two steady windows: slow sway while standing never is one.
            self.range_n = self._start_max - level
        elif rose > max(2.0 * drop, 20.0 * sigma) and abs(level - self._start_level) < drop:
            self.counts['started_in_air'] += 1
            self.range_n = rose
        else:
            self._stand_min = min(self._stand_min, level)
            return EV_NONE
        self.offset_n = level
        self.offset_learned = True
        self._peaks.append(self.range_n)
        self._set_margins()
        # The peer watch starts here: standing is no swing of the force.
        self._last_touchdown_event_t = t
        self._quiet_lo = math.inf
        self._quiet_hi = -math.inf
        lift = self._date_fall(self._recent[0][0] - 1.0)
        return self._adaptive_liftoff(t, lift)

    def _adaptive_liftoff(self, t: float, lift: float) -> int:
        self.liftoff_t = lift
        self.liftoff_back = self._samples_back(lift)
        self.liftoff_pending = False
        self.in_contact = False
        self._initial_contact = False
        self.state = COMPUTE_COM
        self._run = 0
        self._rises = []
        self._rise_max = math.nan
        self._set_phase(PHASE_SWING, lift, self.last_force_n)
        return EV_LIFTOFF

    def _adaptive_contact(self, i: int, t: float, x: float, span: float, hold: float) -> int:
        c = self.config
        if x < self.liftoff_threshold_n:
            if self._run == 0:
                self._run_start_i = i
                self._run_start_t = t
            self._run += 1
            self.liftoff_pending = True
            # Confirmed in time, longer than a bounce seen through the sample-and-hold.
            if (t - self._run_start_t >= max(c.liftoff_confirm_s, 2.5 * hold)
                    and self._run >= 2):
                self._peaks.append(self.peak_n)
                self.range_n = sorted(self._peaks)[len(self._peaks) // 2]
                self._set_margins()
                return self._adaptive_liftoff(t, self._date_fall(self._run_start_t))
            return EV_NONE
        self._run = 0
        self.liftoff_pending = False
        self._watch_contact(t, x, span)
        return self._update_contact_phase(t, x)

    def _watch_contact(self, t: float, x: float, span: float) -> None:
        """Re-learn the in-air level of a leg that swings but never lifts off (blind leg).

        A steady dwell far below the contact's peak followed by a rise of half the range,
        twice in one contact, is a gait the detector does not see: the in-air level has moved
        above the lift-off threshold. The lowest dwell becomes the in-air level.
        """
        rng = self.range_n
        level = self._steady_level(t, span)
        if math.isfinite(level) and level - self.offset_n < self.peak_n - 0.6 * rng:
            self._low_seen = True
            self._low_level = min(self._low_level, level)
        elif self._low_seen and x > self._low_level - self.offset_n + 0.5 * rng:
            self._low_seen = False
            self._swings += 1
            if self._swings >= 2:
                self.counts['relearned_blind'] += 1
                self.offset_n = self._low_level
                self._low_level = math.inf
                self._swings = 0
                self._set_margins()

    def _adaptive_swing(self, i: int, t: float, force_n: float, x: float, span: float,
                        hold: float) -> int:
        c = self.config
        if x > self.threshold_n:
            if self._run == 0:
                self._run_start_i = i
                self._run_start_t = t
                if t - self._above_t > max(c.liftoff_confirm_s, 2.5 * hold):
                    self._rise_t = t
            self._run += 1
            self._above_t = t
            # Confirmed in time, and by the next held value (what dates the rise).
            if (t - self._run_start_t >= max(c.touchdown_confirm_s, hold - 0.5 * self._dt)
                    and self._run >= 2):
                # A bounce right after the impact broke the run: the rise dates the touchdown.
                td = self._date_rise(self._rise_t)
                self.touchdown_t = td
                self.touchdown_back = self._samples_back(td)
                self._last_touchdown_event_t = t
                self._quiet_lo = math.inf
                self._quiet_hi = -math.inf
                self.in_contact = True
                self.state = IDENTIFY
                self.step_index += 1
                self.peak_n = x
                self._run = 0
                self._low_seen = False
                self._low_level = math.inf
                self._swings = 0
                self._set_phase(PHASE_COLLIDING, td, x)
                return EV_TOUCHDOWN
            return EV_NONE
        self._run = 0
        level = self._steady_level(t, span)
        if math.isfinite(level):
            if level != self.offset_n:
                self.counts['air_level_updates'] += 1
            self.offset_n = level
            noise = self._window_noise(self._recent[0][0])
            if not math.isfinite(self.noise_n) or self.noise_n <= 0.0:
                self.noise_n = noise
            else:
                # Slowly, and bounded: one window's estimate (five held values) is rough.
                self.noise_n += 0.05 * (min(noise, 1.5 * self.noise_n) - self.noise_n)
            self._set_margins()
            x = force_n - level
        self._watch_swing(x)
        return EV_NONE

    def relearn_from_peers(self, t: float, peer_range_n: float) -> int:
        """Re-learn a blind leg from the other legs' typical contact range (adaptive mode).

        A leg that saw no touchdown for ``blind_after_s`` while its own force (median of three
        samples) swung over more than half of ``peer_range_n`` (the other legs' range, same
        units) is blind: its lowest force since is taken as the in-air level and the others'
        range as its own (counted as ``relearned_blind``). Not while the leg still stands at the
        start (its in-air level not seen yet), nor in fig2 mode. Returns ``EV_NONE``.
        """
        c = self.config
        if (c.mode != 'adaptive' or self.state == INITIALIZATION
                or not math.isfinite(peer_range_n) or peer_range_n <= 0.0
                or not math.isfinite(self._last_touchdown_event_t)
                or t - self._last_touchdown_event_t < c.blind_after_s
                or self._quiet_hi - self._quiet_lo <= 0.5 * peer_range_n):
            return EV_NONE
        self.counts['relearned_blind'] += 1
        self.offset_n = self._quiet_lo
        self.offset_learned = True
        self.range_n = peer_range_n      # its own swing may hold the glitch that blinded it
        self._peaks.clear()
        self._peaks.append(self.range_n)
        self._rises = []
        self._set_margins()
        self._last_touchdown_event_t = t
        self._quiet_lo = math.inf
        self._quiet_hi = -math.inf
        return EV_NONE

    def _watch_swing(self, x: float) -> None:
        """Re-learn the range of a leg whose force rises but never past the threshold.

        Three rises above half the touchdown threshold in one swing, none confirmed, are
        contacts the threshold is too high for: their median peak becomes the range.
        """
        if x > 0.5 * self.threshold_n:
            self._rise_max = x if not math.isfinite(self._rise_max) else max(self._rise_max, x)
            return
        if math.isfinite(self._rise_max) and x < self.liftoff_threshold_n:
            self._rises.append(self._rise_max)
            self._rise_max = math.nan
            if len(self._rises) >= 3:
                self.counts['relearned_blind'] += 1
                self.range_n = sorted(self._rises)[1]
                self._peaks.clear()
                self._peaks.append(self.range_n)
                self._rises = []
                self._set_margins()


class LegContacts:
    """The contact detectors of several legs, stepped as the contact_detector node steps them.

    In the adaptive mode a leg re-learns from the other legs (``relearn_from_peers``, with the
    median contact range of the others) every :attr:`PEER_CHECK_SAMPLES` of its own samples, so
    that no state leaves it blind while they see contacts.
    """

    PEER_CHECK_SAMPLES = 64

    def __init__(self, legs: Sequence[str], config: ContactConfig) -> None:
        """Start one detector per leg, in the order given."""
        self.config = config
        self.detectors = {leg: ContactDetector(config) for leg in legs}
        self._samples = dict.fromkeys(legs, 0)

    def step(self, leg: str, t: float, force_n: float) -> tuple[int, list[ContactEvent]]:
        """Step ``leg``'s detector with one sample (s, N).

        Returns:
            The detector's ``EV_*`` code (negative: the sample was refused) and the phase
            changes it led to, in order (a peer re-learning can add one).
        """
        det = self.detectors[leg]
        ev = det.step(t, force_n)
        if ev < 0:
            return ev, []
        events = [det.event(leg)] if ev != EV_NONE else []
        if self.config.mode == 'adaptive' and len(self.detectors) > 1:
            self._samples[leg] += 1
            if self._samples[leg] % self.PEER_CHECK_SAMPLES == 0:
                peers = sorted(d.range_n for other, d in self.detectors.items()
                               if other != leg and math.isfinite(d.range_n))
                if peers and det.relearn_from_peers(t, peers[len(peers) // 2]) != EV_NONE:
                    events.append(det.event(leg))
        return ev, events


__all__ = ['COMPUTE_COM', 'EV_LIFTOFF', 'EV_NONE', 'EV_NON_FINITE', 'EV_NOT_INCREASING',
           'EV_PHASE', 'EV_TOUCHDOWN', 'IDENTIFY', 'IDLE', 'INITIALIZATION', 'MAX_ABS_FORCE_N',
           'PHASE_COLLIDING',
           'PHASE_NAMES', 'PHASE_RECOVERING', 'PHASE_STANCE', 'PHASE_SWING', 'PHASE_UNKNOWN',
           'ContactConfig', 'ContactDetector', 'ContactEvent', 'LegContacts']
