"""Synthetic foot-force logs with the artefacts of real foot sensors, and contact scoring.

A test set for contact detection that is not the papers' simulators: per foot and per session an
unknown in-air reading that drifts, a raw-count scale, a sample-and-hold sensor (a 500 Hz stream
whose value changes only at 50 Hz), short taps (0.08-0.1 s) right after standing, impacts that
bounce, trot stances of 0.3-0.45 s with a stance peak that varies per foot and per step, noise
and quantization to whole counts; four feet at trot or a single foot on a rig; three surfaces
(stiff, soft, damped: different rise times, impact peaks and bounces). Every session starts
standing (the feet loaded, the in-air reading never seen). Each trace comes with its truth: the
times where the true force leaves zero (touchdown) and returns to it (lift-off). Each surface
is also a Kelvin-Voigt ground (k, b): :func:`leg_joint_angles` gives a trot leg's joint angles
with the foot sinking into it under the true force, a known answer for the impedance.

Pure numpy; a seed gives one session, different seeds give different sessions.
"""

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray

from hade_impedance.errors import ConfigError

QUADRUPED_LEGS = ('FR', 'FL', 'RR', 'RL')
LINK_LENGTHS_M = (0.213, 0.213)
"""Thigh and calf of the sessions' legs (robots/generic_quadruped.yaml's planar chain), m."""
# Diagonal pairs of the trot: FR with RL, FL with RR.
_DIAGONAL = {'FR': 0, 'RL': 0, 'FL': 1, 'RR': 1}


@dataclass(frozen=True)
class Surface:
    """How a ground shapes the contact force (times in s, ratios of the stance peak).

    Attributes:
        rise_s: range of the time from touchdown to the impact peak.
        impact_ratio: range of the impact peak over the stance peak.
        bounce_probability: chance that the foot bounces off after the impact.
        bounce_s: range of the bounce's time with no force.
        peak_scale: stance peak relative to a stiff ground's.
        fall_s: range of the unloading time before lift-off.
        rise_power: exponent of the rise (1 rises at once, larger starts flatter).
        stiffness_n_per_m: k of the ground under the foot (Kelvin-Voigt, F = k x + b dx/dt):
            the truth of an impedance identified on the session (:func:`leg_joint_angles`).
        damping_n_s_per_m: b of the ground, N s/m.
    """

    rise_s: tuple[float, float]
    impact_ratio: tuple[float, float]
    bounce_probability: float
    bounce_s: tuple[float, float]
    peak_scale: float
    fall_s: tuple[float, float]
    rise_power: float
    stiffness_n_per_m: float
    damping_n_s_per_m: float


SURFACES: dict[str, Surface] = {
    'stiff': Surface(rise_s=(0.006, 0.014), impact_ratio=(1.2, 1.6), bounce_probability=0.6,
                     bounce_s=(0.004, 0.018), peak_scale=1.0, fall_s=(0.02, 0.04),
                     rise_power=1.0, stiffness_n_per_m=20000.0, damping_n_s_per_m=100.0),
    'soft': Surface(rise_s=(0.035, 0.07), impact_ratio=(1.0, 1.05), bounce_probability=0.0,
                    bounce_s=(0.0, 0.0), peak_scale=0.85, fall_s=(0.04, 0.08), rise_power=1.4,
                    stiffness_n_per_m=3000.0, damping_n_s_per_m=150.0),
    'damped': Surface(rise_s=(0.015, 0.03), impact_ratio=(1.05, 1.25), bounce_probability=0.25,
                      bounce_s=(0.003, 0.01), peak_scale=0.9, fall_s=(0.03, 0.06),
                      rise_power=1.2, stiffness_n_per_m=8000.0, damping_n_s_per_m=600.0),
}


