"""Contact detection from the foot (ankle-spring) force, and the states of Fig. 2.

The HADE leg has no sole sensor; contact is detected by monitoring the ankle spring (Sec. 4.1).
Its incremental encoder starts at zero with the leg resting on the ground, so the raw force has
an offset (the pre-compression by the leg's weight). The detector therefore works as follows:

- **initialization** (Fig. 2): the first ``init_duration_s`` of data measure the initial force.
  The initial phase is given (``'contact'``: the leg rests on the ground under
  ``initial_load_n``, so ``offset = f_init - initial_load_n``; ``'swing'``: ``offset = f_init``)
  or decided (``'auto'``: contact if ``f_init - initial_offset_n`` is above the threshold,
  else swing with ``offset = f_init``).
  A contact under way at the start is never identified: it has no touchdown.
- **idle** (Fig. 2: reset, wait): right after a lift-off, for ``settle_s``, the spring is
  left to settle; then, as soon as the force is steady over ``steady_window_s``, the force
  offset and its noise are learned from the samples in the air ("the threshold was computed
  when the leg left the ground", Sec. 4.1):
  ``threshold_on = max(min_threshold_n, threshold_sigma * std)``, relative to the offset, and
  refined with every further sample in the air.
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
start is lost.

Touchdown: ``force - offset > threshold_on`` for ``debounce_samples`` consecutive samples.
Lift-off: ``force - offset < hysteresis * threshold_on`` for ``debounce_samples`` samples
(hysteresis and debounce against chatter). The touchdown is dated back to the last sample
where ``force - offset <= 0`` before the crossing (at most ``lookback_s`` back), so that the
displacement reference of the contact is taken where the force was still zero; the lift-off
to the first sample of the confirming run.

Contact phases (as in ContactState.msg): COLLIDING from touchdown until the force passes its
first peak (falls ``collide_drop`` and more than the threshold below its running maximum, or
after ``colliding_max_s``);
STANCE; RECOVERING when the force falls below ``recover_fraction`` of the contact's peak (back
to STANCE above ``recover_fraction + 0.2``); SWING after lift-off.

The compiled kernel. The per-sample logic above is one numba function, :func:`contact_step`
(``@njit(cache=True)``, no fastmath), the single implementation: :meth:`ContactDetector.step`
calls it once per sample (the live ``contact_detector`` node), :meth:`ContactDetector.step_many`
runs it over a batch in one compiled loop (offline processing), and another compiled kernel may
call it per sample in its own loop (the identification of :mod:`hade_impedance.identification`)::

    contact_step(fs: float64[::1], ist: int64[::1], win: float64[:, :, ::1],
                 t: float64, force_n: float64) -> int64   # an EV_* code

with ``(fs, ist, win) = detector.kernel_state()``, the very arrays the detector holds, so that
the detector and the caller share one state. The first ContactDetector compiles it (or loads it
from numba's cache) for that one signature (``CONTACT_STEP_SIGNATURE``), not the import. ``fs``
holds the float configuration (``C_*`` slots), the float state (``F_*`` slots) and, from
``F_HIST``, the ring of the last ``HIST`` sample times (the touchdown is dated from it);
``ist`` the integer configuration (``K_*``), the integer state (``I_*``: ``I_STATE`` holds an
``S_*`` code of ``STATE_NAMES``) and the counters (``I_N_*``); ``win`` the two steady windows
(``win[w, 0]`` times, ``win[w, 1]`` raw forces, ``win[w, 2]`` the squared difference to the
previous sample of the window) as rings whose head and length are ``ist[I_HEAD0 + 2 w]``,
``ist[I_LEN0 + 2 w]``; ``ist[I_WIN]`` says which of the two is the offset's window (the other
one collects the samples far below it). A caller reads the outputs of a sample from the slots
right after the call, e.g. ``ist[I_PHASE]``, ``ist[I_TOUCHDOWN_BACK]``, ``fs[F_LIFTOFF_T]``,
``ist[I_LIFTOFF_PENDING]``, ``fs[F_OFFSET]`` (the public attribute of the same name maps to
each slot, see the class).

The windows have a capacity (``win.shape[2]``, 1024 at first). When one is full,
``contact_step`` changes nothing and returns ``EV_WINDOW_FULL`` (-3): the caller must call
:meth:`ContactDetector.grow_windows` (which doubles them) and pass the sample again with the new
``kernel_state()`` (``step`` and ``step_many`` do that themselves and never return -3).

Every floating-point operation is that of the Python implementation, in the same order, so
that the results are the same bit for bit: sums left to right as Python's ``sum`` (3.11),
``max(a, b)`` as ``b if b > a else a``, ``x ** 2`` as Python's (C ``pow``, which differs from
``x * x`` in the last bit for about one value in a thousand: the kernel calls ``pow`` through
``math.pow`` with an exponent read from the state, ``C_TWO``, so that the compiler cannot
replace it), and the same exceptions where Python would raise (``OverflowError`` for a square
or an ``int`` that overflows, ``ValueError`` for the square root of a negative number). The
pure-Python implementation is kept as ``test/hade_impedance/reference_contact.py``;
``test/hade_impedance/test_contact_kernel.py`` runs both on many traces (hand-made, random, the
sample bag, NaN and inf, repeated and backward stamps, huge values, every configuration branch)
and compares every output and the observable state bit for bit, per sample and in batches cut
at arbitrary points.
"""

