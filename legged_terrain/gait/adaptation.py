"""Gait adaptation to the ground: leg stiffness (HADE paper) and foot trajectory (FROG-I paper).

Pure core of the ``gait_adapter`` node: plain Python and numpy, no ROS, no message types. Every
computation runs on message time (float seconds from header stamps); nothing reads a clock.

Two parts, each with its own fallback:

- **Leg stiffness** (seed 000, HADE paper, eq. 19 and Section 3.2): the identification gives the
  *combined* robot-ground stiffness ``k_c`` of leg and ground in series. The ground alone follows
  from ``1/k_ground = 1/k_c - 1/k_leg_in_force`` (``inf`` when ``k_c >= k_leg_in_force``: the
  ground is effectively rigid, eq. 19's limit). The set-point that keeps the total at the target
  is ``k_leg = 1 / (1/K_target - 1/k_ground)``, clamped to what the leg can do; when
  ``K_target >= k_ground`` no leg stiffness reaches the target and the leg goes to its maximum.
- **Gait profile** (seed 001, FROG-I paper, Section 3, eqs. 21-24, Section 4.3 and Fig. 7): a
  softness index ``s`` in [0, 1] (0 = ESBR, firm and grippy; 1 = PS4, soft, damped, slippery)
  from the class scores of the terrain estimate weighted by the per-class softness of Tab. 1
  (compliance and static friction), optionally blended with the identified ground stiffness;
  the touchdown angle, initial hip and knee angles, lift and drop rates and lift height are
  interpolated linearly between the ESBR and PS4 anchors.

Between steps the profile is rate limited (``max_softness_step`` per accepted terrain estimate),
the leg stiffness too (``max_stiffness_step_ratio`` per final impedance estimate of that leg); the
substrate label changes only after ``hysteresis_count`` consecutive agreeing estimates. Missing,
stale, invalid, contradictory, unknown or low-confidence input sends the affected part to its safe
default at once (no rate limit into caution) with the reason; leaving it is rate limited.

"Now" in message time is the newest stamp seen on any input (terrain estimates, impedance
estimates, and whatever the node feeds to :meth:`GaitAdaptation.observe_time`). A stream whose
stamps jump back by more than ``clock_jump_back_s`` while also lying that far behind "now" is a
restarted source (a bag replayed again, a simulator restarted): the state is reset.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
import enum
import math

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.substrates import SUBSTRATES, Substrate

LABEL_UNKNOWN = 'unknown'


class TerrainStatus(enum.IntEnum):
    """Status of a terrain estimate (the values of TerrainEstimate.STATUS_*)."""

    OK = 0
    UNKNOWN = 1
    LOW_CONFIDENCE = 2
    STALE = 3


class ImpedanceStatus(enum.IntEnum):
    """Status of an impedance estimate (the values of ImpedanceEstimate.STATUS_*)."""

    IDENTIFYING = 0
    FINAL = 1
    REJECTED = 2
    TRUNCATED = 3
    UNRELIABLE = 4


class GaitMode(enum.IntEnum):
    """Mode of the gait parameters (the values of GaitParameters.MODE_*)."""

    ADAPTED = 0
    SAFE_DEFAULT = 1


@dataclass(frozen=True)
class GaitProfile:
    """Foot trajectory set-points of one gait (FROG-I paper, Section 4.3 and Fig. 7).

    Angles in radians: hip between the vertical and the thigh, knee between thigh and shank,
    touchdown between the shank and the vertical. Rates are vertical foot speeds, m/s; the lift
    height is the vertical lift distance of the foot, m.
    """

    touchdown_angle_rad: float
    hip_initial_angle_rad: float
    knee_initial_angle_rad: float
    lift_rate_m_per_s: float
    drop_rate_m_per_s: float
    lift_height_m: float

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not math.isfinite(value):
                raise FrogTerrainError(f'gait profile {name} must be finite, got {value}')
        for name in ('lift_rate_m_per_s', 'drop_rate_m_per_s', 'lift_height_m'):
            if getattr(self, name) <= 0.0:
                raise FrogTerrainError(
                    f'gait profile {name} must be > 0, got {getattr(self, name)}')


# Anchors of the FROG-I paper, Section 4.3 and Fig. 7(b): initial hip 15 deg (ESBR) -> 8 deg
# (PS4), initial knee 28 deg -> 14 deg. The touchdown angle (shank to vertical) is taken as
# knee - hip, 13 deg -> 6 deg, which is "smaller on PS4" as Section 3 asks (eqs. 21-24). The paper
# gives no numbers for the rates and the lift height, only "faster lift and drop, larger vertical
# distances" on PS4 (Fig. 7a): the values below are this project's documented defaults.
ESBR_PROFILE = GaitProfile(
    touchdown_angle_rad=math.radians(13.0),
    hip_initial_angle_rad=math.radians(15.0),
    knee_initial_angle_rad=math.radians(28.0),
    lift_rate_m_per_s=0.10,
    drop_rate_m_per_s=0.08,
    lift_height_m=0.05,
)
PS4_PROFILE = GaitProfile(
    touchdown_angle_rad=math.radians(6.0),
    hip_initial_angle_rad=math.radians(8.0),
    knee_initial_angle_rad=math.radians(14.0),
    lift_rate_m_per_s=0.16,
    drop_rate_m_per_s=0.14,
    lift_height_m=0.08,
)


# Tuned on the costs the FROG-I simulator measures (benchmarks/frog_gait_benchmark.py --robots 4
# --cycles 3: slip per step, sinkage, peak current, forward speed; docs/gait_adaptation.md).
# Along the line between the paper's anchors, the soft end (the PS4 gait) cost least on ESBR,
# PS1, PS2 and PS4 and within noise of the best on PS3: in the simulator the foot placed more
# vertically, lifted higher and faster slips less on every substrate, so the tuned FROG-I profile
# is that gait on every substrate. The paper's anchors stay the default of GaitConfig (its
# Sec. 4.3 values); ``frog_tuned_config()`` gives the tuned one.
FROG_TUNED_FIRM_PROFILE = PS4_PROFILE
FROG_TUNED_SOFT_PROFILE = PS4_PROFILE


def interpolate_profile(firm: GaitProfile, soft: GaitProfile, softness: float) -> GaitProfile:
    """Return the profile at ``softness`` in [0, 1], linear between ``firm`` (0) and ``soft`` (1).

    ``softness`` outside [0, 1] is clamped, so the result never leaves the anchors' range.
    """
    if not math.isfinite(softness):
        raise FrogTerrainError(f'softness must be finite, got {softness}')
    s = min(1.0, max(0.0, softness))
    values = {name: (1.0 - s) * getattr(firm, name) + s * getattr(soft, name)
              for name in firm.__dict__}
    return GaitProfile(**values)


def substrate_softness(substrate: Substrate, firm: Substrate, soft: Substrate,
                       compliance_weight: float = 0.5) -> float:
    """Return the softness of a Tab. 1 substrate between ``firm`` (0) and ``soft`` (1).

    The index is ``w * s_c + (1 - w) * s_mu`` with ``s_c`` the position of the compliance on a
    log scale (Tab. 1 compliances span a factor 15) and ``s_mu`` the position of the static
    friction coefficient mu_s (eq. 24) on a linear scale, both clamped to [0, 1];
    ``w = compliance_weight``. With the defaults ESBR -> 0, PS1 -> 0.39, PS2 -> 0.45,
    PS3 -> 0.58, PS4 -> 1.
    """
    if not 0.0 <= compliance_weight <= 1.0:
        raise FrogTerrainError(f'compliance_weight must be in [0, 1], got {compliance_weight}')
    span_c = math.log(soft.compliance_m_per_n / firm.compliance_m_per_n)
    span_mu = firm.mu_static - soft.mu_static
    if span_c <= 0.0 or span_mu <= 0.0:
        raise FrogTerrainError(
            f'{soft.name!r} must be more compliant and more slippery than {firm.name!r}')
    s_c = math.log(substrate.compliance_m_per_n / firm.compliance_m_per_n) / span_c
    s_mu = (firm.mu_static - substrate.mu_static) / span_mu
    s_c, s_mu = (min(1.0, max(0.0, v)) for v in (s_c, s_mu))
    return compliance_weight * s_c + (1.0 - compliance_weight) * s_mu


def default_class_softness(compliance_weight: float = 0.5) -> dict[str, float]:
    """Return the softness of every Tab. 1 substrate, ESBR = 0 .. PS4 = 1, by label."""
    firm, soft = SUBSTRATES['ESBR'], SUBSTRATES['PS4']
    return {name: substrate_softness(sub, firm, soft, compliance_weight)
            for name, sub in SUBSTRATES.items()}


def _floats(values: Sequence[float]) -> list[float] | None:
    """Return ``values`` (a flat sequence of numbers) as floats, None when it is not one."""
    try:
        return [float(v) for v in values]
    except TypeError:  # not iterable, or items that are arrays themselves
        return None


def softness_from_scores(class_names: tuple[str, ...], class_scores: Sequence[float],
                         class_softness: dict[str, float]) -> tuple[float, float]:
    """Return the score-weighted softness and the share of the scores that has a softness.

    ``class_scores`` (one per name, >= 0) are the classifier's vote shares of ``class_names``;
    classes missing from ``class_softness`` are left out and the rest renormalised. Returns
    ``(nan, 0.0)`` when no scored class has a softness.
    """
    # Plain floats: a handful of classes, where every numpy call costs more than the sum.
    scores = _floats(class_scores)
    if scores is None or len(scores) != len(class_names):
        raise FrogTerrainError(f'{0 if scores is None else len(scores)} class scores for '
                               f'{len(class_names)} names')
    total = sum(scores)
    mapped = [(score, class_softness[name])
              for name, score in zip(class_names, scores, strict=True) if name in class_softness]
    mapped_total = sum(score for score, _ in mapped)
    if mapped_total <= 0.0 or total <= 0.0:
        return math.nan, 0.0
    softness = sum(score * value for score, value in mapped) / mapped_total
    return softness, mapped_total / total


def _median(values: Sequence[float]) -> float:
    """Return the median of a few values, as numpy's (NaN when any is NaN)."""
    if any(math.isnan(v) for v in values):
        return math.nan
    ordered = sorted(values)
    middle = len(ordered) // 2
    if len(ordered) % 2:
        return float(ordered[middle])
    return (ordered[middle - 1] + ordered[middle]) / 2.0


