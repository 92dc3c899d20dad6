"""Per-step features of the whole body's interaction dynamics (FROG-I paper, eqs. 15-18).

One window per touchdown of a moving leg, in message time, over its colliding and stance phases
(paper, Sec. 2.1): of fixed duration (FROG-I's 2.2 s), from touchdown to lift-off plus a margin
(``WindowConfig.mode = 'stance'``), or a fraction of the leg's gait period (``'gait'``). Inside
it, for every foot the force signal gives eq. (16) ``s_f = (mean, std, min, max, k_f)`` with
``k_f`` the number of samples above the force threshold: FROG-I's FSR voltage (``fsr``) against
3 V, or, for any other robot, the force in newtons against ``force_threshold_n``; for every
joint the position error ``command - measured`` in degrees gives eq. (17)
``s_e = (mean, std, min, max, k_e1, k_e2)`` with the counts above ``+error_threshold_deg`` and
below ``-error_threshold_deg`` (1 deg); the motor current in amperes gives eq. (18)
``s_c = (mean, std, min, max)``. The vector is ordered as eq. (15): all force features, then all
error features, then all current features. Which groups a robot has is its ``FeatureLayout``:
force always, position errors only with joint commands, currents only with joint efforts.

Touchdowns come either from the contact detector's messages or, so that the extractor is
self-sufficient on FROG-I, from ``TouchdownDetector`` on the foot force (a threshold with a
minimum air time). Everything runs on integer-nanosecond message stamps: the same samples give the
same features whatever the arrival timing. Samples come in one at a time
(``StepWindowExtractor.add_sample``), live and offline alike.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import math
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.fsr import FsrCalibration
from frog_terrain.impedance_features import IMPEDANCE_STATS, ImpedanceTracker, impedance_names

FloatArray = npt.NDArray[np.float64]

NS_PER_S = 1_000_000_000
FORCE_STATS: tuple[str, ...] = ('mean', 'std', 'min', 'max', 'count_above')  # eq. (16)
ERROR_STATS: tuple[str, ...] = ('mean', 'std', 'min', 'max', 'count_above', 'count_below')  # (17)
CURRENT_STATS: tuple[str, ...] = ('mean', 'std', 'min', 'max')  # eq. (18)
GROUP_STATS: dict[str, tuple[str, ...]] = {
    'force': FORCE_STATS, 'error': ERROR_STATS, 'current': CURRENT_STATS}
TOUCHDOWN_SOURCES: tuple[str, ...] = ('force', 'contact')
FORCE_UNITS: tuple[str, ...] = ('fsr_volts', 'newtons')
WINDOW_MODES: tuple[str, ...] = ('fixed', 'stance', 'gait')
FROG_LEGS: tuple[str, ...] = ('rf', 'lf', 'rh', 'lh')
FROG_JOINTS: tuple[str, ...] = ('hip', 'knee')


def feature_names(legs: Sequence[str], joints: Sequence[str]) -> tuple[str, ...]:
    """Return the names of the eq. (15) vector, legs and joints in the given order.

    Names: ``force_<leg>_<stat>``, ``error_<leg>_<joint>_<stat>`` and
    ``current_<leg>_<joint>_<stat>`` (every leg has the same ``joints``; see
    :class:`FeatureLayout` for any other robot).
    """
    if len(legs) == 0 or len(joints) == 0:
        raise FrogTerrainError('feature_names needs at least one leg and one joint')
    return FeatureLayout.with_joints(tuple(legs), tuple(joints)).names


def _names(value: Sequence[str], what: str) -> tuple[str, ...]:
    """Return ``value`` as a tuple of distinct, non-empty names, or raise naming ``what``."""
    names = tuple(str(v) for v in value)
    if any(not n.strip() or n != n.strip() for n in names):
        raise FrogTerrainError(f'{what} must be non-empty names without surrounding spaces, got '
                               f'{list(names)}')
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise FrogTerrainError(f'{what} must be distinct, got {dup} more than once')
    return names


@dataclass(frozen=True)
class FeatureLayout:
    """What a robot measures, and so which eq. (15) features each of its steps has.

    Attributes:
        legs: leg names (topics ``<leg>/foot_wrench``), in feature order; 1 or more.
        joints: per leg, the ``JointState`` names of its joints (any count, also none); the
            position error and current features follow this order, leg-major.
        force_scale: per leg, newtons per unit of the foot force reading (a driver that
            publishes counts); () = 1 N per unit for every leg.
        force_units: the unit of the force features: 'fsr_volts' (FROG-I: the force in N
            through its FSR divider model, ``fsr``, eq. 16 counted above 3 V) or 'newtons'.
        commands: the robot logs joint commands: position error features (eq. 17).
        currents: the robot logs joint efforts (motor currents, A): current features (eq. 18).
        description: name of the robot description the layout comes from ('' = not named).
        impedance: the fused group ``impedance`` (HADE's k and b per leg and step, from the
            leg kinematics and the foot force: :mod:`frog_terrain.impedance_features`); needs
            a hip and a knee per leg. Off in the shipped model.
    """

    legs: tuple[str, ...] = FROG_LEGS
    joints: tuple[tuple[str, ...], ...] = tuple(
        tuple(f'{leg}_{joint}' for joint in FROG_JOINTS) for leg in FROG_LEGS)
    force_scale: tuple[float, ...] = ()
    force_units: str = 'fsr_volts'
    commands: bool = True
    currents: bool = True
    description: str = ''
    impedance: bool = False

    def __post_init__(self) -> None:
        """Check the names, the scale and the units."""
        object.__setattr__(self, 'legs', _names(self.legs, 'legs'))
        if not self.legs:
            raise FrogTerrainError('legs must hold at least one leg name')
        joints = tuple(tuple(str(j) for j in leg) for leg in self.joints)
        if len(joints) != len(self.legs):
            raise FrogTerrainError(f'joints must give one list per leg ({len(self.legs)} legs: '
                                   f'{", ".join(self.legs)}), got {len(joints)}')
        _names([j for leg in joints for j in leg], 'joint names')
        object.__setattr__(self, 'joints', joints)
        scale = tuple(float(x) for x in self.force_scale)
        if len(scale) == 1:
            scale = scale * len(self.legs)
        if scale and len(scale) != len(self.legs):
            raise FrogTerrainError(f'force_scale must give one value per leg ({len(self.legs)}) '
                                   f'or one for all, got {len(scale)}')
        if any(not np.isfinite(x) or x <= 0.0 for x in scale):
            raise FrogTerrainError(f'force_scale must be > 0 N per unit, got {list(scale)}')
        object.__setattr__(self, 'force_scale', scale)
        if self.force_units not in FORCE_UNITS:
            raise FrogTerrainError(f'force_units must be one of {FORCE_UNITS}, got '
                                   f'{self.force_units!r}')
        if self.description != self.description.strip():
            raise FrogTerrainError(f'description {self.description!r} has surrounding spaces')
        if self.impedance and any(len(leg) != 2 for leg in joints):
            raise FrogTerrainError('impedance features need two joints (hip, knee) per leg, got '
                                   f'{[len(leg) for leg in joints]}')

    @classmethod
    def with_joints(cls, legs: Sequence[str], joints: Sequence[str],
                    **kwargs: object) -> 'FeatureLayout':
        """Return the layout of legs that share joint names: ``<leg>_<joint>`` (FROG-I's way)."""
        legs = tuple(legs)
        return cls(legs=legs, joints=tuple(tuple(f'{leg}_{j}' for j in joints) for leg in legs),
                   **kwargs)  # type: ignore[arg-type]

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Return every leg's joints, leg-major (the columns of positions, commands, currents)."""
        return tuple(j for leg in self.joints for j in leg)

    @property
    def groups(self) -> tuple[str, ...]:
        """Return the feature groups present, in eq. (15) order."""
        has_joints = bool(self.joint_names)
        return (('force',) + (('error',) if self.commands and has_joints else ())
                + (('current',) if self.currents and has_joints else ())
                + (('impedance',) if self.impedance else ()))

    @property
    def scale(self) -> FloatArray:
        """Return (legs,) newtons per unit of each foot's force reading."""
        return np.asarray(self.force_scale or (1.0,) * len(self.legs), dtype=np.float64)

    @property
    def names(self) -> tuple[str, ...]:
        """Return the eq. (15) feature names: force, then error, then current."""
        names = [f'force_{leg}_{stat}' for leg in self.legs for stat in FORCE_STATS]
        for group in self.groups[1:]:
            if group in GROUP_STATS:
                names += [f'{group}_{joint}_{stat}' for joint in self.joint_names
                          for stat in GROUP_STATS[group]]
        if self.impedance:
            names += impedance_names(self.legs)
        return tuple(names)

    def to_dict(self) -> dict[str, object]:
        """Return the layout as JSON-ready values (the model file's record)."""
        return {'description': self.description, 'legs': list(self.legs),
                'joints': [list(leg) for leg in self.joints],
                'force_scale': list(self.scale.tolist()), 'force_units': self.force_units,
                'commands': self.commands, 'currents': self.currents,
                **({'impedance': True} if self.impedance else {})}

    @classmethod
    def from_dict(cls, values: dict[str, object]) -> 'FeatureLayout':
        """Return the layout of :meth:`to_dict`'s values (FrogTerrainError when invalid)."""
        try:
            return cls(legs=tuple(values['legs']),  # type: ignore[arg-type]
                       joints=tuple(tuple(leg) for leg in values['joints']),  # type: ignore
                       force_scale=tuple(values.get('force_scale', ())),  # type: ignore
                       force_units=str(values.get('force_units', 'newtons')),
                       commands=bool(values.get('commands', True)),
                       currents=bool(values.get('currents', True)),
                       description=str(values.get('description', '')),
                       impedance=bool(values.get('impedance', False)))
        except (KeyError, TypeError) as error:
            raise FrogTerrainError(f'feature layout record is incomplete: {error}') from None


FROG_LAYOUT = FeatureLayout()
"""FROG-I's layout: four legs rf, lf, rh, lh with hip and knee, FSR volts, all three groups."""


def layout_from_names(names: Sequence[str]) -> FeatureLayout:
    """Return the layout that feature names show (legs, joints, groups; units unknown: volts).

    A joint is given to the leg whose name prefixes it (``<leg>_...``); the others go to the
    first leg. Used for tables and for model files that do not record their layout.
    """
    legs: list[str] = []
    joints: dict[str, list[str]] = {'error': [], 'current': []}
    impedance = False
    for name in names:
        group, _, rest = name.partition('_')
        if group == 'impedance' and rest.rpartition('_')[2] in IMPEDANCE_STATS:
            impedance = True
            continue
        stats = GROUP_STATS.get(group)
        if stats is None:
            continue
        stat = next((s for s in sorted(stats, key=len, reverse=True)
                     if rest.endswith('_' + s)), None)
        if stat is None:
            continue
        channel = rest[:-len(stat) - 1]
        target = legs if group == 'force' else joints[group]
        if channel and channel not in target:
            target.append(channel)
    if not legs:
        raise FrogTerrainError('feature names hold no force_<leg>_<stat> column: not a step '
                               'feature table')
    joint_list = joints['error'] or joints['current']
    per_leg: dict[str, list[str]] = {leg: [] for leg in legs}
    for joint in joint_list:
        owner = next((leg for leg in legs if joint.startswith(leg + '_')), legs[0])
        per_leg[owner].append(joint)
    return FeatureLayout(legs=tuple(legs), joints=tuple(tuple(per_leg[leg]) for leg in legs),
                         commands=bool(joints['error']), currents=bool(joints['current']),
                         impedance=impedance)


def layout_differences(model: FeatureLayout, given: FeatureLayout,
                       names_only: bool = False) -> list[str]:
    """Return what differs between the layout a model was trained for and a given one.

    With ``names_only`` (a table, whose column names cannot tell units or scales) only the
    legs, joints and groups are compared. An empty description matches any.
    """
    out = []
    if (not names_only and model.description and given.description
            and model.description != given.description):
        out.append(f'description {model.description!r} vs {given.description!r}')
    if model.legs != given.legs:
        out.append(f'legs {", ".join(model.legs)} vs {", ".join(given.legs)}')
    if model.groups != given.groups:
        out.append(f'feature groups {", ".join(model.groups)} vs {", ".join(given.groups)}')
    if model.joint_names != given.joint_names and (model.groups[1:] or given.groups[1:]):
        out.append(f'joints {", ".join(model.joint_names) or "none"} vs '
                   f'{", ".join(given.joint_names) or "none"}')
    if not names_only:
        if model.force_units != given.force_units:
            out.append(f'force units {model.force_units} vs {given.force_units}')
        same_legs = len(model.legs) == len(given.legs)
        if same_legs and not np.allclose(model.scale, given.scale):
            out.append(f'force scale {model.scale.tolist()} vs {given.scale.tolist()} N/unit')
    return out


@dataclass(frozen=True)
class FeatureConfig:
    """Thresholds of eqs. (16)-(17) and the FSR calibration.

    Attributes:
        force_threshold_v: FSR voltage above which a sample counts in ``k_f``, V (paper: 3 V;
            layouts in 'fsr_volts').
        error_threshold_deg: position error threshold for ``k_e1`` / ``k_e2``, deg (paper: 1).
        fsr: newtons -> volts calibration of the foot sensor.
        force_threshold_n: force above which a sample counts in ``k_f``, N (layouts in
            'newtons'; default 180 N, the force of FROG-I's 3 V).
    """

    force_threshold_v: float = 3.0
    error_threshold_deg: float = 1.0
    fsr: FsrCalibration = field(default_factory=FsrCalibration)
    force_threshold_n: float = 180.0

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
        if not np.isfinite(self.force_threshold_n):
            raise FrogTerrainError(
                f'force_threshold_n must be finite, got {self.force_threshold_n}')

    def force_signal(self, force_n: npt.ArrayLike, layout: FeatureLayout) -> FloatArray:
        """Return the eq. (16) force signal of forces in N: FSR volts or newtons (``layout``)."""
        if layout.force_units == 'fsr_volts':
            return self.fsr.volts(force_n)
        return np.asarray(force_n, dtype=np.float64)

    def force_threshold(self, layout: FeatureLayout) -> float:
        """Return the eq. (16) count threshold in the layout's force unit (V or N)."""
        return (self.force_threshold_v if layout.force_units == 'fsr_volts'
                else self.force_threshold_n)


def step_features(force_n: FloatArray, error_deg: FloatArray | None,
                  current_a: FloatArray | None, config: FeatureConfig,
                  layout: FeatureLayout | None = None) -> FloatArray:
    """Return the eq. (15) feature vector of one window.

    Args:
        force_n: (n, legs) normal foot forces, N (converted to FSR volts for 'fsr_volts').
        error_deg: (n, joints) position errors ``command - measured``, deg, joints leg-major;
            None when the layout has no error group.
        current_a: (n, joints) motor currents, A; None when the layout has no current group.
        config: thresholds and calibration.
        layout: which groups, and the force unit (default: FROG-I's, every leg's joints the
            same count, from the array widths).

    Returns:
        (5 * legs + 6 * joints [errors] + 4 * joints [currents],) values in ``layout.names``
        order.
    """
    force_n = np.asarray(force_n, dtype=np.float64)
    signals = [np.asarray(a, dtype=np.float64) for a in (error_deg, current_a) if a is not None]
    if force_n.ndim != 2 or any(a.ndim != 2 for a in signals):
        raise FrogTerrainError('step_features expects 2-D arrays (samples, channels)')
    n = force_n.shape[0]
    if n == 0 or any(a.shape[0] != n for a in signals):
        raise FrogTerrainError(
            f'step_features needs the same number (> 0) of samples in every signal, got '
            f'{[force_n.shape[0]] + [a.shape[0] for a in signals]}')
    if len(signals) == 2 and signals[0].shape[1] != signals[1].shape[1]:
        raise FrogTerrainError('error and current must have the same joints')
    nl = force_n.shape[1]
    nj = signals[0].shape[1] if signals else 0
    if layout is None:
        per_leg = nj // nl if nj % nl == 0 else 0
        layout = FeatureLayout(
            legs=tuple(f'leg{i}' for i in range(nl)),
            joints=tuple(tuple(f'leg{i}_j{j}' for j in range(per_leg)) for i in range(nl))
            if per_leg else ((tuple(f'j{j}' for j in range(nj)),) + ((),) * (nl - 1)),
            commands=error_deg is not None, currents=current_a is not None)
    if (len(layout.legs), len(layout.joint_names) if signals else 0) != (nl, nj):
        raise FrogTerrainError(f'arrays of {nl} legs and {nj} joints do not match the layout '
                               f'({len(layout.legs)} legs, {len(layout.joint_names)} joints)')
    block = np.empty((nl + len(signals) * nj, n))
    block[:nl] = config.force_signal((force_n * layout.scale).T, layout)
    for i, a in enumerate(signals):
        block[nl + i * nj:nl + (i + 1) * nj] = a.T
    return channel_features(block, nl, nj, config, errors=error_deg is not None,
                            currents=current_a is not None,
                            force_threshold=config.force_threshold(layout))


def channel_features(block: FloatArray, n_legs: int, n_joints: int, config: FeatureConfig,
                     errors: bool = True, currents: bool = True,
                     force_threshold: float | None = None) -> FloatArray:
    """Return the eq. (15) feature vector of one window held channel-major.

    ``block`` is (n_legs [+ n_joints] [+ n_joints], samples): the force signal (FSR volts or
    N), then position errors (deg, when ``errors``), then currents (A, when ``currents``), one
    channel per row, each row contiguous (a view into a larger buffer is fine). Channel-major,
    every statistic reduces contiguous rows: a third of the time of column reductions on
    (samples, channels). :func:`step_features` gives the same values from (samples, channels)
    arrays in newtons. ``force_threshold`` is the eq. (16) count threshold in the force
    signal's unit (default ``config.force_threshold_v``).
    """
    nl, nj = n_legs, n_joints
    ne = nj if errors else 0
    nc = nj if currents else 0
    mean = block.mean(axis=1)
    std = np.sqrt(np.maximum((block * block).mean(axis=1) - mean * mean, 0.0))
    lo = block.min(axis=1)
    hi = block.max(axis=1)
    thr_f = config.force_threshold_v if force_threshold is None else force_threshold
    out = np.empty(5 * nl + 6 * ne + 4 * nc)
    f = out[:5 * nl].reshape(nl, 5)
    f[:, 0], f[:, 1], f[:, 2], f[:, 3] = mean[:nl], std[:nl], lo[:nl], hi[:nl]
    f[:, 4] = (block[:nl] > thr_f).sum(axis=1)  # k_f of eq. (16)
    if ne:
        thr_e = config.error_threshold_deg
        err = block[nl:nl + ne]
        e = out[5 * nl:5 * nl + 6 * ne].reshape(ne, 6)
        s = slice(nl, nl + ne)
        e[:, 0], e[:, 1], e[:, 2], e[:, 3] = mean[s], std[s], lo[s], hi[s]
        e[:, 4] = (err > thr_e).sum(axis=1)  # k_e1 of eq. (17)
        e[:, 5] = (err < -thr_e).sum(axis=1)  # k_e2
    if nc:
        c = out[5 * nl + 6 * ne:].reshape(nc, 4)
        s = slice(nl + ne, nl + ne + nc)
        c[:, 0], c[:, 1], c[:, 2], c[:, 3] = mean[s], std[s], lo[s], hi[s]  # eq. (18)
    return out


@dataclass(frozen=True)
class TouchdownConfig:
    """Force-threshold touchdown detection (used when the extractor detects touchdowns itself).

    A touchdown is the first sample whose force reaches ``on_n`` after the force stayed below
    ``off_n`` for at least ``min_air_s`` (hysteresis plus a minimum swing time, so that impact
    bounces do not open new windows); a lift-off is the first sample below ``off_n`` after a
    touchdown.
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
        if not np.isfinite(self.min_air_s) or not 0.0 <= self.min_air_s <= MAX_SWING_S:
            raise FrogTerrainError(f'min_air_s must be in [0, {MAX_SWING_S:g}] s, got '
                                   f'{self.min_air_s}')


MAX_SWING_S = 5.0
"""Longest swing whose readings give a foot's in-air level ('in_air'), s (older ones go)."""
FORCE_BASELINES = ('none', 'in_air')
"""What the force features are relative to: the reading itself, or the foot's in-air level."""


class TouchdownDetector:
    """Detect touchdowns and lift-offs of several feet from their forces (message time)."""

    def __init__(self, n_legs: int, config: TouchdownConfig) -> None:
        """Start every foot as 'in contact', so that the first touchdown needs a real swing."""
        self.config = config
        self._in_air = [False] * n_legs
        self._air_since_ns: list[int | None] = [None] * n_legs
        self._min_air_ns = int(round(config.min_air_s * NS_PER_S))
        self.liftoffs: list[int] = []  # feet that lifted off at the last update

    @property
    def in_air(self) -> tuple[bool, ...]:
        """Return per foot whether it is in the air (below ``off_n`` since its lift-off)."""
        return tuple(self._in_air)

    def update(self, stamp_ns: int, force_n: Sequence[float]) -> list[int]:
        """Feed one sample (N); return the feet that touched down (``liftoffs``: lifted off)."""
        cfg = self.config
        events = []
        self.liftoffs = []
        for i, f in enumerate(force_n):
            if f < cfg.off_n:
                if not self._in_air[i]:
                    self._in_air[i] = True
                    self._air_since_ns[i] = stamp_ns
                    self.liftoffs.append(i)
            elif f >= cfg.on_n and self._in_air[i]:
                self._in_air[i] = False
                since = self._air_since_ns[i]
                if since is not None and stamp_ns - since >= self._min_air_ns:
                    events.append(i)
        return events


@dataclass(frozen=True)
class WindowConfig:
    """Where a step window ends, relative to its touchdown, the stance or the gait.

    Attributes:
        mode: 'fixed' (``window_s`` after touchdown: FROG-I's 2.2 s at 0.06 m/s), 'stance'
            (touchdown to lift-off plus ``margin_s``) or 'gait' (``gait_fraction`` of the
            leg's last touchdown-to-touchdown period; a leg's first step has none: dropped as
            'gait_period_unknown').
        margin_s: time kept after lift-off in 'stance' mode, s.
        gait_fraction: share of the gait period in 'gait' mode, (0, 1].
    """

    mode: str = 'fixed'
    margin_s: float = 0.05
    gait_fraction: float = 0.5

    def __post_init__(self) -> None:
        """Check the mode and its settings."""
        if self.mode not in WINDOW_MODES:
            raise FrogTerrainError(f'window mode must be one of {WINDOW_MODES}, got '
                                   f'{self.mode!r}')
        if not np.isfinite(self.margin_s) or not 0.0 <= self.margin_s <= 10.0:
            raise FrogTerrainError(f'window margin_s must be in [0, 10] s, got {self.margin_s}')
        if not np.isfinite(self.gait_fraction) or not 0.0 < self.gait_fraction <= 1.0:
            raise FrogTerrainError(
                f'window gait_fraction must be in (0, 1], got {self.gait_fraction}')


@dataclass(frozen=True)
class ExtractorConfig:
    """Window and input settings of the streaming extractor.

    Attributes:
        legs, joints: FROG-I-style names (joint columns ``<leg>_<joint>``, leg-major), used
            when no ``layout`` is given; with a layout they are set from it.
        window_s: window duration after touchdown, s (paper: about 2.2 s at 0.06 m/s); in
            'stance' and 'gait' modes the longest window accepted (longer: 'window_too_long').
        sample_rate_hz: nominal sample rate, Hz, for the expected sample count.
        min_sample_fraction: a window with fewer than this share of the expected samples is
            dropped (reason 'window_incomplete') rather than published.
        touchdown_source: 'force' (detect here) or 'contact' (``add_touchdown`` calls).
        features: thresholds and FSR calibration.
        touchdown: force-threshold detector settings.
        layout: legs, joints, force scale and units, groups (default: from legs and joints).
        window: where windows end (default: ``window_s`` after touchdown).
        force_baseline: 'none' (forces as read: FROG-I's FSRs read 0 N in the air) or
            'in_air' (each foot's force relative to its in-air level, the mean of its reading
            over its last swing: a sensor with an offset that differs per foot and session).
    """

    legs: tuple[str, ...] = FROG_LEGS
    joints: tuple[str, ...] = FROG_JOINTS
    window_s: float = 2.2
    sample_rate_hz: float = 500.0
    min_sample_fraction: float = 0.9
    touchdown_source: str = 'force'
    features: FeatureConfig = field(default_factory=FeatureConfig)
    touchdown: TouchdownConfig = field(default_factory=TouchdownConfig)
    layout: FeatureLayout | None = None
    window: WindowConfig = field(default_factory=WindowConfig)
    force_baseline: str = 'none'

    def __post_init__(self) -> None:
        """Check every setting."""
        if self.layout is None:
            if len(self.legs) == 0 or len(set(self.legs)) != len(self.legs):
                raise FrogTerrainError(f'legs must be distinct and non-empty, got {self.legs}')
            if len(self.joints) == 0 or len(set(self.joints)) != len(self.joints):
                raise FrogTerrainError(
                    f'joints must be distinct and non-empty, got {self.joints}')
            object.__setattr__(self, 'layout', FeatureLayout.with_joints(self.legs, self.joints))
        else:
            object.__setattr__(self, 'legs', self.layout.legs)
            object.__setattr__(self, 'joints', ())
        if not np.isfinite(self.window_s) or not 0.0 < self.window_s <= 60.0:
            raise FrogTerrainError(f'window_s must be in (0, 60] s, got {self.window_s}')
        if not np.isfinite(self.sample_rate_hz) or not (
                0.0 < self.sample_rate_hz <= MAX_SAMPLE_RATE_HZ):
            raise FrogTerrainError(f'sample_rate_hz must be in (0, {MAX_SAMPLE_RATE_HZ:g}] Hz, '
                                   f'got {self.sample_rate_hz}')
        if not 0.0 <= self.min_sample_fraction <= 1.0:
            raise FrogTerrainError(
                f'min_sample_fraction must be in [0, 1], got {self.min_sample_fraction}')
        if self.force_baseline not in FORCE_BASELINES:
            raise FrogTerrainError(f'force_baseline must be one of {FORCE_BASELINES}, got '
                                   f'{self.force_baseline!r}')
        if self.touchdown_source not in TOUCHDOWN_SOURCES:
            raise FrogTerrainError(
                f'touchdown_source must be one of {TOUCHDOWN_SOURCES}, got '
                f'{self.touchdown_source!r}')

    @property
    def feature_layout(self) -> FeatureLayout:
        """Return the layout (never None after construction)."""
        assert self.layout is not None
        return self.layout

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Return the joint names (``JointState`` names) in column order."""
        return self.feature_layout.joint_names

    @property
    def names(self) -> tuple[str, ...]:
        """Return the feature names of the vector this extractor produces."""
        return self.feature_layout.names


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
        touchdown_ns: message time of the touchdown, ns (the window starts there and ends as
            :class:`WindowConfig` says).
    """

    leg: str
    step_index: int
    touchdown_ns: int


class StepWindowExtractor:
    """Buffer joined samples and emit one feature vector per touchdown window (message time).

    Feed complete samples (all signals of one control tick, same stamp) in stamp order with
    ``add_sample``; with ``touchdown_source='contact'`` also feed ``add_touchdown`` (and, in
    'stance' mode, ``add_liftoff``). A window is ``[touchdown, end]`` (see
    :class:`WindowConfig`) and closes when the first sample past its end arrives.
    A touchdown detected on the first sample after an input gap (more than
    :data:`MAX_GAP_PERIODS` nominal periods without a sample) cannot be dated: it opens no window
    and comes back as a dropped result ('touchdown_in_input_gap').

    The samples are kept in a buffer of ``capacity`` columns: ``_stamps`` (ns) and ``_data``,
    channel-major (see :func:`channel_features`) with the forces already in the layout's force
    unit, so that a closing window is a view of it. When full, the oldest columns no open window
    needs go.
    """

    def __init__(self, config: ExtractorConfig) -> None:
        """Allocate the sample buffer (window plus margin)."""
        self.config = config
        self.layout = config.feature_layout
        self.names = config.names
        self._n_legs = len(config.legs)
        self._n_joints = len(config.joint_names)
        groups = self.layout.groups
        self._errors, self._currents = 'error' in groups, 'current' in groups
        self._n_err = self._n_joints if self._errors else 0
        self._n_cur = self._n_joints if self._currents else 0
        self._scale = self.layout.scale
        self._force_threshold = config.features.force_threshold(self.layout)
        self._window_ns = int(round(config.window_s * NS_PER_S))
        self._margin_ns = int(round(config.window.margin_s * NS_PER_S))
        self._expected = config.window_s * config.sample_rate_hz + 1.0
        self._capacity = int(2 * (config.window_s + config.window.margin_s + 1.0)
                             * config.sample_rate_hz) + 64
        self._stamps = np.zeros(self._capacity, dtype=np.int64)
        self._data = np.zeros((self._n_legs + self._n_err + self._n_cur, self._capacity))
        self._count = 0  # columns of the buffer in use
        self._last_ns: int | None = None
        # Open windows with their end, ns (None until the lift-off in 'stance' mode).
        self._open: list[tuple[OpenWindow, int | None]] = []
        self._seen: set[tuple[str, int]] = set()  # (leg, step_index) of contact touchdowns
        self._step_counts = dict.fromkeys(config.legs, 0)
        self._last_touchdown: dict[str, int] = {}  # ns, for 'gait' windows
        # A touchdown first seen after more than this silence is not dated: no window.
        self._max_gap_ns = int(round(MAX_GAP_PERIODS * NS_PER_S / config.sample_rate_hz))
        self._detector = (TouchdownDetector(self._n_legs, config.touchdown)
                          if config.touchdown_source == 'force' else None)
        # In-air baseline ('in_air'): per foot the median reading (N) of its last swing (NaN
        # before the first), and the (stamp ns, reading N) of the swing under way.
        self._baseline = config.force_baseline == 'in_air'
        self._air_level = np.full(self._n_legs, np.nan)
        self._air: list[list[tuple[int, float]]] = [[] for _ in range(self._n_legs)]
        self._swinging = np.zeros(self._n_legs, dtype=bool)
        self._max_air = int(MAX_SWING_S * config.sample_rate_hz) + 1
        # The fused group: each leg's k and b over the window (impedance_features).
        self._impedance = ImpedanceTracker(self._n_legs) if self.layout.impedance else None

    @property
    def open_windows(self) -> tuple[OpenWindow, ...]:
        """Return the windows opened and not yet closed."""
        return tuple(w for w, _ in self._open)

    @property
    def last_stamp_ns(self) -> int | None:
        """Return the stamp of the newest buffered sample, or None."""
        return self._last_ns

    def _open_window(self, leg: str, step_index: int, touchdown_ns: int) -> str:
        """Open a window at a touchdown; return '' or why none was ('gait_period_unknown')."""
        if self._baseline:
            self._end_swing(self.config.legs.index(leg), touchdown_ns)
            if np.isnan(self._air_level).any():
                return 'in_air_level_unknown'
        end: int | None = touchdown_ns + self._window_ns
        mode = self.config.window.mode
        previous = self._last_touchdown.get(leg)
        self._last_touchdown[leg] = touchdown_ns
        if mode == 'stance':
            end = None
        elif mode == 'gait':
            if previous is None or previous >= touchdown_ns:
                return 'gait_period_unknown'
            # A fraction of this leg's last touchdown-to-touchdown period.
            end = touchdown_ns + int(round(self.config.window.gait_fraction
                                           * (touchdown_ns - previous)))
            if end - touchdown_ns > self._window_ns:
                return 'window_too_long'
        self._open.append((OpenWindow(leg, int(step_index), int(touchdown_ns)), end))
        return ''

    def add_touchdown(self, leg: str, step_index: int, touchdown_ns: int) -> str:
        """Open the window of a touchdown reported by the contact detector.

        Returns:
            '' when a window was opened, else the reason it was not ('unknown_leg',
            'duplicate_touchdown', 'touchdown_too_old', 'gait_period_unknown',
            'window_too_long').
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
        return self._open_window(leg, int(step_index), int(touchdown_ns))

    def add_liftoff(self, leg: str, liftoff_ns: int) -> None:
        """End the open 'stance' windows of ``leg`` at a lift-off (ns) plus the margin."""
        if self._baseline and leg in self.config.legs:
            i = self.config.legs.index(leg)
            self._swinging[i] = True
            self._air[i] = []
        self._open = [(w, int(liftoff_ns) + self._margin_ns)
                      if w.leg == leg and end is None and liftoff_ns >= w.touchdown_ns
                      else (w, end) for w, end in self._open]

    def add_sample(self, stamp_ns: int, force_n: npt.ArrayLike, position_rad: npt.ArrayLike,
                   command_rad: npt.ArrayLike | None,
                   current_a: npt.ArrayLike | None) -> list[StepResult]:
        """Add one complete sample and return the windows it closed.

        Args:
            stamp_ns: message time of the sample, ns; must increase strictly.
            force_n: (legs,) foot force readings, in the driver's unit (times the layout's
                force scale: N).
            position_rad: (joints,) measured positions, rad, in ``joint_names`` order.
            command_rad: (joints,) commanded positions, rad (ignored without an error group).
            current_a: (joints,) motor currents, A (ignored without a current group).

        Raises:
            FrogTerrainError: a stamp not after the previous one, wrong lengths or non-finite
                values (the caller counts the drop).
        """
        stamp_ns = int(stamp_ns)
        if self._last_ns is not None and stamp_ns <= self._last_ns:
            raise FrogTerrainError(
                f'sample stamp {stamp_ns} ns is not after the previous one {self._last_ns} ns')
        nl, ne, nc = self._n_legs, self._n_err, self._n_cur
        row = np.empty(nl + ne + nc)
        try:
            row[:nl] = force_n
            row[:nl] *= self._scale
            if ne:
                # Position error = commanded - measured, in degrees (eq. 17).
                row[nl:nl + ne] = np.degrees(np.asarray(command_rad, dtype=np.float64)
                                             - np.asarray(position_rad, dtype=np.float64))
            if nc:
                row[nl + ne:] = current_a
        except (ValueError, TypeError) as error:
            raise FrogTerrainError(
                f'sample has the wrong number of values (expected {nl} forces and '
                f'{self._n_joints} joints): {error}') from None
        if not np.isfinite(row).all():
            raise FrogTerrainError('sample has non-finite values')
        after_gap = self._last_ns is not None and stamp_ns - self._last_ns > self._max_gap_ns
        if self._impedance is not None:
            q = np.asarray(position_rad, dtype=np.float64)
            self._impedance.add_sample(stamp_ns, row[:nl], q[0::2], q[1::2])
        results = self._close_windows(stamp_ns)
        self._append(stamp_ns, row)
        if self._detector is None:
            return results
        touchdowns = self._detector.update(stamp_ns, row[:nl])
        for i in self._detector.liftoffs:
            self.add_liftoff(self.config.legs[i], stamp_ns)
        if self._baseline:
            # A foot back on the ground without a touchdown (too short a swing) ends its swing.
            landed = self._swinging & ~np.array(self._detector.in_air)
            for i in np.flatnonzero(landed):
                if i not in touchdowns:
                    self._swinging[i] = False
                    self._air[i] = []
        for i in touchdowns:
            leg = self.config.legs[i]
            self._step_counts[leg] += 1
            if after_gap:
                # The foot landed while no sample came: the window would start late.
                self._last_touchdown.pop(leg, None)
                results.append(StepResult(leg, self._step_counts[leg], stamp_ns, stamp_ns,
                                          stamp_ns, stamp_ns, 0, None,
                                          'touchdown_in_input_gap'))
                continue
            reason = self._open_window(leg, self._step_counts[leg], stamp_ns)
            if reason:
                results.append(StepResult(leg, self._step_counts[leg], stamp_ns, stamp_ns,
                                          stamp_ns, stamp_ns, 0, None, reason))
        return results

    def _end_swing(self, i: int, touchdown_ns: int) -> None:
        """End foot ``i``'s swing at its touchdown (ns): its in-air level is the median.

        Only readings before the touchdown count (one reported late adds no contact sample).
        """
        readings = [f for t, f in self._air[i] if t < touchdown_ns]
        if self._swinging[i] and readings:
            self._air_level[i] = float(np.median(readings))
        self._swinging[i] = False
        self._air[i] = []

    def _append(self, stamp_ns: int, row: FloatArray) -> None:
        """Append a sample (forces N, errors deg, currents A), first making room if full."""
        if self._count == self._capacity:
            self._drop_oldest(stamp_ns)
        nl = self._n_legs
        self._stamps[self._count] = stamp_ns
        force = row[:nl]
        if self._baseline:
            for i in np.flatnonzero(self._swinging):
                air = self._air[i]
                air.append((stamp_ns, float(force[i])))
                if len(air) > self._max_air:
                    del air[:len(air) - self._max_air]
            # Relative to the in-air level (0 before the first swing: no window uses it).
            force = force - np.nan_to_num(self._air_level)
        self._data[:nl, self._count] = self.config.features.force_signal(force, self.layout)
        self._data[nl:, self._count] = row[nl:]
        self._count += 1
        self._last_ns = stamp_ns

    def _drop_oldest(self, stamp_ns: int) -> None:
        """Drop the columns older than the longest window + 1 s and every open window's."""
        keep_from = stamp_ns - self._window_ns - self._margin_ns - NS_PER_S
        keep_from = min([keep_from] + [w.touchdown_ns for w, _ in self._open])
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
        for window, end in self._open:
            if end is None:
                if stamp_ns <= window.touchdown_ns + self._window_ns:
                    still_open.append((window, end))
                    continue
                # 'stance' mode: no lift-off within the longest window.
                results.append(self._dropped(window, stamp_ns, 'window_too_long'))
            elif stamp_ns <= end:
                still_open.append((window, end))
            elif end - window.touchdown_ns > self._window_ns + self._margin_ns:
                results.append(self._dropped(window, stamp_ns, 'window_too_long'))
            else:
                results.append(self._features(window, end, stamp_ns))
        self._open = still_open
        return results

    @staticmethod
    def _dropped(window: OpenWindow, closed_ns: int, reason: str) -> StepResult:
        """Return the result of a window dropped before its samples were read."""
        td = window.touchdown_ns
        return StepResult(window.leg, window.step_index, td, td, td, closed_ns, 0, None, reason)

    def _features(self, window: OpenWindow, end: int, closed_ns: int) -> StepResult:
        """Return the result of the samples in ``[touchdown, end]`` (ns)."""
        leg, index, td = window
        stamps = self._stamps[:self._count]
        lo = int(np.searchsorted(stamps, td, side='left'))
        hi = int(np.searchsorted(stamps, end, side='right'))
        n = hi - lo
        expected = (end - td) / NS_PER_S * self.config.sample_rate_hz + 1.0
        if n == 0 or n < self.config.min_sample_fraction * expected:
            return StepResult(leg, index, td, int(stamps[lo]) if n else td,
                              int(stamps[hi - 1]) if n else td, closed_ns, n, None,
                              'window_incomplete')
        values = channel_features(self._data[:, lo:hi], self._n_legs, self._n_joints,
                                  self.config.features, errors=self._errors,
                                  currents=self._currents,
                                  force_threshold=self._force_threshold)
        if self._impedance is not None:
            values = np.concatenate([values, self._impedance.window_features(
                int(stamps[lo]), int(stamps[hi - 1]))])
        return StepResult(leg, index, td, int(stamps[lo]), int(stamps[hi - 1]), closed_ns, n,
                          values)