from collections import Counter
from dataclasses import dataclass
import math
from typing import NamedTuple

from numba import njit, types
import numpy as np
import numpy.typing as npt

from hade_impedance._slots import slot_property
from hade_impedance.errors import ConfigError, InputFormatError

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
EV_NON_FINITE = -1    # sample refused: force or time not finite
EV_NOT_INCREASING = -2  # sample refused: time not after the previous sample's
EV_WINDOW_FULL = -3   # contact_step only: nothing done, grow the windows and pass it again

# Fig. 2 states in the kernel (ist[I_STATE]), and their names.
S_INITIALIZATION = 0
S_IDLE = 1
S_COMPUTE_COM = 2
S_IDENTIFY = 3
STATE_NAMES = (INITIALIZATION, IDLE, COMPUTE_COM, IDENTIFY)
_STATE_CODES = {name: code for code, name in enumerate(STATE_NAMES)}
# initial_phase in the kernel (ist[K_INITIAL_PHASE]).
_INITIAL_PHASE_CODES = {'auto': 0, 'contact': 1, 'swing': 2}

HIST = 4096           # length of the ring of sample times (the list the Python version kept)
_HIST_TRIM = 2048     # entries dropped from that list when it grew past HIST
_WINDOW_CAPACITY = 1024  # first capacity of each steady window, samples
_INT62 = 4.611686018427388e18   # 2 ** 62: an int() of a float above this is beyond any count

# Float slots of fs: configuration (C_*, read-only), state (F_*), then the ring of times.
(C_INITIAL_LOAD, C_INIT_DURATION, C_THRESHOLD_SIGMA, C_MIN_THRESHOLD, C_HYSTERESIS,
 C_SETTLE, C_STEADY_WINDOW, C_STEADY_TOL, C_INITIAL_LIFTOFF_FRACTION, C_LOOKBACK,
 C_COLLIDING_MAX, C_COLLIDE_DROP, C_RECOVER_FRACTION, C_BELOW_AIR, C_TWO,
 F_OFFSET, F_THRESHOLD, F_TOUCHDOWN_T, F_LIFTOFF_T, F_PEAK, F_LAST_FORCE, F_TRANSITION_T,
 F_TRANSITION_FORCE, F_LEARNED_THRESHOLD, F_T_LAST, F_T0, F_INIT_SUM, F_RUN_START_T,
 F_WMEAN, F_WM2, F_LIFTOFF_LEVEL, F_INITIAL_LOAD, F_MIN_FORCE, F_HIST) = range(34)
N_FLOAT_SLOTS = F_HIST + HIST
# Integer slots of ist: configuration (K_*, read-only), state (I_*), counters (I_N_*).
(K_INITIAL_PHASE, K_OFFSET_KNOWN, K_DEBOUNCE,
 I_STATE, I_PHASE, I_IN_CONTACT, I_OFFSET_LEARNED, I_STEP_INDEX, I_TOUCHDOWN_BACK,
 I_LIFTOFF_BACK, I_LIFTOFF_PENDING, I_SAMPLE, I_INIT_N, I_RUN, I_RUN_START_I, I_LAST_ZERO_I,
 I_WN, I_INITIAL_CONTACT, I_ROSE, I_HIST_LEN, I_WIN, I_HEAD0, I_LEN0, I_HEAD1, I_LEN1,
 I_N_NON_FINITE, I_N_NOT_INCREASING, I_N_STARTED_IN_AIR, I_N_OFFSET_RELEARNED,
 N_INT_SLOTS) = range(30)
_COUNTERS = (('non_finite', I_N_NON_FINITE), ('not_increasing', I_N_NOT_INCREASING),
             ('started_in_air', I_N_STARTED_IN_AIR), ('offset_relearned', I_N_OFFSET_RELEARNED))

_F1 = types.float64[::1]
_I1 = types.int64[::1]
_W3 = types.float64[:, :, ::1]
CONTACT_STEP_SIGNATURE = types.int64(_F1, _I1, _W3, types.float64, types.float64)
_STEP_MANY_SIGNATURE = types.UniTuple(types.int64, 2)(
    _F1, _I1, _W3, _F1, _F1, types.int64, _I1, _I1, _I1, _I1, _F1, _F1, _F1, _F1, types.int64)


# -- the kernel --------------------------------------------------------------------------------
@njit(cache=True)
def _square(x: float, two: float) -> float:
    """Return Python's ``x ** 2`` (CPython float_pow), -1.0 where Python raises OverflowError."""
    if x != x:
        return x
    if math.isinf(x):
        return math.inf
    if x == 0.0:
        return 0.0
    a = abs(x)
    if a == 1.0:
        return 1.0
    r = math.pow(a, two)   # C pow, as Python: two is not a constant, so pow is not x * x
    if math.isinf(r):
        return -1.0
    return r