def softness_from_ground_stiffness(ground_n_per_m: float, firm_n_per_m: float,
                                   soft_n_per_m: float) -> float:
    """Return the position of a ground stiffness on a log scale, ``firm`` -> 0, ``soft`` -> 1.

    ``inf`` (rigid ground) gives 0; the result is clamped to [0, 1]. The defaults of
    :class:`GaitConfig` take ``firm`` and ``soft`` from Tab. 1 (k = 1/c, eq. 5 of the FROG-I
    paper: ESBR 90,009 N/m, PS4 5,999 N/m).
    """
    if not (firm_n_per_m > soft_n_per_m > 0.0):
        raise FrogTerrainError(
            f'need firm > soft > 0 N/m, got firm={firm_n_per_m}, soft={soft_n_per_m}')
    if not ground_n_per_m > 0.0:
        raise FrogTerrainError(f'ground stiffness must be > 0 N/m, got {ground_n_per_m}')
    if math.isinf(ground_n_per_m):
        return 0.0
    s = math.log(firm_n_per_m / ground_n_per_m) / math.log(firm_n_per_m / soft_n_per_m)
    return min(1.0, max(0.0, s))


def ground_stiffness_from_combined(combined_n_per_m: float, leg_n_per_m: float) -> float:
    """Return the ground stiffness under a leg from the identified combined stiffness, N/m.

    The HADE identification estimates leg and ground in series (seed 000, eq. 19):
    ``1/k_c = 1/k_leg + 1/k_ground``, so ``1/k_ground = 1/k_c - 1/k_leg``. When
    ``k_c >= k_leg`` the ground is effectively rigid (the limit of eq. 19) and ``inf`` is
    returned.
    """
    if not (math.isfinite(combined_n_per_m) and combined_n_per_m > 0.0):
        raise FrogTerrainError(f'combined stiffness must be finite and > 0 N/m, '
                               f'got {combined_n_per_m}')
    if not (math.isfinite(leg_n_per_m) and leg_n_per_m > 0.0):
        raise FrogTerrainError(f'leg stiffness must be finite and > 0 N/m, got {leg_n_per_m}')
    if combined_n_per_m >= leg_n_per_m:
        return math.inf
    return 1.0 / (1.0 / combined_n_per_m - 1.0 / leg_n_per_m)