LAYOUT_PARAMETERS: dict[str, object] = {
    'description': '', 'legs': list(FROG_LEGS), 'joints': list(FROG_JOINTS),
    'joint_names': [], 'joints_per_leg': [], 'force_scale': [1.0],
    'force_units': 'fsr_volts', 'use_commands': True, 'use_efforts': True,
    'use_impedance': False}
"""The layout's node parameters and their defaults (FROG-I's), shared by the feature extractor,
the substrate classifier and ``classify collect --params-file``."""

EXTRACTOR_PARAMETERS: dict[str, object] = {
    **LAYOUT_PARAMETERS, 'window_mode': 'fixed', 'window_s': 2.2, 'window_margin_s': 0.05,
    'window_gait_fraction': 0.5, 'sample_rate_hz': 500.0, 'min_sample_fraction': 0.9,
    'touchdown_source': 'force', 'force_baseline': 'none',
    'touchdown_on_n': 40.0, 'touchdown_off_n': 15.0,
    'touchdown_min_air_s': 0.25, 'force_threshold_v': 3.0, 'force_threshold_n': 180.0,
    'error_threshold_deg': 1.0, 'fsr_supply_v': 5.0, 'fsr_half_force_n': 120.0}
"""Every parameter of the feature extractor's core and its default (FROG-I's)."""