@njit(cache=True)
def _sqrt(x: float) -> float:
    """Return ``math.sqrt(x)``, raising ValueError where Python does (x < 0)."""
    if x < 0.0:
        raise ValueError('math domain error')
    return math.sqrt(x)


@njit(cache=True)
def _learned_threshold(fs, ist) -> float:
    wn = ist[I_WN]
    std = _sqrt(fs[F_WM2] / (wn - 1)) if wn > 1 else 0.0
    v = fs[C_THRESHOLD_SIGMA] * std
    return v if v > fs[C_MIN_THRESHOLD] else fs[C_MIN_THRESHOLD]


@njit(cache=True)
def _steady(fs, ist, win, w: int, t: float, force: float) -> bool:
    """Add a raw sample to window ``w``; return whether it is steady (module docstring)."""
    cap = win.shape[2]
    h = ist[I_HEAD0 + 2 * w]
    n = ist[I_LEN0 + 2 * w]
    j = h + n
    if j >= cap:
        j -= cap
    win[w, 0, j] = t
    win[w, 1, j] = force
    if n > 0:
        p = j - 1 if j > 0 else cap - 1
        win[w, 2, j] = _square(force - win[w, 1, p], fs[C_TWO])
    n += 1
    span = fs[C_STEADY_WINDOW]
    while n > 0 and t - win[w, 0, h] > span:
        h += 1
        if h == cap:
            h = 0
        n -= 1
    ist[I_HEAD0 + 2 * w] = h
    ist[I_LEN0 + 2 * w] = n
    if n < 6 or t - win[w, 0, h] < 0.9 * span:
        return False
    half = n // 2
    s1 = 0.0
    j = h
    for _ in range(half):
        s1 += win[w, 1, j]
        j += 1
        if j == cap:
            j = 0
    s2 = 0.0
    for _ in range(half, n):
        s2 += win[w, 1, j]
        j += 1
        if j == cap:
            j = 0
    m1 = s1 / half
    m2 = s2 / (n - half)
    # Noise from successive differences: insensitive to a trend or a bounce.
    nv = 0.0
    j = h
    for _ in range(1, n):
        j += 1
        if j == cap:
            j = 0
        d2 = win[w, 2, j]
        if d2 < 0.0:
            raise OverflowError(34, 'Numerical result out of range')
        nv += d2
    noise_var = nv / (2 * (n - 1))
    tol = 3.0 * math.sqrt(noise_var * 2.0 / half)
    if not tol > fs[C_STEADY_TOL]:
        tol = fs[C_STEADY_TOL]
    return abs(m2 - m1) < tol


@njit(cache=True)
def _learn_offset(fs, ist, win) -> None:
    """Take the steady window as the foot in the air: its mean is the offset."""
    cap = win.shape[2]
    w = ist[I_WIN]
    h = ist[I_HEAD0 + 2 * w]
    n = ist[I_LEN0 + 2 * w]
    s = 0.0
    j = h
    for _ in range(n):
        s += win[w, 1, j]
        j += 1
        if j == cap:
            j = 0
    mean = s / n
    s = 0.0
    j = h
    two = fs[C_TWO]
    for _ in range(n):
        d2 = _square(win[w, 1, j] - mean, two)
        if d2 < 0.0:
            raise OverflowError(34, 'Numerical result out of range')
        s += d2
        j += 1
        if j == cap:
            j = 0
    ist[I_WN] = n
    fs[F_WMEAN] = mean
    fs[F_WM2] = s
    if not ist[K_OFFSET_KNOWN]:
        fs[F_OFFSET] = mean
    fs[F_THRESHOLD] = _learned_threshold(fs, ist)
    fs[F_LEARNED_THRESHOLD] = fs[F_THRESHOLD]
    ist[I_OFFSET_LEARNED] = 1
    ist[I_STATE] = S_COMPUTE_COM
    ist[I_HEAD0 + 2 * w] = 0
    ist[I_LEN0 + 2 * w] = 0


@njit(cache=True)
def _set_phase(fs, ist, phase: int, t: float, x: float) -> None:
    ist[I_PHASE] = phase
    fs[F_TRANSITION_T] = t
    fs[F_TRANSITION_FORCE] = x