def leg_stiffness_for_target(target_n_per_m: float, ground_n_per_m: float, minimum_n_per_m: float,
                             maximum_n_per_m: float) -> tuple[float, bool]:
    """Return the leg set-point that holds the total at the target, N/m, and its reachability.

    ``k_leg = 1 / (1/K_target - 1/k_ground)`` (seed 000, eq. 19 solved for the leg; ``inf``
    ground gives ``K_target``). When ``K_target >= k_ground`` no leg stiffness reaches the target:
    the result is ``maximum`` (the stiffest leg, closest to the target) and not reachable; a
    result outside [minimum, maximum] is clamped and not reachable either.
    """
    if not (0.0 < minimum_n_per_m <= maximum_n_per_m):
        raise FrogTerrainError(f'need 0 < minimum <= maximum leg stiffness, '
                               f'got {minimum_n_per_m}, {maximum_n_per_m}')
    if not (math.isfinite(target_n_per_m) and target_n_per_m > 0.0):
        raise FrogTerrainError(
            f'target stiffness must be finite and > 0 N/m, got {target_n_per_m}')
    if not ground_n_per_m > 0.0:
        raise FrogTerrainError(f'ground stiffness must be > 0 N/m, got {ground_n_per_m}')
    if target_n_per_m >= ground_n_per_m:
        return maximum_n_per_m, False
    leg = 1.0 / (1.0 / target_n_per_m - 1.0 / ground_n_per_m)
    clamped = min(maximum_n_per_m, max(minimum_n_per_m, leg))
    return clamped, clamped == leg


def rate_limit(current: float, target: float, max_step: float) -> float:
    """Return ``target`` moved from ``current`` by at most ``max_step`` (>= 0)."""
    return current + min(max_step, max(-max_step, target - current))


@dataclass(frozen=True)
class GaitConfig:
    """Parameters of the gait adaptation (all validated; the node exposes each as a parameter).

    Attributes:
        legs: leg names, in the order of the published per-leg arrays.
        firm_profile, soft_profile: the ESBR (s = 0) and PS4 (s = 1) anchors.
        safe_softness: softness of the safe default profile (1 = the PS4 end, the cautious one).
        class_softness: softness per substrate label, default from Tab. 1.
        min_mapped_share: least share of the class scores that must fall on classes with a
            softness for the scores to be used.
        ground_stiffness_weight: weight in [0, 1] of the softness from the identified ground
            stiffness (median over the legs) blended into the score-based softness.
        firm_ground_n_per_m, soft_ground_n_per_m: ground stiffnesses taken as s = 0 and s = 1.
        min_confidence: least classifier confidence for an estimate to be used.
        score_tolerance: tolerance of the consistency checks on scores and confidence.
        hysteresis_count: consecutive agreeing estimates needed to change the substrate label.
        softness_deadband: least change of the target softness that is followed.
        max_softness_step: largest change of the softness index per accepted terrain estimate.
        terrain_stale_after_s: age (message time) after which a terrain estimate is stale, s.
        impedance_stale_after_s: age after which a leg's ground stiffness is stale, s.
        clock_jump_back_s: backward jump of a stream's stamps that resets the state, s.
        target_total_stiffness_n_per_m: total leg-ground stiffness to hold, N/m.
        leg_stiffness_min_n_per_m, leg_stiffness_max_n_per_m: what the legs can do, N/m.
        identified_leg_stiffness_n_per_m: leg stiffness in force during identification, N/m,
            used when ``use_setpoint_history`` is false (a passive leg, e.g. HADE's ankle spring
            K_s = 3,113 N/m).
        use_setpoint_history: take as leg stiffness in force the last set-point published before
            the contact's touchdown (a controller that applies them at the next touchdown).
        max_stiffness_step_ratio: largest relative change r of a leg set-point per final
            estimate of that leg: the new set-point stays within [k / (1 + r), k * (1 + r)].
        max_relative_stiffness_std: a final estimate whose std/k exceeds this is not used.
        require_converged: use only final estimates that converged.
    """

    legs: tuple[str, ...] = ('rf', 'lf', 'rh', 'lh')
    firm_profile: GaitProfile = ESBR_PROFILE
    soft_profile: GaitProfile = PS4_PROFILE
    safe_softness: float = 1.0
    class_softness: dict[str, float] = field(default_factory=default_class_softness)
    min_mapped_share: float = 0.5
    ground_stiffness_weight: float = 0.0
    firm_ground_n_per_m: float = 1.0 / SUBSTRATES['ESBR'].compliance_m_per_n
    soft_ground_n_per_m: float = 1.0 / SUBSTRATES['PS4'].compliance_m_per_n
    min_confidence: float = 0.5
    score_tolerance: float = 0.02
    hysteresis_count: int = 2
    softness_deadband: float = 0.02
    max_softness_step: float = 0.25
    terrain_stale_after_s: float = 10.0
    impedance_stale_after_s: float = 20.0
    clock_jump_back_s: float = 1.0
    target_total_stiffness_n_per_m: float = 1500.0
    leg_stiffness_min_n_per_m: float = 300.0
    leg_stiffness_max_n_per_m: float = 10000.0
    identified_leg_stiffness_n_per_m: float = 3113.0
    use_setpoint_history: bool = False
    max_stiffness_step_ratio: float = 0.2
    max_relative_stiffness_std: float = 0.5
    require_converged: bool = True

    def __post_init__(self) -> None:
        if not self.legs or len(set(self.legs)) != len(self.legs) or not all(self.legs):
            raise FrogTerrainError(f'legs must be non-empty, unique names, got {list(self.legs)}')
        unit = ('safe_softness', 'min_mapped_share', 'ground_stiffness_weight', 'min_confidence',
                'softness_deadband')
        for name in unit:
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise FrogTerrainError(f'{name} must be in [0, 1], got {value}')
        positive = ('max_softness_step', 'terrain_stale_after_s', 'impedance_stale_after_s',
                    'clock_jump_back_s', 'target_total_stiffness_n_per_m',
                    'leg_stiffness_min_n_per_m', 'identified_leg_stiffness_n_per_m',
                    'max_relative_stiffness_std', 'score_tolerance', 'max_stiffness_step_ratio')
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise FrogTerrainError(f'{name} must be finite and > 0, got {value}')
        if self.leg_stiffness_max_n_per_m < self.leg_stiffness_min_n_per_m:
            raise FrogTerrainError(
                f'leg_stiffness_max_n_per_m ({self.leg_stiffness_max_n_per_m}) must be >= '
                f'leg_stiffness_min_n_per_m ({self.leg_stiffness_min_n_per_m})')
        if not self.firm_ground_n_per_m > self.soft_ground_n_per_m > 0.0:
            raise FrogTerrainError(
                f'need firm_ground_n_per_m > soft_ground_n_per_m > 0, got '
                f'{self.firm_ground_n_per_m}, {self.soft_ground_n_per_m}')
        if self.hysteresis_count < 1:
            raise FrogTerrainError(f'hysteresis_count must be >= 1, got {self.hysteresis_count}')
        for name, value in self.class_softness.items():
            if not (name and name != LABEL_UNKNOWN and 0.0 <= value <= 1.0):
                raise FrogTerrainError(
                    f'class softness {name!r}: {value} must be a named class in [0, 1]')

    @property
    def default_leg_stiffness_n_per_m(self) -> float:
        """Return the safe leg set-point: the one for rigid ground, the target clamped, N/m.

        In series with any ground the total stays at or under the target, so the default never
        makes the robot stiffer than designed (seed 000, eq. 19).
        """
        return min(self.leg_stiffness_max_n_per_m,
                   max(self.leg_stiffness_min_n_per_m, self.target_total_stiffness_n_per_m))


