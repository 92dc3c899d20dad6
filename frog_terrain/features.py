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
same features whatever the arrival timing. Samples come in one at a time
(``StepWindowExtractor.add_sample``), live and offline alike.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.fsr import FsrCalibration

FloatArray = npt.NDArray[np.float64]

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


class OpenWindow(NamedTuple):
    """A window opened by a touchdown and not closed yet.

    Attributes:
        leg: the moving leg.
        step_index: its contact index.
        touchdown_ns: message time of the touchdown, ns (the window is
            ``[touchdown_ns, touchdown_ns + window_s]``).
    """

    leg: str
    step_index: int
    touchdown_ns: int


class StepWindowExtractor:
    """Buffer joined samples and emit one feature vector per touchdown window (message time).

    Feed complete samples (all signals of one control tick, same stamp) in stamp order with
    ``add_sample``; with ``touchdown_source='contact'`` also feed ``add_touchdown``. A window is
    ``[touchdown, touchdown + window_s]`` and closes when the first sample past its end arrives.
    A touchdown detected on the first sample after an input gap (more than
    :data:`MAX_GAP_PERIODS` nominal periods without a sample) cannot be dated: it opens no window
    and comes back as a dropped result ('touchdown_in_input_gap').

    The samples are kept in a buffer of ``capacity`` columns: ``_stamps`` (ns) and ``_data``,
    channel-major (see :func:`channel_features`) with the forces already in FSR volts, so that
    a closing window is a view of it. When full, the oldest columns no open window needs go.
    """

    def __init__(self, config: ExtractorConfig) -> None:
        """Allocate the sample buffer (window plus margin)."""
        self.config = config
        self.names = config.names
        self._n_legs = len(config.legs)
        self._n_joints = len(config.joint_names)
        self._window_ns = int(round(config.window_s * NS_PER_S))
        self._expected = config.window_s * config.sample_rate_hz + 1.0
        self._capacity = int(2 * (config.window_s + 1.0) * config.sample_rate_hz) + 64
        self._stamps = np.zeros(self._capacity, dtype=np.int64)
        self._data = np.zeros((self._n_legs + 2 * self._n_joints, self._capacity))
        self._count = 0  # columns of the buffer in use
        self._last_ns: int | None = None
        self._open: list[OpenWindow] = []
        self._seen: set[tuple[str, int]] = set()  # (leg, step_index) of contact touchdowns
        self._step_counts = dict.fromkeys(config.legs, 0)
        # A touchdown first seen after more than this silence is not dated: no window.
        self._max_gap_ns = int(round(MAX_GAP_PERIODS * NS_PER_S / config.sample_rate_hz))
        self._detector = (TouchdownDetector(self._n_legs, config.touchdown)
                          if config.touchdown_source == 'force' else None)

    @property
    def open_windows(self) -> tuple[OpenWindow, ...]:
        """Return the windows opened and not yet closed."""
        return tuple(self._open)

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
        if self._count and touchdown_ns < int(self._stamps[0]):
            return 'touchdown_too_old'
        self._seen.add(key)
        if len(self._seen) > 4096:
            self._seen = {k for k in self._seen if k[1] > int(step_index) - 64}
        self._open.append(OpenWindow(leg, int(step_index), int(touchdown_ns)))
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
        nl, nj = self._n_legs, self._n_joints
        row = np.empty(nl + 2 * nj)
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
        after_gap = self._last_ns is not None and stamp_ns - self._last_ns > self._max_gap_ns
        results = self._close_windows(stamp_ns)
        self._append(stamp_ns, row)
        if self._detector is None:
            return results
        for i in self._detector.update(stamp_ns, row[:nl]):
            leg = self.config.legs[i]
            self._step_counts[leg] += 1
            if after_gap:
                # The foot landed while no sample came: the window would start late.
                results.append(StepResult(leg, self._step_counts[leg], stamp_ns, stamp_ns,
                                          stamp_ns, stamp_ns, 0, None,
                                          'touchdown_in_input_gap'))
            else:
                self._open.append(OpenWindow(leg, self._step_counts[leg], stamp_ns))
        return results

    def _append(self, stamp_ns: int, row: FloatArray) -> None:
        """Append a sample (forces N, errors deg, currents A), first making room if full."""
        if self._count == self._capacity:
            self._drop_oldest(stamp_ns)
        nl = self._n_legs
        self._stamps[self._count] = stamp_ns
        self._data[:nl, self._count] = self.config.features.fsr.volts(row[:nl])
        self._data[nl:, self._count] = row[nl:]
        self._count += 1
        self._last_ns = stamp_ns

    def _drop_oldest(self, stamp_ns: int) -> None:
        """Drop the columns older than ``window_s + 1`` s and every open window (>= a quarter)."""
        keep_from = stamp_ns - self._window_ns - NS_PER_S
        keep_from = min([keep_from] + [w.touchdown_ns for w in self._open])
        first = int(np.searchsorted(self._stamps[:self._count], keep_from, side='left'))
        first = max(first, self._count // 4)
        rest = self._count - first
        self._stamps[:rest] = self._stamps[first:self._count]
        self._data[:, :rest] = self._data[:, first:self._count]
        self._count = rest

    def _close_windows(self, stamp_ns: int) -> list[StepResult]:
        """Close every open window whose end precedes ``stamp_ns``, in opening order."""
        results = []
        still_open = []
        for window in self._open:
            if stamp_ns <= window.touchdown_ns + self._window_ns:
                still_open.append(window)
            else:
                results.append(self._features(window, stamp_ns))
        self._open = still_open
        return results

    def _features(self, window: OpenWindow, closed_ns: int) -> StepResult:
        """Return the result of the samples in ``[touchdown, touchdown + window_s]``."""
        leg, index, td = window
        stamps = self._stamps[:self._count]
        lo = int(np.searchsorted(stamps, td, side='left'))
        hi = int(np.searchsorted(stamps, td + self._window_ns, side='right'))
        n = hi - lo
        if n == 0 or n < self.config.min_sample_fraction * self._expected:
            return StepResult(leg, index, td, int(stamps[lo]) if n else td,
                              int(stamps[hi - 1]) if n else td, closed_ns, n, None,
                              'window_incomplete')
        values = channel_features(self._data[:, lo:hi], self._n_legs, self._n_joints,
                                  self.config.features)
        return StepResult(leg, index, td, int(stamps[lo]), int(stamps[hi - 1]), closed_ns, n,
                          values)


__all__ = ['CURRENT_STATS', 'ERROR_STATS', 'ExtractorConfig', 'FORCE_STATS', 'FeatureConfig',
           'OpenWindow', 'StepResult', 'StepWindowExtractor', 'TOUCHDOWN_SOURCES',
           'TouchdownConfig', 'TouchdownDetector', 'channel_features', 'feature_names',
           'step_features']