@njit(cache=True)
def _finish_initialization(fs, ist, t: float) -> int:
    f_init = fs[F_INIT_SUM] / ist[I_INIT_N]
    initial = ist[K_INITIAL_PHASE]
    known = ist[K_OFFSET_KNOWN] != 0
    if initial == 1:
        fs[F_OFFSET] = f_init - fs[C_INITIAL_LOAD]
        contact = True
    elif initial == 2:
        if not known:
            fs[F_OFFSET] = f_init
        ist[I_OFFSET_LEARNED] = 1
        contact = False
    else:
        contact = f_init - fs[F_OFFSET] > fs[C_MIN_THRESHOLD]
        if not contact and not known:
            # In the air from the start: the initialization window gives the offset.
            fs[F_OFFSET] = f_init
            ist[I_OFFSET_LEARNED] = 1
    x = f_init - fs[F_OFFSET]
    if contact:
        ist[I_IN_CONTACT] = 1
        ist[I_INITIAL_CONTACT] = 1
        load = fs[C_INITIAL_LOAD] if initial == 1 else x
        fs[F_LIFTOFF_LEVEL] = x - fs[C_INITIAL_LIFTOFF_FRACTION] * load
        fs[F_INITIAL_LOAD] = load
        fs[F_MIN_FORCE] = f_init
        fs[F_PEAK] = x
        _set_phase(fs, ist, PHASE_STANCE, t, x)
        # The leg rests in its initial position: stays in INITIALIZATION until lift-off.
    else:
        _set_phase(fs, ist, PHASE_SWING, t, x)
        ist[I_STATE] = S_COMPUTE_COM if ist[I_OFFSET_LEARNED] else S_IDLE
        fs[F_LIFTOFF_T] = t
    return EV_PHASE


@njit(cache=True)
def _initial_contact_was_air(fs, ist, win, t: float, force: float) -> bool:
    """Return whether the force shows that the leg was in the air at start (module docstring)."""
    if force < fs[F_MIN_FORCE]:
        fs[F_MIN_FORCE] = force
    above = force - fs[F_MIN_FORCE]
    if above > fs[C_INITIAL_LIFTOFF_FRACTION] * fs[F_INITIAL_LOAD]:
        ist[I_ROSE] = 1
    tol = fs[C_STEADY_TOL]
    limit = tol if tol > fs[C_MIN_THRESHOLD] else fs[C_MIN_THRESHOLD]
    w = ist[I_WIN]
    if not ist[I_ROSE] or above > limit:
        ist[I_HEAD0 + 2 * w] = 0
        ist[I_LEN0 + 2 * w] = 0
        return False
    return _steady(fs, ist, win, w, t, force)


@njit(cache=True)
def _step_contact(fs, ist, win, i: int, t: float, x: float) -> int:
    if (ist[I_INITIAL_CONTACT] and not ist[I_OFFSET_LEARNED]
            and _initial_contact_was_air(fs, ist, win, t, x + fs[F_OFFSET])):
        w = ist[I_WIN]
        start_t = win[w, 0, ist[I_HEAD0 + 2 * w]]
        ist[I_N_STARTED_IN_AIR] += 1
        ist[I_LIFTOFF_BACK] = 0
        fs[F_LIFTOFF_T] = start_t
        ist[I_LIFTOFF_PENDING] = 0
        _learn_offset(fs, ist, win)
        ist[I_IN_CONTACT] = 0
        ist[I_INITIAL_CONTACT] = 0
        ist[I_RUN] = 0
        ist[I_LAST_ZERO_I] = i
        _set_phase(fs, ist, PHASE_SWING, start_t, 0.0)
        return EV_LIFTOFF
    level = fs[C_HYSTERESIS] * fs[F_THRESHOLD]
    if ist[I_INITIAL_CONTACT] and fs[F_LIFTOFF_LEVEL] > level and not ist[K_OFFSET_KNOWN]:
        # The offset under the initial load is only estimated: a relative drop ends it.
        level = fs[F_LIFTOFF_LEVEL]
    if x < level:
        if ist[I_RUN] == 0:
            ist[I_RUN_START_I] = i
            fs[F_RUN_START_T] = t
        ist[I_RUN] += 1
        ist[I_LIFTOFF_PENDING] = 1
        if ist[I_RUN] >= ist[K_DEBOUNCE]:
            ist[I_LIFTOFF_BACK] = i - ist[I_RUN_START_I]
            fs[F_LIFTOFF_T] = fs[F_RUN_START_T]
            ist[I_LIFTOFF_PENDING] = 0
            # Enter swing (Fig. 2: reset, wait).
            ist[I_IN_CONTACT] = 0
            ist[I_STATE] = S_IDLE
            ist[I_WN] = 0
            fs[F_WMEAN] = 0.0
            fs[F_WM2] = 0.0
            w = ist[I_WIN]
            ist[I_HEAD0 + 2 * w] = 0
            ist[I_LEN0 + 2 * w] = 0
            ist[I_INITIAL_CONTACT] = 0
            _set_phase(fs, ist, PHASE_SWING, fs[F_RUN_START_T], x)
            ist[I_LAST_ZERO_I] = i
            ist[I_RUN] = 0
            return EV_LIFTOFF
        return EV_NONE
    ist[I_RUN] = 0
    ist[I_LIFTOFF_PENDING] = 0
    if x > fs[F_PEAK]:
        fs[F_PEAK] = x
    peak = fs[F_PEAK]
    phase = ist[I_PHASE]
    new = phase
    if phase == PHASE_COLLIDING:
        # Past the first peak: a drop that is both relative and larger than the noise.
        if ((x < (1.0 - fs[C_COLLIDE_DROP]) * peak and peak - x > fs[F_THRESHOLD])
                or t - fs[F_TOUCHDOWN_T] >= fs[C_COLLIDING_MAX]):
            new = PHASE_STANCE
    elif phase == PHASE_STANCE:
        if x < fs[C_RECOVER_FRACTION] * peak and ist[I_STATE] == S_IDENTIFY:
            new = PHASE_RECOVERING
    elif phase == PHASE_RECOVERING:
        if x > (fs[C_RECOVER_FRACTION] + 0.2) * peak:
            new = PHASE_STANCE
    if new != phase:
        _set_phase(fs, ist, new, t, x)
        return EV_PHASE
    return EV_NONE