def frog_tuned_config(**overrides: object) -> GaitConfig:
    """Return the gait configuration with the FROG-I profile tuned on the simulator's costs."""
    return GaitConfig(firm_profile=FROG_TUNED_FIRM_PROFILE, soft_profile=FROG_TUNED_SOFT_PROFILE,
                      **overrides)


@dataclass(frozen=True)
class TerrainObservation:
    """What the adapter reads from a terrain estimate (TerrainEstimate, terrain/estimate).

    ``class_scores`` has one score per class name; stiffness and damping are NaN when unknown.
    """

    stamp_s: float
    label: str
    status: int
    confidence: float
    class_names: tuple[str, ...]
    class_scores: Sequence[float]
    stiffness_n_per_m: float = math.nan
    leg: str = ''
    step_index: int = 0


@dataclass(frozen=True)
class ImpedanceObservation:
    """What the adapter reads from an impedance estimate (ImpedanceEstimate, <leg>/impedance).

    ``stiffness_n_per_m`` is the combined robot-ground stiffness, NaN when unknown.
    """

    stamp_s: float
    leg: str
    status: int
    stiffness_n_per_m: float
    stiffness_std_n_per_m: float = math.nan
    converged: bool = True
    touchdown_stamp_s: float = math.nan
    step_index: int = 0
    reason: str = ''


@dataclass(frozen=True)
class GaitOutput:
    """The gait set-points and why (the content of GaitParameters).

    ``leg_stiffness_n_per_m`` and ``ground_stiffness_n_per_m`` have shape (len(legs),), the
    latter NaN where unknown and ``inf`` for effectively rigid ground. ``reason`` is '' when
    everything is adapted; ``notes`` lists every fallback and limit, for diagnostics.
    """

    stamp_s: float
    mode: GaitMode
    reason: str
    substrate: str
    softness_index: float
    profile: GaitProfile
    target_total_stiffness_n_per_m: float
    legs: tuple[str, ...]
    leg_stiffness_n_per_m: npt.NDArray[np.float64]
    ground_stiffness_n_per_m: npt.NDArray[np.float64]
    notes: tuple[str, ...] = ()

    def same_setpoints(self, other: 'GaitOutput | None') -> bool:
        """Return whether ``other`` carries the same content (the stamp aside)."""
        if other is None:
            return False
        return (self.mode == other.mode and self.reason == other.reason
                and self.substrate == other.substrate
                and self.softness_index == other.softness_index and self.profile == other.profile
                and self.target_total_stiffness_n_per_m == other.target_total_stiffness_n_per_m
                and self.legs == other.legs
                and _same_values(self.leg_stiffness_n_per_m, other.leg_stiffness_n_per_m)
                and _same_values(self.ground_stiffness_n_per_m, other.ground_stiffness_n_per_m))


def _same_values(a: Sequence[float], b: Sequence[float]) -> bool:
    """Return whether two short vectors are equal, NaN equal to NaN."""
    # As plain floats: iterating an array makes a numpy scalar of each value.
    a = a.tolist() if isinstance(a, np.ndarray) and a.ndim == 1 else a
    b = b.tolist() if isinstance(b, np.ndarray) and b.ndim == 1 else b
    return len(a) == len(b) and all(x == y or (x != x and y != y)
                                    for x, y in zip(a, b, strict=True))


def check_terrain(obs: TerrainObservation, config: GaitConfig) -> tuple[str, str]:
    """Return ``(kind, why)`` a terrain estimate cannot be used, ``('', '')`` when it can.

    Kinds: ``'unknown'`` (status unknown, or OK with label 'unknown'), ``'stale'`` (the
    classifier says so), ``'low_confidence'`` (its status, or confidence under
    ``min_confidence``), ``'invalid'`` (NaN or out-of-range confidence, scores that do not match
    the names, are NaN or negative or do not sum to 1, a non-positive stiffness, no label),
    ``'contradictory'`` (a label not among the classes, or not the best score) and
    ``'unmapped'`` (no softness known for the label or the scores).
    """
    kind, why, _ = _check_terrain(obs, config)
    return kind, why


