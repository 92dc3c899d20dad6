"""Per-step features of the whole body's interaction dynamics (FROG-I paper, eqs. 15-18).

One window per touchdown of a moving leg, of fixed duration in message time, over its colliding
and stance phases (paper, Sec. 2.1). Inside it, for every foot the FSR force signal (in volts,
``fsr.FsrCalibration``) gives eq. (16) ``s_f = (mean, std, min, max, k_f)`` with ``k_f`` the
number of samples above ``force_threshold_v`` (3 V); for every joint the position error
``command - measured`` in degrees gives eq. (17) ``s_e = (mean, std, min, max, k_e1, k_e2)`` with
the counts above ``+error_threshold_deg`` and below ``-error_threshold_deg`` (1 deg); the motor
current in amperes gives eq. (18) ``s_c = (mean, std, min, max)``. The vector is ordered as
eq. (15): all force features, then all error features, then all current features.

Touchdowns come either from the contact detector's messages or, so that the extractor is
self-sufficient on FROG-I, from ``TouchdownDetector`` on the foot force (a threshold with a
minimum air time). Everything runs on integer-nanosecond message stamps: the same samples give the
same features whatever the arrival timing.

Two ways in, one result. The live node calls ``StepWindowExtractor.add_sample`` once per joined
sample (Python: about 7 us, mostly numpy's per-call overhead on one row). Offline processing
calls ``add_samples`` once per batch of joined samples (``join.SampleJoiner.add_many``): the
rows are checked, converted (errors in degrees, forces in FSR volts) and run through the
touchdown detector (``TouchdownDetector.update_many``) vectorised, then written into the
buffer a slice at a time between the rows where a window closes or the buffer compacts, so
that the buffer, and every window's features (``channel_features`` on the same slice of it),
are those of ``add_sample`` row by row. ``test/frog_terrain/test_features_kernel.py`` checks
this bit for bit (results, refused rows, the whole state) against ``add_sample`` and against
the reference copy of the per-sample code (``test/frog_terrain/reference_features.py``), on
random and hand-made traces cut into batches at arbitrary points.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field
import math

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.fsr import FsrCalibration

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

NS_PER_S = 1_000_000_000
FORCE_STATS: tuple[str, ...] = ('mean', 'std', 'min', 'max', 'count_above')  # eq. (16)
ERROR_STATS: tuple[str, ...] = ('mean', 'std', 'min', 'max', 'count_above', 'count_below')  # (17)
CURRENT_STATS: tuple[str, ...] = ('mean', 'std', 'min', 'max')  # eq. (18)
TOUCHDOWN_SOURCES: tuple[str, ...] = ('force', 'contact')


def feature_names(legs: Sequence[str], joints: Sequence[str]) -> tuple[str, ...]:
    """Return the names of the eq. (15) vector, legs and joints in the given order.

    Names: ``force_<leg>_<stat>``, ``error_<leg>_<joint>_<stat>`` and
    ``current_<leg>_<joint>_<stat>``.
    """
    if len(legs) == 0 or len(joints) == 0:
        raise FrogTerrainError('feature_names needs at least one leg and one joint')
    names = [f'force_{leg}_{stat}' for leg in legs for stat in FORCE_STATS]
    names += [f'error_{leg}_{joint}_{stat}' for leg in legs for joint in joints
              for stat in ERROR_STATS]
    names += [f'current_{leg}_{joint}_{stat}' for leg in legs for joint in joints
              for stat in CURRENT_STATS]
    return tuple(names)


@dataclass(frozen=True)
class FeatureConfig:
    """Thresholds of eqs. (16)-(17) and the FSR calibration.

    Attributes:
        force_threshold_v: FSR voltage above which a sample counts in ``k_f``, V (paper: 3 V).
        error_threshold_deg: position error threshold for ``k_e1`` / ``k_e2``, deg (paper: 1).
        fsr: newtons -> volts calibration of the foot sensor.
    """

    force_threshold_v: float = 3.0
    error_threshold_deg: float = 1.0
    fsr: FsrCalibration = field(default_factory=FsrCalibration)

    def __post_init__(self) -> None:
        """Check the thresholds."""
        if not np.isfinite(self.force_threshold_v) or not (
                0.0 < self.force_threshold_v < self.fsr.supply_v):
            raise FrogTerrainError(
                f'force_threshold_v must be in (0, {self.fsr.supply_v}) V (the FSR supply), '
                f'got {self.force_threshold_v}')
        if not np.isfinite(self.error_threshold_deg) or self.error_threshold_deg <= 0.0:
            raise FrogTerrainError(
                f'error_threshold_deg must be > 0, got {self.error_threshold_deg}')


def step_features(force_n: FloatArray, error_deg: FloatArray, current_a: FloatArray,
                  config: FeatureConfig) -> FloatArray:
    """Return the eq. (15) feature vector of one window.

    Args:
        force_n: (n, legs) normal foot forces, N (converted to FSR volts here).
        error_deg: (n, joints) position errors ``command - measured``, deg, joints leg-major.
        current_a: (n, joints) motor currents, A.
        config: thresholds and calibration.

    Returns:
        (5 * legs + 10 * joints,) values in the order of ``feature_names``.
    """
    force_n = np.asarray(force_n, dtype=np.float64)
    error_deg = np.asarray(error_deg, dtype=np.float64)
    current_a = np.asarray(current_a, dtype=np.float64)
    if force_n.ndim != 2 or error_deg.ndim != 2 or current_a.ndim != 2:
        raise FrogTerrainError('step_features expects 2-D arrays (samples, channels)')
    n = force_n.shape[0]
    if n == 0 or error_deg.shape[0] != n or current_a.shape[0] != n:
        raise FrogTerrainError(
            f'step_features needs the same number (> 0) of samples in every signal, got '
            f'{force_n.shape[0]}, {error_deg.shape[0]}, {current_a.shape[0]}')
    if error_deg.shape[1] != current_a.shape[1]:
        raise FrogTerrainError('error and current must have the same joints')
    nl, nj = force_n.shape[1], error_deg.shape[1]
    block = np.empty((nl + 2 * nj, n))
    block[:nl] = config.fsr.volts(force_n.T)
    block[nl:nl + nj] = error_deg.T
    block[nl + nj:] = current_a.T
    return channel_features(block, nl, nj, config)


def channel_features(block: FloatArray, n_legs: int, n_joints: int,
                     config: FeatureConfig) -> FloatArray:
    """Return the eq. (15) feature vector of one window held channel-major.

    ``block`` is (n_legs + 2 n_joints, samples): FSR volts, then position errors (deg), then
    currents (A), one channel per row, each row contiguous (a view into a larger buffer is
    fine). Channel-major, every statistic reduces contiguous rows: a third of the time of
    column reductions on (samples, channels). :func:`step_features` gives the same values from
    (samples, channels) arrays in newtons.
    """
    nl, nj = n_legs, n_joints
    mean = block.mean(axis=1)
    std = np.sqrt(np.maximum((block * block).mean(axis=1) - mean * mean, 0.0))
    lo = block.min(axis=1)
    hi = block.max(axis=1)
    thr_e = config.error_threshold_deg
    err = block[nl:nl + nj]
    out = np.empty(5 * nl + 10 * nj)
    f = out[:5 * nl].reshape(nl, 5)
    f[:, 0], f[:, 1], f[:, 2], f[:, 3] = mean[:nl], std[:nl], lo[:nl], hi[:nl]
    f[:, 4] = (block[:nl] > config.force_threshold_v).sum(axis=1)
    e = out[5 * nl:5 * nl + 6 * nj].reshape(nj, 6)
    s = slice(nl, nl + nj)
    e[:, 0], e[:, 1], e[:, 2], e[:, 3] = mean[s], std[s], lo[s], hi[s]
    e[:, 4] = (err > thr_e).sum(axis=1)
    e[:, 5] = (err < -thr_e).sum(axis=1)
    c = out[5 * nl + 6 * nj:].reshape(nj, 4)
    s = slice(nl + nj, None)
    c[:, 0], c[:, 1], c[:, 2], c[:, 3] = mean[s], std[s], lo[s], hi[s]
    return out


@dataclass(frozen=True)
class TouchdownConfig:
    """Force-threshold touchdown detection (used when the extractor detects touchdowns itself).

    A touchdown is the first sample whose force reaches ``on_n`` after the force stayed below
    ``off_n`` for at least ``min_air_s`` (hysteresis plus a minimum swing time, so that impact
    bounces do not open new windows).
    """

    on_n: float = 40.0
    off_n: float = 15.0
    min_air_s: float = 0.25

    def __post_init__(self) -> None:
        """Check the thresholds."""
        if not (np.isfinite(self.on_n) and np.isfinite(self.off_n) and 0.0 <= self.off_n
                < self.on_n):
            raise FrogTerrainError(
                f'touchdown thresholds need 0 <= off_n < on_n, got off_n={self.off_n}, '
                f'on_n={self.on_n}')
        if not np.isfinite(self.min_air_s) or self.min_air_s < 0.0:
            raise FrogTerrainError(f'min_air_s must be >= 0, got {self.min_air_s}')


class TouchdownDetector:
    """Detect touchdowns of several feet from their forces, sample by sample (message time)."""

    def __init__(self, n_legs: int, config: TouchdownConfig) -> None:
        """Start every foot as 'in contact', so that the first touchdown needs a real swing."""
        self.config = config
        self._in_air = [False] * n_legs
        self._air_since_ns: list[int | None] = [None] * n_legs
        self._min_air_ns = int(round(config.min_air_s * NS_PER_S))

    def update(self, stamp_ns: int, force_n: Sequence[float]) -> list[int]:
        """Feed one sample; return the indices of the feet that touched down at this sample."""
        cfg = self.config
        events = []
        for i, f in enumerate(force_n):
            if f < cfg.off_n:
                if not self._in_air[i]:
                    self._in_air[i] = True
                    self._air_since_ns[i] = stamp_ns
            elif f >= cfg.on_n and self._in_air[i]:
                self._in_air[i] = False
                since = self._air_since_ns[i]
                if since is not None and stamp_ns - since >= self._min_air_ns:
                    events.append(i)
        return events

    def update_many(self, stamps_ns: IntArray,
                    force_n: FloatArray) -> tuple[IntArray, IntArray]:
        """Feed samples at once; return the touchdowns ``update`` would report, in its order.

        The same thresholds and the same state as ``update`` called for every row in order,
        vectorised: a foot's state after a sample is set by its last sample below ``off_n``
        (air) or at or above ``on_n`` (ground), so only the samples where that state changes
        matter; a landing is a touchdown when the lift before it (or, for the first landing,
        the stored lift) is at least ``min_air_s`` older.

        Args:
            stamps_ns: (n,) int64 stamps, ns, whose differences fit in int64.
            force_n: (n, legs) float64 forces, N (a transposed channel-major array is best).

        Returns:
            (rows, feet): int64 arrays of the touchdowns, by row then foot index.
        """
        n = len(stamps_ns)
        n_legs = len(self._in_air)
        if n == 0:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty.copy()
        cfg = self.config
        # Per foot, its stored state (1 air, 2 ground) then each sample's (0: neither).
        code = np.empty((n_legs, n + 1), dtype=np.int8)
        code[:, 0] = np.where(self._in_air, 1, 2)
        forces = force_n.T
        code[:, 1:] = forces < cfg.off_n
        code[:, 1:] += (forces >= cfg.on_n) * np.int8(2)
        flat = code.ravel()
        # The samples that start a run of one state: the stored state, and every change of
        # code to air or ground (sparse: the code mostly repeats).
        heads = np.arange(n_legs, dtype=np.int64) * (n + 1)
        runs = np.flatnonzero(flat[1:] != flat[:-1]) + 1
        decided = np.concatenate((heads, runs[flat[runs] != 0]))
        decided.sort()
        decided = decided[np.concatenate(([True], decided[1:] != decided[:-1]))]
        state = flat[decided]
        foot = decided // (n + 1)
        change = np.flatnonzero(state[1:] != state[:-1]) + 1
        change = change[foot[change] == foot[change - 1]]  # not across feet
        kind = state[change]  # 1: lift, 2: landing
        feet = foot[change]
        rows = decided[change] % (n + 1) - 1
        at = stamps_ns[rows]
        # Changes alternate per foot: a landing's lift is the change before it, same foot.
        lifted = np.array([0 if t is None else t for t in self._air_since_ns], dtype=np.int64)
        since = lifted[feet]
        same = np.zeros(len(change), dtype=bool)
        same[1:] = feet[1:] == feet[:-1]
        since[same] = at[np.flatnonzero(same) - 1]
        touch = np.flatnonzero((kind == 2) & (at - since >= self._min_air_ns))
        # The last change of each foot sets its state; its last lift, its air time start.
        last = np.flatnonzero(np.append(feet[1:] != feet[:-1], True)) if len(feet) else feet
        for i, k in zip(feet[last].tolist(), kind[last].tolist(), strict=True):
            self._in_air[i] = k == 1
        lifts = np.flatnonzero(kind == 1)
        if len(lifts):
            lift_feet = feet[lifts]
            last = lifts[np.append(lift_feet[1:] != lift_feet[:-1], True)]
            for i, t in zip(feet[last].tolist(), at[last].tolist(), strict=True):
                self._air_since_ns[i] = t
        order = np.lexsort((feet[touch], rows[touch]))
        return rows[touch][order].astype(np.int64), feet[touch][order].astype(np.int64)


@dataclass(frozen=True)
class ExtractorConfig:
    """Window and input settings of the streaming extractor.

    Attributes:
        legs, joints: names; joint columns are ``<leg>_<joint>``, leg-major.
        window_s: window duration after touchdown, s (paper: about 2.2 s at 0.06 m/s).
        sample_rate_hz: nominal sample rate, Hz, for the expected sample count.
        min_sample_fraction: a window with fewer than this share of the expected samples is
            dropped (reason 'window_incomplete') rather than published.
        touchdown_source: 'force' (detect here) or 'contact' (``add_touchdown`` calls).
        features: thresholds and FSR calibration.
        touchdown: force-threshold detector settings.
    """

    legs: tuple[str, ...] = ('rf', 'lf', 'rh', 'lh')
    joints: tuple[str, ...] = ('hip', 'knee')
    window_s: float = 2.2
    sample_rate_hz: float = 500.0
    min_sample_fraction: float = 0.9
    touchdown_source: str = 'force'
    features: FeatureConfig = field(default_factory=FeatureConfig)
    touchdown: TouchdownConfig = field(default_factory=TouchdownConfig)

    def __post_init__(self) -> None:
        """Check every setting."""
        if len(self.legs) == 0 or len(set(self.legs)) != len(self.legs):
            raise FrogTerrainError(f'legs must be distinct and non-empty, got {self.legs}')
        if len(self.joints) == 0 or len(set(self.joints)) != len(self.joints):
            raise FrogTerrainError(f'joints must be distinct and non-empty, got {self.joints}')
        if not np.isfinite(self.window_s) or not 0.0 < self.window_s <= 60.0:
            raise FrogTerrainError(f'window_s must be in (0, 60] s, got {self.window_s}')
        if not np.isfinite(self.sample_rate_hz) or self.sample_rate_hz <= 0.0:
            raise FrogTerrainError(f'sample_rate_hz must be > 0, got {self.sample_rate_hz}')
        if not 0.0 <= self.min_sample_fraction <= 1.0:
            raise FrogTerrainError(
                f'min_sample_fraction must be in [0, 1], got {self.min_sample_fraction}')
        if self.touchdown_source not in TOUCHDOWN_SOURCES:
            raise FrogTerrainError(
                f'touchdown_source must be one of {TOUCHDOWN_SOURCES}, got '
                f'{self.touchdown_source!r}')

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Return the joint names ``<leg>_<joint>`` in column order."""
        return tuple(f'{leg}_{joint}' for leg in self.legs for joint in self.joints)

    @property
    def names(self) -> tuple[str, ...]:
        """Return the feature names of the vector this extractor produces."""
        return feature_names(self.legs, self.joints)