@njit(cache=True)
def _step_swing(fs, ist, win, i: int, t: float, force: float, x: float) -> int:
    known = ist[K_OFFSET_KNOWN] != 0
    if x > fs[F_THRESHOLD] and ist[I_OFFSET_LEARNED]:
        if ist[I_RUN] == 0:
            ist[I_RUN_START_I] = i
        ist[I_RUN] += 1
        if ist[I_RUN] >= ist[K_DEBOUNCE]:
            start = ist[I_RUN_START_I]
            ref = ist[I_LAST_ZERO_I]
            hist_len = ist[I_HIST_LEN]
            dt = (t - fs[F_HIST + (i - 1) % HIST]) if hist_len > 1 else 1e-3
            if 1e-9 > dt:      # max(dt, 1e-9)
                dt = 1e-9
            q = fs[C_LOOKBACK] / dt
            if math.isinf(q):
                raise OverflowError('cannot convert float infinity to integer')
            # int(q) + 1; beyond 2**62 no count of samples reaches it.
            far = q < _INT62 and start - ref > int(q) + 1
            if ref < 0 or far or ref >= start:
                ref = start - 1
            back = i - ref
            ist[I_TOUCHDOWN_BACK] = back
            if hist_len - 1 - back >= 0:
                fs[F_TOUCHDOWN_T] = fs[F_HIST + (i - back) % HIST]
            else:
                fs[F_TOUCHDOWN_T] = t
            ist[I_IN_CONTACT] = 1
            ist[I_STATE] = S_IDENTIFY
            ist[I_STEP_INDEX] += 1
            fs[F_PEAK] = x
            ist[I_RUN] = 0
            _set_phase(fs, ist, PHASE_COLLIDING, fs[F_TOUCHDOWN_T], x)
            return EV_TOUCHDOWN
        return EV_NONE
    ist[I_RUN] = 0
    if x <= 0.0:
        ist[I_LAST_ZERO_I] = i
    if fs[F_LEARNED_THRESHOLD] > 0.0 and not known:
        lth = fs[F_LEARNED_THRESHOLD]
        limit = lth if lth > fs[C_BELOW_AIR] else fs[C_BELOW_AIR]
        below = 1 - ist[I_WIN]
        if x < -limit:
            # Well below the in-air reading: the offset was learned with the foot on the
            # ground (a node started mid-contact took a stance for a lift-off). Learn it
            # again, here in the air, once the force has been steady there.
            if _steady(fs, ist, win, below, t, force):
                ist[I_N_OFFSET_RELEARNED] += 1
                # The window below becomes the offset's; the new window below is empty.
                ist[I_HEAD0 + 2 * ist[I_WIN]] = 0
                ist[I_LEN0 + 2 * ist[I_WIN]] = 0
                ist[I_WIN] = below
                _learn_offset(fs, ist, win)
            return EV_NONE
        ist[I_HEAD0 + 2 * below] = 0
        ist[I_LEN0 + 2 * below] = 0
    # Learn the in-air offset and noise once the spring has settled (Sec. 4.1).
    if ist[I_STATE] == S_COMPUTE_COM:
        wn = ist[I_WN] + 1
        ist[I_WN] = wn
        delta = force - fs[F_WMEAN]
        fs[F_WMEAN] += delta / wn
        fs[F_WM2] += delta * (force - fs[F_WMEAN])
        if not known:
            fs[F_OFFSET] = fs[F_WMEAN]
        fs[F_THRESHOLD] = _learned_threshold(fs, ist)
    elif (t - fs[F_LIFTOFF_T] >= fs[C_SETTLE]
          and _steady(fs, ist, win, ist[I_WIN], t, force)):
        _learn_offset(fs, ist, win)
    return EV_NONE