def _check_terrain(obs: TerrainObservation,
                   config: GaitConfig) -> tuple[str, str, tuple[float, float] | None]:
    """Return what :func:`check_terrain` returns and the ``softness_from_scores`` it computed.

    The last is None unless the estimate can be used and has class names.
    """
    tol = config.score_tolerance
    if obs.status == TerrainStatus.UNKNOWN or (obs.status == TerrainStatus.OK
                                               and obs.label == LABEL_UNKNOWN):
        return 'unknown', 'classifier says unknown', None
    if obs.status == TerrainStatus.STALE:
        return 'stale', 'classifier reports its estimate stale', None
    if not math.isfinite(obs.confidence) or not 0.0 <= obs.confidence <= 1.0:
        return 'invalid', f'terrain confidence {obs.confidence} not in [0, 1]', None
    if obs.status == TerrainStatus.LOW_CONFIDENCE:
        return 'low_confidence', f'classifier reports low confidence ({obs.confidence:.2f})', None
    if obs.status != TerrainStatus.OK:
        return 'invalid', f'terrain status {obs.status} not known', None
    if not obs.label:
        return 'invalid', 'terrain estimate without label', None
    if not (math.isnan(obs.stiffness_n_per_m) or obs.stiffness_n_per_m > 0.0):
        return 'invalid', f'terrain stiffness {obs.stiffness_n_per_m} N/m not > 0', None
    scores = _floats(obs.class_scores)
    if scores is None:
        return 'invalid', 'class scores are not a flat vector', None
    if obs.class_names or scores:
        if len(scores) != len(obs.class_names):
            return ('invalid', f'{len(scores)} class scores for {len(obs.class_names)} class '
                    'names', None)
        if not all(math.isfinite(x) and x >= 0.0 for x in scores):
            return 'invalid', 'class scores NaN or negative', None
        if abs(sum(scores) - 1.0) > tol:
            return 'invalid', f'class scores sum to {sum(scores):.3f}, expected 1', None
        if obs.label not in obs.class_names:
            return 'contradictory', f'label {obs.label!r} not among the class names', None
        own = scores[obs.class_names.index(obs.label)]
        top = max(scores)
        if top > own + tol:
            best = obs.class_names[scores.index(top)]
            return 'contradictory', (f'label {obs.label!r} (score {own:.2f}) contradicts the '
                                     f'scores ({best!r} {top:.2f})'), None
        # The confidence need not equal the label's score: a calibrated classifier publishes
        # the held-out accuracy at that vote share (docs/planner_contract.md).
    if obs.confidence < config.min_confidence:
        return 'low_confidence', (f'terrain confidence {obs.confidence:.2f} < '
                                  f'{config.min_confidence:.2f}'), None
    if obs.label not in config.class_softness:
        return 'unmapped', f'no softness known for substrate {obs.label!r}', None
    from_scores = None
    if obs.class_names:
        from_scores = softness_from_scores(obs.class_names, scores, config.class_softness)
        share = from_scores[1]
        if share <= 0.0 or share < config.min_mapped_share:
            return 'unmapped', (f'only {share:.2f} of the class scores on classes with a known '
                                'softness'), None
    return '', '', from_scores


def check_impedance(obs: ImpedanceObservation, config: GaitConfig) -> tuple[str, str]:
    """Return ``(kind, why)`` a final impedance estimate cannot be used, ``('', '')`` if it can.

    Call only for FINAL estimates. Kinds: ``'invalid'`` (NaN, infinite or non-positive
    stiffness, negative uncertainty), ``'unconverged'`` (not converged, when required) and
    ``'uncertain'`` (std/k over ``max_relative_stiffness_std``).
    """
    k = obs.stiffness_n_per_m
    if not math.isfinite(k):
        return 'invalid', f'{obs.leg}: impedance stiffness {k}'
    if k <= 0.0:
        return 'invalid', f'{obs.leg}: impedance stiffness {k:.1f} N/m not > 0'
    std = obs.stiffness_std_n_per_m
    if std < 0.0:
        return 'invalid', f'{obs.leg}: impedance uncertainty {std} N/m < 0'
    if config.require_converged and not obs.converged:
        return 'unconverged', f'{obs.leg}: impedance estimate not converged'
    if math.isfinite(std) and std / k > config.max_relative_stiffness_std:
        return 'uncertain', (f'{obs.leg}: impedance uncertainty {std:.0f} N/m too large for '
                             f'{k:.0f} N/m')
    return '', ''


@dataclass
class _LegState:
    """Mutable per-leg state of :class:`GaitAdaptation`."""

    setpoint_n_per_m: float
    ground_n_per_m: float = math.nan
    ground_stamp_s: float = math.nan
    note: str = 'no impedance estimate yet'
    # (message time, set-point) as published, oldest first, for use_setpoint_history.
    history: list[tuple[float, float]] = field(default_factory=list)


_NO_REFUSAL = ('', '')
_IDENTIFYING = int(ImpedanceStatus.IDENTIFYING)