def layout_from_parameters(values: Mapping[str, Any]) -> FeatureLayout:
    """Return the layout of node parameter values (missing ones: :data:`LAYOUT_PARAMETERS`).

    ``joint_names`` (full ``JointState`` names, leg-major) with ``joints_per_leg`` (counts per
    leg; empty = the same count for every leg) replace ``<leg>_<joint>`` from ``joints``.

    Raises:
        FrogTerrainError: naming the parameter that is wrong.
    """
    v = {**LAYOUT_PARAMETERS, **{k: x for k, x in values.items() if x is not None}}
    legs = tuple(str(x) for x in v['legs'])
    names = [str(x) for x in v['joint_names']]
    counts = [int(x) for x in v['joints_per_leg']]
    if not legs:
        raise FrogTerrainError('parameter legs: at least one leg name is needed')
    if names:
        if not counts:
            if len(names) % len(legs):
                raise FrogTerrainError(
                    f'parameter joint_names: {len(names)} names do not split evenly over '
                    f'{len(legs)} legs; give joints_per_leg')
            counts = [len(names) // len(legs)] * len(legs)
        if len(counts) != len(legs) or sum(counts) != len(names) or min(counts) < 0:
            raise FrogTerrainError(
                f'parameter joints_per_leg: {counts} must give one count >= 0 per leg '
                f'({len(legs)}) summing to the {len(names)} joint_names')
        bounds = np.cumsum([0, *counts])
        joints = tuple(tuple(names[bounds[i]:bounds[i + 1]]) for i in range(len(legs)))
    else:
        if counts:
            raise FrogTerrainError('parameter joints_per_leg needs joint_names')
        joints = tuple(tuple(f'{leg}_{j}' for j in v['joints']) for leg in legs)
    try:
        return FeatureLayout(legs=legs, joints=joints,
                             force_scale=tuple(float(x) for x in v['force_scale']),
                             force_units=str(v['force_units']),
                             commands=bool(v['use_commands']), currents=bool(v['use_efforts']),
                             description=str(v['description']),
                             impedance=bool(v['use_impedance']))
    except FrogTerrainError as error:
        raise FrogTerrainError(f'invalid layout parameters: {error}') from None


MAX_SAMPLE_RATE_HZ = 10_000.0
"""Highest nominal sample rate, Hz (5 times the 2 kHz sensors; the window buffers grow with
it)."""


def _in(low: float, high: float, closed_low: bool = True) -> tuple[Any, str]:
    """Return a check of a finite number in [low, high] (or (low, high]) and its text."""
    def check(x: Any) -> bool:
        return (isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                and (low <= x if closed_low else low < x) and x <= high)
    return check, f'a finite number in {"[" if closed_low else "("}{low:g}, {high:g}]'


PARAMETER_CHECKS: dict[str, tuple[Any, str]] = {
    'window_mode': (lambda x: x in WINDOW_MODES, f'one of {", ".join(WINDOW_MODES)}'),
    'window_s': _in(0.0, 60.0, False),
    'window_margin_s': _in(0.0, 10.0),
    'window_gait_fraction': _in(0.0, 1.0, False),
    'sample_rate_hz': _in(0.0, MAX_SAMPLE_RATE_HZ, False),
    'min_sample_fraction': _in(0.0, 1.0),
    'touchdown_on_n': _in(0.0, 1e9, False),
    'touchdown_off_n': _in(0.0, 1e9),
    'touchdown_min_air_s': _in(0.0, MAX_SWING_S),
    'force_threshold_v': _in(0.0, 1e6, False),
    'force_threshold_n': _in(-1e9, 1e9),
    'error_threshold_deg': _in(0.0, 360.0, False),
    'fsr_supply_v': _in(0.0, 1e6, False),
    'fsr_half_force_n': _in(0.0, 1e9, False),
}
"""Per extractor parameter (not the layout's): a check of one value and the accepted values
(``touchdown_source`` and ``force_baseline``: ExtractorConfig's refusals name them already)."""


def check_parameter(name: str, value: Any) -> None:
    """Refuse a feature extractor parameter value that its check refuses.

    Raises:
        FrogTerrainError: one line, 'parameter <name>: expected <accepted values>, got <value>'.
    """
    check, accepted = PARAMETER_CHECKS[name]
    if not check(value):
        raise FrogTerrainError(f'parameter {name}: expected {accepted}, got {value!r}')


def config_from_parameters(values: Mapping[str, Any]) -> ExtractorConfig:
    """Return the extractor settings of node parameter values (see :data:`EXTRACTOR_PARAMETERS`).

    Raises:
        FrogTerrainError: an unknown parameter, or a value out of range (naming it).
    """
    unknown = sorted(set(values) - set(EXTRACTOR_PARAMETERS))
    if unknown:
        raise FrogTerrainError(f'unknown feature extractor parameter(s) {unknown}; known: '
                               f'{", ".join(sorted(EXTRACTOR_PARAMETERS))}')
    p = {**EXTRACTOR_PARAMETERS, **{k: x for k, x in values.items() if x is not None}}
    layout = layout_from_parameters(p)
    for name in PARAMETER_CHECKS:
        check_parameter(name, p[name])
    if not p['touchdown_off_n'] < p['touchdown_on_n']:
        raise FrogTerrainError(f'parameter touchdown_off_n: expected below touchdown_on_n '
                               f'({p["touchdown_on_n"]!r}), got {p["touchdown_off_n"]!r}')
    if not p['force_threshold_v'] < p['fsr_supply_v']:
        raise FrogTerrainError(f'parameter force_threshold_v: expected below fsr_supply_v '
                               f'({p["fsr_supply_v"]!r} V), got {p["force_threshold_v"]!r}')
    try:
        fsr = FsrCalibration(float(p['fsr_supply_v']), float(p['fsr_half_force_n']))
        return ExtractorConfig(
            window_s=float(p['window_s']), sample_rate_hz=float(p['sample_rate_hz']),
            min_sample_fraction=float(p['min_sample_fraction']),
            touchdown_source=str(p['touchdown_source']),
            force_baseline=str(p['force_baseline']),
            features=FeatureConfig(float(p['force_threshold_v']),
                                   float(p['error_threshold_deg']), fsr,
                                   float(p['force_threshold_n'])),
            touchdown=TouchdownConfig(float(p['touchdown_on_n']), float(p['touchdown_off_n']),
                                      float(p['touchdown_min_air_s'])),
            layout=layout,
            window=WindowConfig(str(p['window_mode']), float(p['window_margin_s']),
                                float(p['window_gait_fraction'])))
    except (TypeError, ValueError) as error:  # FrogTerrainError is a ValueError
        raise FrogTerrainError(f'invalid feature extractor parameters: {error}') from None


__all__ = ['CURRENT_STATS', 'ERROR_STATS', 'EXTRACTOR_PARAMETERS', 'ExtractorConfig',
           'FORCE_BASELINES', 'FORCE_STATS', 'MAX_SAMPLE_RATE_HZ', 'PARAMETER_CHECKS',
           'check_parameter',
           'FORCE_UNITS', 'FROG_LAYOUT', 'FeatureConfig', 'FeatureLayout',
           'GROUP_STATS', 'LAYOUT_PARAMETERS', 'OpenWindow', 'StepResult', 'StepWindowExtractor',
           'TOUCHDOWN_SOURCES', 'TouchdownConfig', 'TouchdownDetector', 'WINDOW_MODES',
           'WindowConfig', 'channel_features', 'config_from_parameters', 'feature_names',
           'layout_differences', 'layout_from_names', 'layout_from_parameters', 'step_features']