@njit(cache=True)
def contact_step(fs, ist, win, t, force_n):
    """Process one sample (time s, raw force N) on the state arrays; return an ``EV_*`` code.

    ``(fs, ist, win)`` is :meth:`ContactDetector.kernel_state`; returns ``EV_WINDOW_FULL``
    without changing anything when a steady window is full (module docstring).
    """
    cap = win.shape[2]
    if ist[I_LEN0] >= cap or ist[I_LEN1] >= cap:
        return EV_WINDOW_FULL
    if not (math.isfinite(t) and math.isfinite(force_n)):
        ist[I_N_NON_FINITE] += 1
        return EV_NON_FINITE
    if t <= fs[F_T_LAST]:
        ist[I_N_NOT_INCREASING] += 1
        return EV_NOT_INCREASING
    fs[F_T_LAST] = t
    i = ist[I_SAMPLE] + 1
    ist[I_SAMPLE] = i
    fs[F_HIST + i % HIST] = t
    hist_len = ist[I_HIST_LEN] + 1
    if hist_len > HIST:
        hist_len -= _HIST_TRIM
    ist[I_HIST_LEN] = hist_len

    if ist[I_STATE] == S_INITIALIZATION and ist[I_PHASE] == PHASE_UNKNOWN:
        if ist[I_INIT_N] == 0:
            fs[F_T0] = t
        fs[F_INIT_SUM] += force_n
        ist[I_INIT_N] += 1
        if t - fs[F_T0] >= fs[C_INIT_DURATION]:
            return _finish_initialization(fs, ist, t)
        return EV_NONE

    x = force_n - fs[F_OFFSET]
    fs[F_LAST_FORCE] = x
    if ist[I_IN_CONTACT]:
        return _step_contact(fs, ist, win, i, t, x)
    return _step_swing(fs, ist, win, i, t, force_n, x)


@njit(cache=True)
def _step_many(fs, ist, win, t, force_n, k, codes, index, phase, step_index, tt, touchdown_t,
               transition_force, threshold, m):
    """Run contact_step from sample k on; return (k, m) where it stopped (n or a full window)."""
    n = t.shape[0]
    while k < n:
        ev = contact_step(fs, ist, win, t[k], force_n[k])
        if ev == EV_WINDOW_FULL:
            return k, m
        codes[k] = ev
        if ev > 0:
            index[m] = k
            phase[m] = ist[I_PHASE]
            step_index[m] = ist[I_STEP_INDEX]
            tt[m] = fs[F_TRANSITION_T]
            touchdown_t[m] = fs[F_TOUCHDOWN_T]
            transition_force[m] = fs[F_TRANSITION_FORCE]
            threshold[m] = fs[F_THRESHOLD]
            m += 1
        k += 1
    return k, m


def _compile() -> None:
    """Compile (or load from numba's cache) the two kernels for their one signature each.

    Done by the first ContactDetector, not at import (the command line imports this module).
    Afterwards the dispatchers take no other signature: a Python int or bool passed as t or
    force_n is converted to float64, a str raises TypeError (as math.isfinite would).
    """
    global _compiled
    for kernel, signature in ((contact_step, CONTACT_STEP_SIGNATURE),
                              (_step_many, _STEP_MANY_SIGNATURE)):
        kernel.compile(signature)
        kernel.disable_compile()
    _compiled = True


_compiled = False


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

    def __post_init__(self) -> None:
        """Validate the ranges."""
        if self.initial_phase not in ('auto', 'contact', 'swing'):
            raise ConfigError("initial_phase must be 'auto', 'contact' or 'swing', got "
                              f'{self.initial_phase!r}')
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
        ]
        for name, ok in checks:
            if not ok or not math.isfinite(float(getattr(self, name))):
                raise ConfigError(
                    f'contact parameter {name} out of range: {getattr(self, name)!r}')
        if self.initial_phase == 'contact' and self.initial_load_n <= self.min_threshold_n:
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



class ContactBatch(NamedTuple):
    """What :meth:`ContactDetector.step_many` returns: codes of n samples, m phase changes.

    Attributes:
        codes: ``EV_*`` code of each sample, int64 (n,) (what ``step`` returns).
        index: the samples whose code is ``EV_PHASE``, ``EV_TOUCHDOWN`` or ``EV_LIFTOFF``,
            int64 (m,), increasing.
        phase: contact phase after each of them, int64 (m,).
        step_index: contact count after each of them, int64 (m,).
        t: time where the phase began (``transition_t``), s, float64 (m,).
        touchdown_t: time of the contact's touchdown, s, float64 (m,) (NaN before the first).
        force_n: force, offset removed, at the phase change (``transition_force_n``), N,
            float64 (m,).
        threshold_n: touchdown threshold after each of them, N, float64 (m,).

    Row j of the last six is what ``event(leg)`` gives right after sample ``index[j]``.
    """

    codes: npt.NDArray[np.int64]
    index: npt.NDArray[np.int64]
    phase: npt.NDArray[np.int64]
    step_index: npt.NDArray[np.int64]
    t: npt.NDArray[np.float64]
    touchdown_t: npt.NDArray[np.float64]
    force_n: npt.NDArray[np.float64]
    threshold_n: npt.NDArray[np.float64]


def _float_slot(slot: int, doc: str) -> property:
    return slot_property('_fv', '_fs', slot, doc)