class GaitAdaptation:
    """Stateful gait adaptation: feed it estimates in arrival order, read its output.

    Same inputs in the same order give the same outputs: the only clock is the newest stamp
    seen. Every ``update_*`` method returns the current :class:`GaitOutput`;
    :attr:`last_refusal` tells whether and why the last input was not used. The ``take_*``
    methods take the same inputs as plain values and return nothing: a node's per-message path,
    which reads :attr:`revision` and, when it changed, :attr:`output`.

    Most inputs (the provisional estimates of a contact, 200 per second, and any mere stamp)
    only move message time on. When the state was evaluated after its last change, the
    stream's clock does not jump back and nothing held turns stale at the new time, evaluating
    again would give the last output with a new stamp: then "now" just moves (a few comparisons)
    and the output is rebuilt with its new stamp only when read.
    """

    def __init__(self, config: GaitConfig | None = None) -> None:
        self._config = config if config is not None else GaitConfig()
        self._last_stream_stamp: dict[str, float] = {}
        self._streams = {leg: f'impedance/{leg}' for leg in self._config.legs}
        self.last_refusal: tuple[str, str] = _NO_REFUSAL
        self._revision = 0
        self._clean = False  # True while the state is the one the last evaluation saw
        self._stamp_moved = False  # "now" moved since that evaluation: output's stamp is old
        self._profile_memo: tuple[GaitProfile, GaitProfile, float, GaitProfile] | None = None
        self._reset(math.nan, 'no terrain estimate yet')
        self._output = self._finish()

    def _reset(self, now_s: float, terrain_reason: str) -> None:
        config = self._config
        self._now_s = now_s
        self._terrain: TerrainObservation | None = None
        self._terrain_reason = terrain_reason
        self._committed = LABEL_UNKNOWN
        self._pending = LABEL_UNKNOWN
        self._pending_count = 0
        self._safe = True
        self._softness = self._softness_target = config.safe_softness
        self._legs = {leg: _LegState(config.default_leg_stiffness_n_per_m) for leg in config.legs}
        self._reset_note = ''

    @property
    def config(self) -> GaitConfig:
        """Return the configuration in use."""
        return self._config

    @property
    def output(self) -> GaitOutput:
        """Return the current output."""
        if self._stamp_moved:
            # The last evaluation's content at the newest stamp (its own arrays, as each
            # evaluation gives).
            last = self._output
            self._output = replace(
                last, stamp_s=self._now_s if math.isfinite(self._now_s) else 0.0,
                leg_stiffness_n_per_m=last.leg_stiffness_n_per_m.copy(),
                ground_stiffness_n_per_m=last.ground_stiffness_n_per_m.copy())
            self._stamp_moved = False
        return self._output

    @property
    def revision(self) -> int:
        """Return the number of evaluations so far.

        While it stays the same, :attr:`output` differs from what it was at most in its stamp
        (an input that only moved message time on); when it changes, the content may have.
        """
        return self._revision

    @property
    def now_s(self) -> float:
        """Return the newest message time seen, s (NaN before any input)."""
        return self._now_s

    def reconfigure(self, config: GaitConfig) -> GaitOutput:
        """Use ``config`` from now on (the legs must stay the same); return the new output."""
        if config.legs != self._config.legs:
            raise FrogTerrainError(f'legs cannot change at run time ({list(self._config.legs)} '
                                   f'-> {list(config.legs)})')
        self._clean = False
        self._config = config
        if self._safe:
            self._softness = self._softness_target = config.safe_softness
        if self._terrain is not None and not self._terrain_reason:
            # Re-check the estimate held against the new thresholds.
            kind, why = check_terrain(self._terrain, config)
            if kind:
                self._terrain_reason = why
                self._drop_label()
        return self._finish()

    def fail_safe(self, reason: str) -> GaitOutput:
        """Forget every estimate and go to the safe default with ``reason``; keep message time.

        For a caller that hit an unexpected error and can no longer trust the state.
        """
        self._clean = False
        self._reset(self._now_s, reason)
        return self._finish()

    # --- inputs ------------------------------------------------------------------------------

    def _advance(self, stream: str, stamp_s: float) -> None:
        """Advance "now" to ``stamp_s``; reset the state when the stream's clock jumped back."""
        if not math.isfinite(stamp_s):
            raise FrogTerrainError(f'{stream}: stamp {stamp_s} is not finite')
        last = self._last_stream_stamp.get(stream)
        jump = self._config.clock_jump_back_s
        if (last is not None and stamp_s < last - jump and math.isfinite(self._now_s)
                and stamp_s < self._now_s - jump):
            back = self._now_s - stamp_s
            self._reset(stamp_s, 'no terrain estimate since the message time jumped back')
            self._reset_note = (f'message time jumped back {back:.1f} s on {stream} '
                                '(source restarted?): state reset')
        self._last_stream_stamp[stream] = stamp_s
        if not math.isfinite(self._now_s) or stamp_s > self._now_s:
            self._now_s = stamp_s

    def _advance_quietly(self, stream: str, stamp_s: float) -> bool:
        """Advance "now" to ``stamp_s`` when that changes nothing but the output's stamp.

        Returns False, with nothing changed, when the input needs :meth:`_advance` and an
        evaluation: the state changed since the last evaluation, the stamp or "now" is not
        finite, the stream's clock jumped back, or an estimate held turns stale at the new
        "now" (the comparisons :meth:`_evaluate` makes).
        """
        now = self._now_s
        if not (self._clean and math.isfinite(stamp_s) and math.isfinite(now)):
            return False
        config = self._config
        last = self._last_stream_stamp.get(stream)
        jump = config.clock_jump_back_s
        if last is not None and stamp_s < last - jump and stamp_s < now - jump:
            return False
        later = stamp_s if stamp_s > now else now
        terrain = self._terrain
        if (terrain is not None and not self._terrain_reason
                and later - terrain.stamp_s > config.terrain_stale_after_s):
            return False
        stale_after = config.impedance_stale_after_s
        for state in self._legs.values():
            # Every leg with a ground stamp was fresh at the last evaluation.
            ground_s = state.ground_stamp_s
            if math.isfinite(ground_s) and not later - ground_s <= stale_after:
                return False
        self._last_stream_stamp[stream] = stamp_s
        if later != now:
            self._now_s = later
            self._stamp_moved = True
        return True

    def observe_time(self, stamp_s: float, stream: str = 'clock') -> GaitOutput:
        """Advance message time from any other input (e.g. joint_states stamps)."""
        self.take_time(stamp_s, stream)
        return self.output

    def take_time(self, stamp_s: float, stream: str = 'clock') -> None:
        """Do what :meth:`observe_time` does, without building the output."""
        self.last_refusal = _NO_REFUSAL
        if self._advance_quietly(stream, stamp_s):
            return
        self._clean = False
        self._advance(stream, stamp_s)
        self._finish()

    def update_terrain(self, obs: TerrainObservation) -> GaitOutput:
        """Take a terrain estimate (about one per step).

        A repeat of the estimate held (same stamp, e.g. a latched message delivered again) is
        ignored, so it never counts twice for the hysteresis; an older one is refused
        (``last_refusal`` kind ``'out_of_order'``).
        """
        self.last_refusal = _NO_REFUSAL
        held = self._terrain
        if held is not None and obs.stamp_s == held.stamp_s:
            self.last_refusal = ('duplicate', 'terrain estimate received again')
            return self.output
        self._clean = False
        self._advance('terrain', obs.stamp_s)
        held = self._terrain
        if held is not None and obs.stamp_s < held.stamp_s:
            self.last_refusal = ('out_of_order', f'terrain estimate at {obs.stamp_s:.3f} s is '
                                 f'older than the one held ({held.stamp_s:.3f} s)')
            return self._finish()
        config = self._config
        self._terrain = obs
        kind, why, from_scores = _check_terrain(obs, config)
        self.last_refusal = (kind, why)
        self._terrain_reason = why
        if kind:
            self._drop_label()
            return self._finish()
        self._reset_note = ''
        # Hysteresis: the label changes after hysteresis_count consecutive agreeing estimates.
        if obs.label == self._committed:
            self._pending, self._pending_count = LABEL_UNKNOWN, 0
        elif obs.label == self._pending:
            self._pending_count += 1
        else:
            self._pending, self._pending_count = obs.label, 1
        if obs.label != self._committed and self._pending_count >= config.hysteresis_count:
            self._committed = obs.label
            self._pending, self._pending_count = LABEL_UNKNOWN, 0
        if self._committed == obs.label:
            target = self._estimate_softness(obs, from_scores)
            # Deadband against small flapping of the scores; always taken out of safe default.
            if self._safe or abs(target - self._softness_target) > config.softness_deadband:
                self._softness_target = target
        if self._committed != LABEL_UNKNOWN:
            # Rate limit per accepted estimate; leaving the safe default starts from it.
            self._softness = rate_limit(self._softness, self._softness_target,
                                        config.max_softness_step)
            self._safe = False
        return self._finish()

    def update_impedance(self, obs: ImpedanceObservation) -> GaitOutput:
        """Take an impedance estimate of one leg; only FINAL ones change its set-point.

        An estimate of a leg not configured is refused (``last_refusal`` kind ``'unknown_leg'``).
        """
        self.take_impedance(obs.leg, obs.stamp_s, obs.status, obs.stiffness_n_per_m,
                            obs.stiffness_std_n_per_m, obs.converged, obs.touchdown_stamp_s,
                            obs.reason)
        return self.output

    def take_impedance(self, leg: str, stamp_s: float, status: int, stiffness_n_per_m: float,
                       stiffness_std_n_per_m: float = math.nan, converged: bool = True,
                       touchdown_stamp_s: float = math.nan, reason: str = '') -> None:
        """Do what :meth:`update_impedance` does, without building the output.

        The arguments are the fields of :class:`ImpedanceObservation` (its step_index aside).
        """
        self.last_refusal = _NO_REFUSAL
        stream = self._streams.get(leg)
        if stream is None:
            self.last_refusal = ('unknown_leg',
                                 f'impedance of leg {leg!r} not among {list(self._legs)}')
            return
        if status == _IDENTIFYING and self._advance_quietly(stream, stamp_s):
            return
        self._clean = False
        self._advance(stream, stamp_s)
        state = self._legs[leg]
        if status in (ImpedanceStatus.REJECTED, ImpedanceStatus.TRUNCATED,
                      ImpedanceStatus.UNRELIABLE):
            # Only FINAL estimates set the ground: a cut or a failed check never does.
            state.note = (f'last contact {ImpedanceStatus(status).name.lower()} '
                          f'({reason or "no reason given"})')
        elif status == ImpedanceStatus.FINAL:
            obs = ImpedanceObservation(stamp_s, leg, status, stiffness_n_per_m,
                                       stiffness_std_n_per_m, converged, touchdown_stamp_s,
                                       reason=reason)
            kind, why = check_impedance(obs, self._config)
            self.last_refusal = (kind, why)
            if kind:
                state.note = why.removeprefix(f'{leg}: ')
            else:
                self._take_ground(state, obs)
        elif status != ImpedanceStatus.IDENTIFYING:
            self.last_refusal = ('invalid', f'{leg}: impedance status {status} not known')
        self._finish()

    def _take_ground(self, state: _LegState, obs: ImpedanceObservation) -> None:
        config = self._config
        # Seed 000, eq. (19): the identified k is leg and ground in series.
        k_in_force = self._leg_in_force(state, obs.touchdown_stamp_s)
        ground = ground_stiffness_from_combined(obs.stiffness_n_per_m, k_in_force)
        start = (state.setpoint_n_per_m if self._leg_fresh(state)
                 else config.default_leg_stiffness_n_per_m)
        state.ground_n_per_m, state.ground_stamp_s = ground, obs.stamp_s
        target, reachable = leg_stiffness_for_target(
            config.target_total_stiffness_n_per_m, ground, config.leg_stiffness_min_n_per_m,
            config.leg_stiffness_max_n_per_m)
        ratio = config.max_stiffness_step_ratio
        # Multiplicative rate limit, symmetric on a log scale: within [k / (1 + r), k * (1 + r)].
        state.setpoint_n_per_m = min(start * (1.0 + ratio), max(start / (1.0 + ratio), target))
        if reachable:
            state.note = ''
        elif target == config.leg_stiffness_max_n_per_m:
            state.note = (f'target {config.target_total_stiffness_n_per_m:.0f} N/m not reachable '
                          f'on ground {ground:.0f} N/m, leg set-point at most {target:.0f} N/m')
        else:
            state.note = (f'target {config.target_total_stiffness_n_per_m:.0f} N/m needs a leg '
                          f'softer than {target:.0f} N/m on ground {ground:.0f} N/m')

    # --- evaluation --------------------------------------------------------------------------

    def _drop_label(self) -> None:
        self._committed = self._pending = LABEL_UNKNOWN
        self._pending_count = 0
        self._go_safe()

    def _go_safe(self) -> None:
        # Into caution at once, with no rate limit.
        self._safe = True
        self._softness = self._softness_target = self._config.safe_softness

    def _estimate_softness(self, obs: TerrainObservation,
                           from_scores: tuple[float, float] | None) -> float:
        config = self._config
        if obs.class_names and from_scores is not None:
            softness = from_scores[0]  # softness_from_scores, as the check computed it
        elif obs.class_names:
            softness, _ = softness_from_scores(obs.class_names, obs.class_scores,
                                               config.class_softness)
        else:
            softness = config.class_softness[obs.label]
        grounds = [s.ground_n_per_m for s in self._legs.values() if self._leg_fresh(s)]
        if config.ground_stiffness_weight > 0.0 and grounds:
            from_ground = softness_from_ground_stiffness(
                _median(grounds), config.firm_ground_n_per_m, config.soft_ground_n_per_m)
            w = config.ground_stiffness_weight
            softness = (1.0 - w) * softness + w * from_ground
        return softness

    def _leg_in_force(self, state: _LegState, touchdown_s: float) -> float:
        config = self._config
        if not config.use_setpoint_history:
            return config.identified_leg_stiffness_n_per_m
        # The last set-point published before the touchdown of the identified contact.
        in_force = config.default_leg_stiffness_n_per_m
        for stamp, value in state.history:
            if math.isfinite(touchdown_s) and stamp > touchdown_s:
                break
            in_force = value
        return in_force

    def _leg_fresh(self, state: _LegState) -> bool:
        return (math.isfinite(state.ground_stamp_s)
                and self._now_s - state.ground_stamp_s <= self._config.impedance_stale_after_s)

    def _profile(self, softness: float) -> GaitProfile:
        """Return ``interpolate_profile`` of the anchors at ``softness``, the last one kept."""
        config = self._config
        memo = self._profile_memo
        if (memo is not None and memo[0] is config.firm_profile
                and memo[1] is config.soft_profile and memo[2] == softness):
            return memo[3]  # the same clamped index: the same profile
        profile = interpolate_profile(config.firm_profile, config.soft_profile, softness)
        self._profile_memo = (config.firm_profile, config.soft_profile, softness, profile)
        return profile

    def _evaluate(self) -> GaitOutput:
        config = self._config
        now = self._now_s
        notes: list[str] = [self._reset_note] if self._reset_note else []
        # Terrain part: staleness in message time, against the newest stamp seen.
        if self._terrain is not None and not self._terrain_reason:
            age = now - self._terrain.stamp_s
            if age > config.terrain_stale_after_s:
                self._terrain_reason = f'terrain estimate stale ({age:.1f} s)'
                self._drop_label()
        if self._terrain_reason:
            self._go_safe()
            notes.append(self._terrain_reason)
        elif self._committed == LABEL_UNKNOWN:
            self._go_safe()
            notes.append(f'waiting for {config.hysteresis_count} agreeing terrain estimates '
                         f'({self._pending_count} of {self._pending})')
        mode = GaitMode.SAFE_DEFAULT if self._safe else GaitMode.ADAPTED
        # Leg part: each leg falls back to the default set-point on its own.
        default = config.default_leg_stiffness_n_per_m
        stale_after = config.impedance_stale_after_s
        leg_k: list[float] = []
        ground_k: list[float] = []
        leg_notes: dict[str, list[str]] = {}
        for leg in config.legs:
            state = self._legs[leg]
            ground_s = state.ground_stamp_s
            fresh = math.isfinite(ground_s) and now - ground_s <= stale_after  # _leg_fresh
            if not fresh:
                if math.isfinite(ground_s):
                    age = now - ground_s
                    state.note = f'ground stiffness stale ({age:.1f} s)'
                    state.ground_n_per_m = state.ground_stamp_s = math.nan
                state.setpoint_n_per_m = default
            if state.note:
                fallback = '' if fresh else ', default leg set-point'
                leg_notes.setdefault(state.note + fallback, []).append(leg)
            leg_k.append(state.setpoint_n_per_m)
            ground_k.append(state.ground_n_per_m)
        notes += [f'{", ".join(legs)}: {note}' for note, legs in leg_notes.items()]
        return GaitOutput(
            stamp_s=now if math.isfinite(now) else 0.0,
            mode=mode,
            reason='; '.join(notes),
            substrate=LABEL_UNKNOWN if self._safe else self._committed,
            softness_index=self._softness,
            profile=self._profile(self._softness),
            target_total_stiffness_n_per_m=config.target_total_stiffness_n_per_m,
            legs=config.legs,
            leg_stiffness_n_per_m=np.array(leg_k),
            ground_stiffness_n_per_m=np.array(ground_k),
            notes=tuple(notes),
        )

    def _finish(self) -> GaitOutput:
        output = self._evaluate()
        self._output = output
        self._stamp_moved = False
        for leg, value in zip(output.legs, output.leg_stiffness_n_per_m.tolist(), strict=True):
            history = self._legs[leg].history
            if not history or history[-1][1] != value:
                history.append((output.stamp_s, value))
                del history[:-64]
        self._revision += 1
        self._clean = True
        return output


__all__ = [
    'ESBR_PROFILE',
    'FROG_TUNED_FIRM_PROFILE',
    'FROG_TUNED_SOFT_PROFILE',
    'frog_tuned_config',
    'LABEL_UNKNOWN',
    'PS4_PROFILE',
    'GaitAdaptation',
    'GaitConfig',
    'GaitMode',
    'GaitOutput',
    'GaitProfile',
    'ImpedanceObservation',
    'ImpedanceStatus',
    'TerrainObservation',
    'TerrainStatus',
    'check_impedance',
    'check_terrain',
    'default_class_softness',
    'ground_stiffness_from_combined',
    'interpolate_profile',
    'leg_stiffness_for_target',
    'rate_limit',
    'softness_from_ground_stiffness',
    'softness_from_scores',
    'substrate_softness',
]