@dataclass(frozen=True)
class StepResult:
    """One closed window: its features, or the reason it was dropped.

    Attributes:
        leg: the moving leg whose touchdown opened the window.
        step_index: its contact index (counted here for 'force', given for 'contact').
        touchdown_ns: message time of the touchdown, ns.
        start_ns, end_ns: stamps of the first and last samples in the window, ns.
        closed_ns: stamp of the sample that closed the window (first one past its end), ns.
        sample_count: number of samples in the window.
        values: the feature vector (``ExtractorConfig.names`` order), or None when dropped.
        drop_reason: '' when published, else why the window was dropped.
    """

    leg: str
    step_index: int
    touchdown_ns: int
    start_ns: int
    end_ns: int
    closed_ns: int
    sample_count: int
    values: FloatArray | None
    drop_reason: str = ''


MAX_GAP_PERIODS = 5
"""Input gap, in nominal sample periods, after which a touchdown seen cannot be dated."""

_INT64_MIN = int(np.iinfo(np.int64).min)
_INT64_MAX = int(np.iinfo(np.int64).max)
_STAMP_LIMIT = 2 ** 62  # stamps within +-2**62 ns: every difference fits in int64
_RAD_TO_DEG = 180.0 / math.pi


class StepWindowExtractor:
    """Buffer joined samples and emit one feature vector per touchdown window (message time).

    Feed complete samples (all signals of one control tick, same stamp) in stamp order with
    ``add_sample``; with ``touchdown_source='contact'`` also feed ``add_touchdown``. A window is
    ``[touchdown, touchdown + window_s]`` and closes when the first sample past its end arrives.
    A touchdown detected on the first sample after an input gap (more than
    :data:`MAX_GAP_PERIODS` nominal periods without a sample) cannot be dated: it opens no window
    and comes back as a dropped result ('touchdown_in_input_gap').
    """

    def __init__(self, config: ExtractorConfig) -> None:
        """Allocate the sample buffer (window plus margin)."""
        self.config = config
        self.names = config.names
        self._n_legs = len(config.legs)
        self._n_joints = len(config.joint_names)
        self._width = self._n_legs + 2 * self._n_joints
        self._window_ns = int(round(config.window_s * NS_PER_S))
        self._expected = config.window_s * config.sample_rate_hz + 1.0
        self._capacity = int(2 * (config.window_s + 1.0) * config.sample_rate_hz) + 64
        self._stamps = np.zeros(self._capacity, dtype=np.int64)
        # Channel-major (see channel_features), forces stored as FSR volts: a closing window is
        # a view, with nothing to transpose or convert in the callback that publishes it.
        self._data = np.zeros((self._width, self._capacity))
        self._fsr = config.features.fsr
        self._count = 0
        self._last_ns: int | None = None
        self._pending: list[tuple[str, int, int]] = []  # (leg, step_index, touchdown_ns)
        self._seen: set[tuple[str, int]] = set()
        self._step_counts = dict.fromkeys(config.legs, 0)
        # A touchdown first seen after more than this silence is not dated: no window.
        self._max_gap_ns = int(round(MAX_GAP_PERIODS * NS_PER_S / config.sample_rate_hz))
        self._detector = (TouchdownDetector(self._n_legs, config.touchdown)
                          if config.touchdown_source == 'force' else None)

    @property
    def open_windows(self) -> tuple[tuple[str, int, int], ...]:
        """Return the windows opened and not yet closed: (leg, step_index, touchdown_ns)."""
        return tuple(self._pending)

    @property
    def last_stamp_ns(self) -> int | None:
        """Return the stamp of the newest buffered sample, or None."""
        return self._last_ns

    def add_touchdown(self, leg: str, step_index: int, touchdown_ns: int) -> str:
        """Open the window of a touchdown reported by the contact detector.

        Returns:
            '' when a window was opened, else the reason it was not ('unknown_leg',
            'duplicate_touchdown', 'touchdown_too_old').
        """
        if leg not in self.config.legs:
            return 'unknown_leg'
        key = (leg, int(step_index))
        if key in self._seen:
            return 'duplicate_touchdown'
        oldest = int(self._stamps[0]) if self._count else None
        if self._last_ns is not None and oldest is not None and touchdown_ns < oldest:
            return 'touchdown_too_old'
        self._seen.add(key)
        if len(self._seen) > 4096:
            self._seen = {k for k in self._seen if k[1] > int(step_index) - 64}
        self._pending.append((leg, int(step_index), int(touchdown_ns)))
        return ''

    def add_sample(self, stamp_ns: int, force_n: npt.ArrayLike, position_rad: npt.ArrayLike,
                   command_rad: npt.ArrayLike, current_a: npt.ArrayLike) -> list[StepResult]:
        """Add one complete sample and return the windows it closed.

        Args:
            stamp_ns: message time of the sample, ns; must increase strictly.
            force_n: (legs,) normal foot forces, N.
            position_rad: (joints,) measured positions, rad, in ``joint_names`` order.
            command_rad: (joints,) commanded positions, rad.
            current_a: (joints,) motor currents, A.

        Raises:
            FrogTerrainError: a stamp not after the previous one, wrong lengths or non-finite
                values (the caller counts the drop).
        """
        stamp_ns = int(stamp_ns)
        if self._last_ns is not None and stamp_ns <= self._last_ns:
            raise FrogTerrainError(
                f'sample stamp {stamp_ns} ns is not after the previous one {self._last_ns} ns')
        row = np.empty(self._width)
        nl, nj = self._n_legs, self._n_joints
        try:
            row[:nl] = force_n
            # Position error = commanded - measured, in degrees (eq. 17).
            row[nl:nl + nj] = np.degrees(np.asarray(command_rad, dtype=np.float64)
                                         - np.asarray(position_rad, dtype=np.float64))
            row[nl + nj:] = current_a
        except ValueError as error:
            raise FrogTerrainError(
                f'sample has the wrong number of values (expected {nl} forces and {nj} '
                f'joints): {error}') from None
        if not np.isfinite(row).all():
            raise FrogTerrainError('sample has non-finite values')
        previous_ns = self._last_ns
        results = self._close_windows(stamp_ns)
        self._append(stamp_ns, row)
        if self._detector is not None:
            after_gap = previous_ns is not None and stamp_ns - previous_ns > self._max_gap_ns
            for i in self._detector.update(stamp_ns, row[:nl]):
                leg = self.config.legs[i]
                self._step_counts[leg] += 1
                if after_gap:
                    # The foot landed while no sample came: the window would start late.
                    results.append(StepResult(leg, self._step_counts[leg], stamp_ns, stamp_ns,
                                              stamp_ns, stamp_ns, 0, None,
                                              'touchdown_in_input_gap'))
                    continue
                self._pending.append((leg, self._step_counts[leg], stamp_ns))
        return results

    def _append(self, stamp_ns: int, row: FloatArray) -> None:
        """Append a row, compacting the buffer when it is full."""
        if self._count == self._capacity:
            self._compact(stamp_ns)
        nl = self._n_legs
        self._stamps[self._count] = stamp_ns
        self._data[:nl, self._count] = self._fsr.volts_list(row[:nl].tolist())
        self._data[nl:, self._count] = row[nl:]
        self._count += 1
        self._last_ns = stamp_ns

    def _compact(self, stamp_ns: int) -> None:
        """Drop the oldest rows of the full buffer before the sample of ``stamp_ns`` comes in.

        Kept: the last ``window_s + 1`` s and every open window, but at least a quarter goes.
        """
        keep_from = stamp_ns - self._window_ns - NS_PER_S
        if self._pending:
            keep_from = min(keep_from, min(p[2] for p in self._pending))
        first = int(np.searchsorted(self._stamps[:self._count], keep_from, side='left'))
        first = max(first, self._count // 4)
        rest = self._count - first
        self._stamps[:rest] = self._stamps[first:self._count]
        self._data[:, :rest] = self._data[:, first:self._count]
        self._count = rest

    def add_samples(self, stamp_ns: npt.ArrayLike, force_n: npt.ArrayLike,
                    position_rad: npt.ArrayLike, command_rad: npt.ArrayLike,
                    current_a: npt.ArrayLike) -> tuple[list[tuple[int, StepResult]], IntArray]:
        """Add samples at once: the same results and state as ``add_sample`` row by row.

        Args:
            stamp_ns: (n,) int64 stamps, ns.
            force_n: (n, legs) forces, N.
            position_rad: (n, joints) measured positions, rad.
            command_rad: (n, joints) commanded positions, rad.
            current_a: (n, joints) motor currents, A.

        Returns:
            ``(results, refused)``: ``(row, StepResult)`` for every result ``add_sample`` would
            have returned, in order, and the int64 rows it would have refused with
            :class:`FrogTerrainError` (a stamp not after the previous accepted one, the wrong
            number of values, a non-finite value).

        Rows with the expected shapes are checked, converted and touchdown-tested vectorised;
        the buffer is then filled a slice at a time between the rows where a window closes or
        the buffer compacts, exactly where ``add_sample`` would do it, so that every window's
        features are computed from the same buffer slice as live. Any other input (other
        widths, dtypes, stamps beyond +-2**62 ns) is fed to ``add_sample`` row by row.
        """
        stamps = np.asarray(stamp_ns)
        n = len(stamps)
        if any(len(x) != n for x in (force_n, position_rad, command_rad, current_a)):
            raise FrogTerrainError('add_samples needs the same number of rows in every input')
        batch = self._batch_rows(stamps, force_n, position_rad, command_rad, current_a)
        if batch is None:
            return self._add_samples_one_by_one(stamp_ns, force_n, position_rad, command_rad,
                                                current_a)
        rows, stamps, forces, block, refused = batch
        k_rows = len(rows)
        if k_rows == 0:
            return [], refused
        previous_ns = self._last_ns
        results: list[tuple[int, StepResult]] = []
        if self._detector is not None:
            td_rows, td_legs = self._detector.update_many(stamps, forces)
            td_rows, td_legs = td_rows.tolist(), td_legs.tolist()
        else:
            td_rows, td_legs = [], []
        # Touchdowns after an input gap (the first accepted row compares with the last stamp).
        gap = np.empty(k_rows, dtype=bool)
        gap[1:] = np.diff(stamps) > self._max_gap_ns
        gap[0] = previous_ns is not None and int(stamps[0]) - previous_ns > self._max_gap_ns
        window_ns = self._window_ns
        legs = self.config.legs
        # Accepted row at which each open window closes: the first with a stamp past its end.
        closes = [self._close_row(stamps, td + window_ns) for _, _, td in self._pending]
        capacity = self._capacity
        done = 0  # accepted rows already in the buffer
        event = 0  # next touchdown to take in
        while True:
            k = min(min(closes, default=k_rows), done + capacity - self._count, k_rows)
            # Touchdowns before row k open windows (which may close before k).
            while event < len(td_rows) and td_rows[event] < k:
                r = td_rows[event]
                leg = legs[td_legs[event]]
                event += 1
                self._step_counts[leg] += 1
                t = int(stamps[r])
                if gap[r]:
                    results.append((int(rows[r]), StepResult(
                        leg, self._step_counts[leg], t, t, t, t, 0, None,
                        'touchdown_in_input_gap')))
                    continue
                self._pending.append((leg, self._step_counts[leg], t))
                closes.append(self._close_row(stamps, t + window_ns))
                k = min(k, closes[-1])
            if k >= k_rows:
                break
            self._write(stamps, block, done, k)
            done = k
            t = int(stamps[k])
            if k in closes:
                still, still_closes = [], []
                for (leg, index, td), close in zip(self._pending, closes, strict=True):
                    if close == k:
                        results.append((int(rows[k]), self._window(leg, index, td,
                                                                   td + window_ns, t)))
                    else:
                        still.append((leg, index, td))
                        still_closes.append(close)
                self._pending, closes = still, still_closes
            if self._count == capacity:
                self._compact(t)
        self._write(stamps, block, done, k_rows)
        self._last_ns = int(stamps[-1])
        return results, refused

    @staticmethod
    def _close_row(stamps: IntArray, end_ns: int) -> int:
        """Return the first row of ``stamps`` (increasing) past ``end_ns`` (len if none)."""
        end_ns = min(max(end_ns, _INT64_MIN), _INT64_MAX)
        return int(np.searchsorted(stamps, end_ns, side='right'))

    def _write(self, stamps: IntArray, block: FloatArray, a: int, b: int) -> None:
        """Append accepted rows ``a:b`` (stamps, channel-major values) to the buffer (fits)."""
        if b <= a:
            return
        c = self._count
        self._stamps[c:c + b - a] = stamps[a:b]
        self._data[:, c:c + b - a] = block[:, a:b]
        self._count = c + b - a

    def _batch_rows(self, stamps: np.ndarray, force_n: npt.ArrayLike,
                    position_rad: npt.ArrayLike, command_rad: npt.ArrayLike,
                    current_a: npt.ArrayLike) -> tuple | None:
        """Check and convert a batch; None when it must go row by row.

        Returns:
            (rows, stamps, forces, block, refused): the accepted rows, their stamps (int64),
            forces (rows, legs) N, their buffer columns (channel-major, forces in FSR volts)
            and the refused rows.
        """
        nl, nj = self._n_legs, self._n_joints
        if stamps.ndim != 1 or stamps.dtype.kind not in 'iu':
            return None
        n = len(stamps)
        arrays = []
        for x, width in ((force_n, nl), (position_rad, nj), (command_rad, nj),
                         (current_a, nj)):
            x = np.asarray(x)
            if x.shape != (n, width) or x.dtype.kind not in 'biuf':
                return None
            arrays.append(x)
        if n and not (-_STAMP_LIMIT < stamps.min() and stamps.max() < _STAMP_LIMIT):
            return None
        if self._last_ns is not None and not -_STAMP_LIMIT < self._last_ns < _STAMP_LIMIT:
            return None
        stamps = stamps.astype(np.int64, copy=False)
        force, position, command, current = arrays
        # Channel-major as in the buffer: forces (N for now), errors (deg), currents.
        block = np.empty((self._width, n))
        block[:nl] = force.T
        error = np.subtract(command, position, dtype=np.float64)
        # numpy's degrees is x * (180 / pi) (npy_rad2deg): the same product, bit for bit.
        error *= _RAD_TO_DEG
        block[nl:nl + nj] = error.T
        block[nl + nj:] = current.T
        valid = None if np.isfinite(block).all() else np.isfinite(block).all(axis=0)
        # A row is taken when valid and after the newest row taken before it, which is the
        # newest valid row before it (a valid row not taken is older than a taken one).
        last = _INT64_MIN if self._last_ns is None else self._last_ns
        if valid is None and n and stamps[0] > last and bool((stamps[1:] > stamps[:-1]).all()):
            rows = np.arange(n, dtype=np.int64)
            refused = np.zeros(0, dtype=np.int64)
        else:
            newest = np.maximum.accumulate(
                stamps if valid is None else np.where(valid, stamps, _INT64_MIN))
            before = np.empty(n, dtype=np.int64)
            before[:1] = last
            np.maximum(newest[:-1], last, out=before[1:])
            taken = stamps > before
            if valid is not None:
                taken &= valid
            rows = np.flatnonzero(taken)
            refused = np.flatnonzero(~taken)
            stamps, block = stamps[rows], block[:, rows]
        forces = block[:nl].copy()
        self._fsr.volts(forces, out=block[:nl])
        return rows, stamps, forces.T, block, refused

    def _add_samples_one_by_one(self, stamp_ns, force_n, position_rad, command_rad,
                                current_a) -> tuple[list[tuple[int, StepResult]], IntArray]:
        """Feed ``add_sample`` row by row (inputs the vectorised path does not take)."""
        results: list[tuple[int, StepResult]] = []
        refused = []
        for i in range(len(stamp_ns)):
            try:
                out = self.add_sample(stamp_ns[i], force_n[i], position_rad[i], command_rad[i],
                                      current_a[i])
            except FrogTerrainError:
                refused.append(i)
                continue
            results += [(i, r) for r in out]
        return results, np.array(refused, dtype=np.int64)

    def _close_windows(self, stamp_ns: int) -> list[StepResult]:
        """Close every pending window whose end precedes ``stamp_ns``."""
        if not self._pending:
            return []
        results = []
        still = []
        for leg, index, td in self._pending:
            end = td + self._window_ns
            if stamp_ns <= end:
                still.append((leg, index, td))
                continue
            results.append(self._window(leg, index, td, end, stamp_ns))
        self._pending = still
        return results

    def _window(self, leg: str, index: int, td: int, end: int, closed: int) -> StepResult:
        """Compute the features of the samples in [td, end]."""
        stamps = self._stamps[:self._count]
        lo = int(np.searchsorted(stamps, td, side='left'))
        hi = int(np.searchsorted(stamps, end, side='right'))
        n = hi - lo
        if n == 0 or n < self.config.min_sample_fraction * self._expected:
            return StepResult(leg, index, td, int(stamps[lo]) if n else td,
                              int(stamps[hi - 1]) if n else td, closed, n, None,
                              'window_incomplete')
        values = channel_features(self._data[:, lo:hi], self._n_legs, self._n_joints,
                                  self.config.features)
        return StepResult(leg, index, td, int(stamps[lo]), int(stamps[hi - 1]), closed, n,
                          values)


__all__ = ['CURRENT_STATS', 'ERROR_STATS', 'ExtractorConfig', 'FORCE_STATS', 'FeatureConfig',
           'StepResult', 'StepWindowExtractor', 'TOUCHDOWN_SOURCES', 'TouchdownConfig',
           'TouchdownDetector', 'channel_features', 'feature_names', 'step_features']