def _int_slot(slot: int, doc: str) -> property:
    return slot_property('_iv', '_ist', slot, doc)


def _bool_slot(slot: int, doc: str) -> property:
    return slot_property('_iv', '_ist', slot, doc, bool)


class ContactDetector:
    """Per-sample contact detector and Fig. 2 state machine for one leg (see module docstring).

    Call :meth:`step` with every control-loop sample in time order, or :meth:`step_many` with
    a batch of them. After an ``EV_TOUCHDOWN``, ``touchdown_back`` is the number of samples
    back from the current one to the sample that dates the touchdown; after an ``EV_LIFTOFF``,
    ``liftoff_back`` is the number of samples back to the first sample of the confirming run.
    ``liftoff_pending`` is true while a lift-off run is being confirmed (those samples must not
    be used for identification unless the run breaks).

    The state lives in the arrays of :meth:`kernel_state` (module docstring); the attributes
    below read (and write) its slots.
    """

    state = property(lambda self: STATE_NAMES[self._iv[I_STATE]],
                     lambda self, value: self._ist.__setitem__(I_STATE, _STATE_CODES[value]),
                     doc='Fig. 2 state: INITIALIZATION, IDLE, COMPUTE_COM or IDENTIFY.')
    phase = _int_slot(I_PHASE, 'contact phase, PHASE_*')
    in_contact = _bool_slot(I_IN_CONTACT, 'whether the foot is on the ground')
    offset_n = _float_slot(F_OFFSET, 'force offset (the in-air reading), N')
    threshold_n = _float_slot(F_THRESHOLD, 'touchdown threshold above the offset, N')
    offset_learned = _bool_slot(I_OFFSET_LEARNED, 'whether the in-air offset is known')
    step_index = _int_slot(I_STEP_INDEX, 'number of touchdowns so far')
    touchdown_t = _float_slot(F_TOUCHDOWN_T, 'time of the last touchdown, s (NaN before)')
    liftoff_t = _float_slot(F_LIFTOFF_T, 'time of the last lift-off, s (NaN before)')
    touchdown_back = _int_slot(I_TOUCHDOWN_BACK, 'samples back to the touchdown sample')
    liftoff_back = _int_slot(I_LIFTOFF_BACK, 'samples back to the lift-off sample')
    liftoff_pending = _bool_slot(I_LIFTOFF_PENDING, 'whether a lift-off run is being confirmed')
    peak_n = _float_slot(F_PEAK, "the contact's peak force, offset removed, N")
    last_force_n = _float_slot(F_LAST_FORCE, 'the last force, offset removed, N')
    transition_t = _float_slot(F_TRANSITION_T, 'time where the current phase began, s')
    transition_force_n = _float_slot(F_TRANSITION_FORCE,
                                     'force at the last phase change, offset removed, N')

    def __init__(self, config: ContactConfig | None = None) -> None:
        if not _compiled:
            _compile()
        self.config = config or ContactConfig()
        c = self.config
        fs = np.zeros(N_FLOAT_SLOTS)
        ist = np.zeros(N_INT_SLOTS, dtype=np.int64)
        fs[C_INITIAL_LOAD] = c.initial_load_n
        fs[C_INIT_DURATION] = c.init_duration_s
        fs[C_THRESHOLD_SIGMA] = c.threshold_sigma
        fs[C_MIN_THRESHOLD] = c.min_threshold_n
        fs[C_HYSTERESIS] = c.hysteresis
        fs[C_SETTLE] = c.settle_s
        fs[C_STEADY_WINDOW] = c.steady_window_s
        fs[C_STEADY_TOL] = c.steady_tol_n
        fs[C_INITIAL_LIFTOFF_FRACTION] = c.initial_liftoff_fraction
        fs[C_LOOKBACK] = c.lookback_s
        fs[C_COLLIDING_MAX] = c.colliding_max_s
        fs[C_COLLIDE_DROP] = c.collide_drop
        fs[C_RECOVER_FRACTION] = c.recover_fraction
        # A steady force this far below the offset shows that the offset is not the in-air one.
        fs[C_BELOW_AIR] = max(c.min_threshold_n, 0.25 * c.initial_load_n)
        fs[C_TWO] = 2.0
        ist[K_INITIAL_PHASE] = _INITIAL_PHASE_CODES[c.initial_phase]
        ist[K_OFFSET_KNOWN] = bool(c.offset_known)
        # run >= debounce_samples, run an int: the same as run >= ceil(debounce_samples).
        ist[K_DEBOUNCE] = math.ceil(c.debounce_samples)
        fs[F_OFFSET] = c.initial_offset_n
        fs[F_THRESHOLD] = c.min_threshold_n
        ist[I_OFFSET_LEARNED] = bool(c.offset_known)
        for slot in (F_TOUCHDOWN_T, F_LIFTOFF_T, F_LAST_FORCE, F_TRANSITION_T,
                     F_TRANSITION_FORCE, F_T0, F_LIFTOFF_LEVEL):
            fs[slot] = math.nan
        fs[F_T_LAST] = -math.inf
        fs[F_MIN_FORCE] = math.inf
        ist[I_SAMPLE] = -1
        ist[I_LAST_ZERO_I] = -1
        self._fs = fs
        self._ist = ist
        self._fv = memoryview(fs)    # reads a slot as a Python float, faster than fs.item
        self._iv = memoryview(ist)
        self._win = np.zeros((2, 3, _WINDOW_CAPACITY))

    def __getstate__(self) -> dict:
        """Return the state to pickle or copy (the arrays; not their memoryviews)."""
        state = self.__dict__.copy()
        del state['_fv'], state['_iv']
        return state

    def __setstate__(self, state: dict) -> None:
        """Restore a pickled or copied detector."""
        if not _compiled:
            _compile()
        self.__dict__.update(state)
        self._fv = memoryview(self._fs)
        self._iv = memoryview(self._ist)

    @property
    def counts(self) -> Counter[str]:
        """Refused samples and recoveries by reason (a new Counter, built from the slots)."""
        iv = self._iv
        return Counter({name: iv[slot] for name, slot in _COUNTERS if iv[slot]})

    def event(self, leg: str) -> ContactEvent:
        """Return the current phase as a :class:`ContactEvent` (after a phase change)."""
        fv = self._fv
        return ContactEvent(leg=leg, phase=self._iv[I_PHASE], step_index=self._iv[I_STEP_INDEX],
                            t=fv[F_TRANSITION_T], touchdown_t=fv[F_TOUCHDOWN_T],
                            force_n=fv[F_TRANSITION_FORCE], threshold_n=fv[F_THRESHOLD])

    def kernel_state(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64],
                                    npt.NDArray[np.float64]]:
        """Return ``(fs, ist, win)``, the state arrays that :func:`contact_step` takes.

        They are the detector's own arrays (not copies): a compiled caller that steps them
        changes this detector. ``win`` is replaced by :meth:`grow_windows`; fetch the tuple
        again after it.
        """
        return self._fs, self._ist, self._win

    def grow_windows(self) -> None:
        """Double the capacity of the steady windows (after ``EV_WINDOW_FULL``)."""
        old = self._win
        cap = old.shape[2]
        new = np.zeros((2, 3, 2 * cap))
        for w in (0, 1):
            h = int(self._ist[I_HEAD0 + 2 * w])
            n = int(self._ist[I_LEN0 + 2 * w])
            order = (h + np.arange(n)) % cap
            new[w, :, :n] = old[w][:, order]
            self._ist[I_HEAD0 + 2 * w] = 0
        self._win = new

    def step(self, t: float, force_n: float) -> int:
        """Process one sample (time s, raw force N); return an ``EV_*`` code."""
        ev = contact_step(self._fs, self._ist, self._win, t, force_n)
        if ev == EV_WINDOW_FULL:
            self.grow_windows()
            return self.step(t, force_n)
        return ev

    def step_many(self, t: npt.ArrayLike, force_n: npt.ArrayLike) -> ContactBatch:
        """Process samples (times s, raw forces N, shapes (n,)) as ``step`` on each in order.

        Returns the ``EV_*`` code of every sample and the phase changes (:class:`ContactBatch`);
        the detector is left in the state that ``step`` on each sample would leave.
        """
        t = np.ascontiguousarray(t, dtype=np.float64)
        force_n = np.ascontiguousarray(force_n, dtype=np.float64)
        if t.ndim != 1 or t.shape != force_n.shape:
            raise InputFormatError('step_many needs t and force_n of the same shape (n,), got '
                                   f'{t.shape} and {force_n.shape}')
        n = t.shape[0]
        codes = np.empty(n, dtype=np.int64)
        ints = np.empty((3, n), dtype=np.int64)
        floats = np.empty((4, n))
        k = m = 0
        while True:
            k, m = _step_many(self._fs, self._ist, self._win, t, force_n, k, codes, ints[0],
                              ints[1], ints[2], floats[0], floats[1], floats[2], floats[3], m)
            if k == n:
                break
            self.grow_windows()
        ints = ints[:, :m].copy()
        floats = floats[:, :m].copy()
        return ContactBatch(codes, ints[0], ints[1], ints[2], floats[0], floats[1], floats[2],
                            floats[3])


__all__ = ['COMPUTE_COM', 'CONTACT_STEP_SIGNATURE', 'EV_LIFTOFF', 'EV_NONE', 'EV_NON_FINITE',
           'EV_NOT_INCREASING', 'EV_PHASE', 'EV_TOUCHDOWN', 'EV_WINDOW_FULL', 'IDENTIFY', 'IDLE',
           'INITIALIZATION', 'PHASE_COLLIDING', 'PHASE_NAMES', 'PHASE_RECOVERING', 'PHASE_STANCE',
           'PHASE_SWING', 'PHASE_UNKNOWN', 'STATE_NAMES', 'ContactBatch', 'ContactConfig',
           'ContactDetector', 'ContactEvent', 'contact_step']