@dataclass(frozen=True)
class SessionConfig:
    """What one synthetic session holds (times in s, rates in Hz).

    Attributes:
        surface: a key of :data:`SURFACES`.
        legs: foot names; one name makes a single-foot log (a leg on a rig).
        duration_s: length of the log.
        rate_hz: rate of the stream (every sample is stamped).
        hold_hz: rate at which the sensor value changes (sample-and-hold); 0 = every sample.
        counts_per_n: raw counts per newton of the stream.
    """

    surface: str = 'stiff'
    legs: tuple[str, ...] = QUADRUPED_LEGS
    duration_s: float = 15.0
    rate_hz: float = 500.0
    hold_hz: float = 50.0
    counts_per_n: float = 10.0

    def __post_init__(self) -> None:
        """Validate the fields."""
        if self.surface not in SURFACES:
            raise ConfigError(f'surface must be one of {sorted(SURFACES)}, got {self.surface!r}')
        if not self.legs or len(set(self.legs)) != len(self.legs):
            raise ConfigError(f'legs must be distinct names, got {self.legs}')
        checks = [('duration_s', self.duration_s >= 3.0), ('rate_hz', self.rate_hz >= 50.0),
                  ('hold_hz', 0.0 <= self.hold_hz <= self.rate_hz),
                  ('counts_per_n', self.counts_per_n > 0.0)]
        for name, ok in checks:
            if not ok:
                raise ConfigError(f'session field {name} out of range: {getattr(self, name)}')


@dataclass(frozen=True)
class FootTrace:
    """One foot's stream and its truth.

    Attributes:
        leg: foot name.
        t_s: sample times, s, shape (n,).
        counts: raw sensor reading, counts, shape (n,) (in-air reading + force * scale).
        force_n: the true contact force, N, shape (n,) (no offset, no noise, no hold).
        in_air_counts: the true in-air reading at each sample, counts, shape (n,).
        touchdown_s: true touchdowns (force leaves zero), s, shape (m,).
        touchdown_seen_s: where the sensor's held value first shows each contact (its true
            force above 3 % of the contact's peak), s, shape (m,): after ``touchdown_s`` by up
            to one hold period, or more when the sensor missed an impact that bounced.
        touchdown_visible_s: the start of the rise that the sensor's first showing value is on,
            s, shape (m,): ``touchdown_s``, or the landing after a bounce when every held value
            sampled the impact's force before it (or none); what a held signal can be dated to.
        liftoff_s: the matching lift-offs (force back at zero), s, shape (m,).
        is_tap: whether each contact is a short tap after standing, shape (m,).
        stand_end_s: lift-off that ends the initial standing (it has no touchdown), s.
    """

    leg: str
    t_s: NDArray[np.float64]
    counts: NDArray[np.float64]
    force_n: NDArray[np.float64]
    in_air_counts: NDArray[np.float64]
    touchdown_s: NDArray[np.float64]
    touchdown_seen_s: NDArray[np.float64]
    touchdown_visible_s: NDArray[np.float64]
    liftoff_s: NDArray[np.float64]
    is_tap: NDArray[np.bool_]
    stand_end_s: float


def _contact_force(tau: NDArray[np.float64], duration: float, peak: float, surface: Surface,
                   rng: np.random.Generator) -> tuple[NDArray[np.float64], float]:
    """Return the force (N) of one contact at times ``tau`` (s) after its touchdown.

    Also returns when the foot landed again after a bounce, s after the touchdown (NaN when
    it did not bounce).
    """
    rise = min(rng.uniform(*surface.rise_s), duration / 4)
    fall = min(rng.uniform(*surface.fall_s), duration / 3)
    impact = peak * rng.uniform(*surface.impact_ratio)
    body = peak * (0.8 + 0.2 * np.sin(np.pi * np.clip(tau / duration, 0.0, 1.0)))
    up = np.clip(tau / rise, 0.0, 1.0) ** surface.rise_power
    f = up * impact
    landed_again = math.nan
    # After the impact peak the force relaxes to the stance profile.
    after = tau > rise
    f[after] = body[after] + (impact - body[after]) * np.exp(-(tau[after] - rise) / 0.015)
    if rng.uniform() < surface.bounce_probability:
        # The foot leaves the ground for a moment after the impact, then lands again.
        b0 = rise + 0.003
        b1 = b0 + rng.uniform(*surface.bounce_s)
        landed_again = b1
        gone = (tau >= b0) & (tau < b1)
        f[gone] = 0.0
        back = (tau >= b1) & (tau < b1 + rise)
        f[back] *= ((tau[back] - b1) / rise)
    down = np.clip((duration - tau) / fall, 0.0, 1.0)
    f *= np.sin(0.5 * np.pi * down)
    f[(tau < 0.0) | (tau >= duration)] = 0.0
    return f, landed_again


def make_session(seed: int, config: SessionConfig | None = None) -> dict[str, FootTrace]:
    """Return one synthetic session: leg -> :class:`FootTrace` (see the module docstring)."""
    c = config or SessionConfig()
    rng = np.random.default_rng(seed)
    surface = SURFACES[c.surface]
    n = int(round(c.duration_s * c.rate_hz))
    t = np.arange(n) / c.rate_hz
    single = len(c.legs) == 1
    body_peak = rng.uniform(45.0, 80.0) * surface.peak_scale      # N, mean stance peak
    stand_end = rng.uniform(1.0, 2.5)                              # first lift of diagonal 0
    stance_mean = rng.uniform(0.3, 0.45)
    duty = rng.uniform(0.55, 0.65)
    out: dict[str, FootTrace] = {}
    for index, leg in enumerate(c.legs):
        diagonal = 0 if single else _DIAGONAL.get(leg, index % 2)
        peak = body_peak * rng.uniform(0.7, 1.3)                   # per-foot peak, N
        standing = peak * rng.uniform(0.45, 0.6)
        force = np.zeros(n)
        # Initial standing, with sway; the other diagonal's lift loads this foot more.
        lift = stand_end + (0.0 if diagonal == 0 else rng.uniform(0.35, 0.5))
        sway = 1.0 + 0.03 * np.sin(2 * np.pi * t / rng.uniform(1.5, 3.0) + rng.uniform(0, 6.3))
        stand = np.where(t < lift, standing * sway, 0.0)
        if diagonal == 1:
            extra = np.clip((t - stand_end) / 0.05, 0.0, 1.0) * rng.uniform(0.4, 0.8)
            stand *= 1.0 + extra
        fall = rng.uniform(0.03, 0.06)
        ramp = np.clip((lift - t) / fall, 0.0, 1.0)
        force += stand * np.sin(0.5 * np.pi * ramp)
        touchdowns: list[float] = []
        landings: list[float] = []       # landing after a bounce (NaN: none)
        liftoffs: list[float] = []
        taps: list[bool] = []
        cursor = lift
        if rng.uniform() < 0.8:
            # A short tap right after standing (the foot is put down and lifted again).
            air = rng.uniform(0.12, 0.2)
            d = rng.uniform(0.08, 0.1)
            td = cursor + air
            f, again = _contact_force(t - td, d, peak * rng.uniform(0.35, 0.7), surface, rng)
            force += f
            landings.append(td + again)
            touchdowns.append(td)
            liftoffs.append(td + d)
            taps.append(True)
            cursor = td + d
        period_swing = stance_mean * (1.0 - duty) / duty
        while True:
            air = max(0.12, period_swing * rng.uniform(0.85, 1.15) + rng.normal(0.0, 0.01))
            if single:
                air = rng.uniform(0.2, 0.4)
            d = float(np.clip(stance_mean + rng.normal(0.0, 0.03), 0.3, 0.45))
            td = cursor + air
            if td + d > c.duration_s - 0.3:
                break
            f, again = _contact_force(t - td, d, peak * rng.uniform(0.9, 1.1), surface, rng)
            force += f
            landings.append(td + again)
            touchdowns.append(td)
            liftoffs.append(td + d)
            taps.append(False)
            cursor = td + d
        # The sensor: an in-air reading that drifts, a per-foot gain, noise, sample-and-hold,
        # whole counts.
        air0 = rng.uniform(4.0, 14.0) * (1.0 if rng.uniform() < 0.7 else -1.0)   # N
        drift = (rng.uniform(-1.0, 1.0) * 3.0 * t / c.duration_s
                 + rng.uniform(0.5, 2.0) * np.sin(2 * np.pi * t / rng.uniform(8.0, 30.0)
                                                  + rng.uniform(0, 6.3)))
        in_air = (air0 + drift) * c.counts_per_n
        gain = rng.uniform(0.9, 1.1)
        noise = rng.uniform(0.2, 1.2) * c.counts_per_n
        value = in_air + gain * force * c.counts_per_n + rng.normal(0.0, noise, n)
        if c.hold_hz > 0.0:
            hold = int(round(c.rate_hz / c.hold_hz))
            phase = int(rng.integers(0, hold))
            held = np.maximum((np.arange(n) - phase) // hold * hold + phase, 0)
            value = value[held]
        else:
            held = np.arange(n)
        seen_force = force[held]
        seen = []
        visible = []
        for td, lo, again in zip(touchdowns, liftoffs, landings, strict=True):
            inside = np.flatnonzero((t >= td) & (t <= lo))
            level = 0.03 * seen_force[inside].max()
            first = inside[np.argmax(seen_force[inside] > level)]
            seen.append(float(t[first]))
            # The held value shown there was sampled at t[held[first]]: after a bounce's
            # landing, the rise it shows is that landing's (the impact fell between two
            # held values).
            visible.append(float(again) if again <= t[held[first]] else td)
        out[leg] = FootTrace(leg=leg, t_s=t, counts=np.round(value), force_n=force,
                             in_air_counts=in_air, touchdown_s=np.array(touchdowns),
                             touchdown_seen_s=np.array(seen),
                             touchdown_visible_s=np.array(visible),
                             liftoff_s=np.array(liftoffs), is_tap=np.array(taps, dtype=bool),
                             stand_end_s=float(lift))
    return out


def ground_penetration(trace: FootTrace, surface: str = 'stiff') -> NDArray[np.float64]:
    """Return how deep the foot is in the ground, m (>= 0), shape (n,), at ``trace.t_s``.

    The ground is the surface's Kelvin-Voigt element, ``F = k x + b dx/dt`` with the trace's
    true force F: ``x`` follows F through the ground's time constant b / k (implicit Euler,
    exact for F = k x + b dx/dt between samples up to O(dt)), and relaxes back when the force
    is gone (a bounce, a lift-off).
    """
    ground = SURFACES[surface]
    k, b = ground.stiffness_n_per_m, ground.damping_n_s_per_m
    t, force = trace.t_s, trace.force_n
    x = np.zeros(len(t))
    for i in range(1, len(t)):
        dt = t[i] - t[i - 1]
        x[i] = (b * x[i - 1] + dt * force[i]) / (b + dt * k)
    return x


def leg_joint_angles(trace: FootTrace, surface: str = 'stiff',
                     links_m: tuple[float, float] = LINK_LENGTHS_M,
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return hip, thigh and calf angles (rad) and rates (rad/s) of one trot leg on ``surface``.

    Shapes (n, 3), sampled at ``trace.t_s``. The body stays level at a hip height of 0.30 m;
    in the hip's sagittal plane the foot sweeps 8 cm backwards during each stance and forwards
    in the air, where it lifts by up to 6 cm; standing at the start, it is under the hip. On
    the ground the foot is :func:`ground_penetration` below the surface, so the leg's vertical
    extension ``thigh cos(q_thigh) + calf cos(q_thigh + q_calf)`` (the generic quadruped's
    ``planar`` penetration) is 0.30 m plus the penetration, and an impedance identified from it
    and the foot force is the surface's k and b. The hip (abduction) sways a little.
    """
    t = trace.t_s
    n = len(t)
    height, stroke, lift_m = 0.30, 0.08, 0.06
    x = np.zeros(n)
    up = np.zeros(n)
    starts = np.concatenate([[trace.stand_end_s], trace.liftoff_s])
    ends = np.concatenate([trace.touchdown_s, [np.inf]])
    for lift, land in zip(starts, ends, strict=True):
        air = (t >= lift) & (t < land)
        span = max(min(land, t[-1]) - lift, 1e-3)
        s = np.clip((t[air] - lift) / span, 0.0, 1.0)
        begin = 0.0 if lift == trace.stand_end_s else -0.5 * stroke  # standing, or a stance's end
        x[air] = begin + (0.5 * stroke - begin) * (0.5 - 0.5 * np.cos(np.pi * s))
        up[air] = lift_m * np.sin(np.pi * s)
    for land, off in zip(trace.touchdown_s, trace.liftoff_s, strict=True):
        on = (t >= land) & (t < off)
        x[on] = 0.5 * stroke - stroke * (t[on] - land) / (off - land)
    thigh_m, calf_m = links_m
    down = height + ground_penetration(trace, surface) - up   # hip to foot, vertical, m
    # Two-link inverse kinematics, the knee bent backwards (q_calf < 0).
    reach2 = x * x + down * down
    cos_calf = (reach2 - thigh_m ** 2 - calf_m ** 2) / (2.0 * thigh_m * calf_m)
    calf = -np.arccos(np.clip(cos_calf, -1.0, 1.0))
    thigh = np.arctan2(x, down) - np.arctan2(calf_m * np.sin(calf),
                                             thigh_m + calf_m * np.cos(calf))
    hip = 0.02 * np.sin(2.0 * np.pi * t / 0.7)
    positions = np.stack([hip, thigh, calf], axis=1)
    rates = np.gradient(positions, t, axis=0)
    return positions, rates


@dataclass(frozen=True)
class ContactScore:
    """Detected contacts against the truth of one trace or several (times in s).

    Attributes:
        true_contacts: contacts in the truth.
        detected: contacts detected.
        matched: truth contacts with a detected touchdown within the tolerance.
        touchdown_errors_s: detected minus true touchdown of each match, shape (matched,).
        seen_errors_s: detected touchdown minus where the sensor first showed the contact.
        liftoff_errors_s: detected minus true lift-off of each match with a lift-off.
    """

    true_contacts: int
    detected: int
    matched: int
    touchdown_errors_s: NDArray[np.float64]
    seen_errors_s: NDArray[np.float64]
    liftoff_errors_s: NDArray[np.float64]

    @property
    def recall(self) -> float:
        """Return matched / true contacts (1 when there are none)."""
        return self.matched / self.true_contacts if self.true_contacts else 1.0

    @property
    def precision(self) -> float:
        """Return matched / detected contacts (1 when none was detected)."""
        return self.matched / self.detected if self.detected else 1.0

    def __add__(self, other: 'ContactScore') -> 'ContactScore':
        """Return the score of both sets of traces together."""
        return ContactScore(self.true_contacts + other.true_contacts,
                            self.detected + other.detected, self.matched + other.matched,
                            np.concatenate([self.touchdown_errors_s, other.touchdown_errors_s]),
                            np.concatenate([self.seen_errors_s, other.seen_errors_s]),
                            np.concatenate([self.liftoff_errors_s, other.liftoff_errors_s]))


def score_contacts(true_touchdown_s: NDArray[np.float64], true_liftoff_s: NDArray[np.float64],
                   touchdown_s: NDArray[np.float64], liftoff_s: NDArray[np.float64],
                   tolerance_s: float = 0.05,
                   true_seen_s: NDArray[np.float64] | None = None) -> ContactScore:
    """Match detected contacts to true ones, one to one, by touchdown time.

    ``liftoff_s`` holds the lift-off of each detected touchdown (NaN when it never came);
    a detected touchdown more than ``tolerance_s`` from every free true one is a false one.
    ``true_seen_s`` (default: the true touchdowns) is where the sensor first showed each one.
    """
    seen_all = np.asarray(true_touchdown_s if true_seen_s is None else true_seen_s)
    td = np.asarray(touchdown_s, dtype=np.float64)
    lo = np.asarray(liftoff_s, dtype=np.float64)
    used = np.zeros(len(td), dtype=bool)
    td_err: list[float] = []
    seen_err: list[float] = []
    lo_err: list[float] = []
    for true_td, true_lo, seen in zip(true_touchdown_s, true_liftoff_s, seen_all, strict=True):
        gap = np.abs(td - true_td)
        gap[used] = np.inf
        if not len(gap) or gap.min() > tolerance_s:
            continue
        j = int(np.argmin(gap))
        used[j] = True
        td_err.append(float(td[j] - true_td))
        seen_err.append(float(td[j] - seen))
        if np.isfinite(lo[j]):
            lo_err.append(float(lo[j] - true_lo))
    return ContactScore(len(true_touchdown_s), len(td), int(used.sum()), np.array(td_err),
                        np.array(seen_err), np.array(lo_err))



__all__ = ['LINK_LENGTHS_M', 'QUADRUPED_LEGS', 'SURFACES', 'ContactScore', 'FootTrace',
           'SessionConfig', 'Surface', 'ground_penetration', 'leg_joint_angles', 'make_session',
           'score_contacts']

