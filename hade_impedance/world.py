"""The realistic HADE world: what the paper blames for its errors, each effect switchable.

The ideal world of :mod:`hade_impedance.simulator` is a chain of linear springs and dampers with
motors that follow their commands exactly, so ``F = k delta + b delta_dot`` holds almost exactly.
The paper (Sec. 5) blames its 6-9 % stiffness error and 2-30 % spreads on "motor transmissions,
joint friction and other factors that are intrinsic to the leg system", the ankle spring's
variable lever arm (Sec. 4.1), the manufacturer's spring tolerances (Table 2) and the flexion
of the foot (Fig. 9). :class:`WorldConfig` adds each of them (0 switches one off):

- **spring tolerances**: the ankle spring, the SEA springs and the box's spring are each drawn
  once per run, uniformly within ``+/- spring_tolerance`` of their nominal value; the force is
  still computed from the nominal K_s = 3,113 N/m, as on the robot;
- **transmission friction**: Coulomb ``transmission_coulomb_n`` and viscous
  ``transmission_viscous_n_s_per_m`` friction on the SEA deflection (stick-slip);
- **ankle lever arm**: the spring's arm grows as the ankle rotates under load, so the vertical
  stiffness of the ankle rises by ``ankle_stiffening_per_m`` per metre of compression
  (``F = K u (1 + kappa u / 2)``); and the foot touches the ground at a point that varies from
  step to step (relative std ``contact_point_std``), which changes the foot-to-ankle arm: the
  vertical ankle stiffness scales as ``1/s^2`` and the force computed from the spring as ``s``;
- **foot mass and flexion**: the foot's weight (``foot_mass_kg``) hangs on the ankle spring in
  the air and loads the ground in contact (its inertia is neglected: quasi-static foot); the
  sole flexes as a Kelvin-Voigt element (``foot_stiffness``, ``foot_damping``) in series;
- **motor tracking**: the hip and knee motors follow their position command through a
  second-order loop of natural frequency ``motor_bandwidth_hz`` and damping ratio
  ``motor_damping_ratio``.

The joint encoders read the joints, on the SEAs' output side (the paper, Sec. 3: "incremental
encoders are used to measure the position of each joint"): the motor's actual position less
the SEA spring's deflection. The displacement they give spans the ankle, the sole and the
ground, the chain whose known springs make the paper's truth; the SEAs and their friction are
above it (they move the body and the force, not the force-displacement line).

The chain (body - SEA - ankle - foot - ground) is massless between the body and the foot; its
compression for a given force is monotone, so :class:`SeriesChain` solves it for the force (or,
on a Hunt-Crossley ground, for the penetration) by a safeguarded Newton iteration, each element
integrated by backward Euler.
"""

from dataclasses import dataclass, fields
import math

from hade_impedance.errors import ConfigError


@dataclass(frozen=True)
class WorldConfig:
    """The effects of the realistic world (SI units); every 0 switches its effect off.

    Attributes:
        name: 'ideal', 'realistic' or a user's name.
        spring_tolerance: half-width of the uniform draw of each spring constant per run
            (relative, e.g. 0.05 for +/- 5 %).
        transmission_coulomb_n: Coulomb friction on the SEA deflection, N.
        transmission_viscous_n_s_per_m: viscous friction on the SEA deflection, N*s/m.
        ankle_stiffening_per_m: rise of the ankle's vertical stiffness per metre of its
            compression (lever arm growing with the ankle angle), 1/m.
        contact_point_std: relative std of the foot-to-ankle lever arm between steps.
        foot_mass_kg: mass of the foot below the ankle spring, kg.
        foot_stiffness: stiffness of the sole's flexion, N/m (0: rigid foot).
        foot_damping: damping of the sole's flexion, N*s/m.
        motor_bandwidth_hz: natural frequency of the motors' position loop, Hz (0: exact).
        motor_damping_ratio: damping ratio of the motors' position loop.
        substeps: integration steps per control tick (the chain is implicit, so 8 kHz
            suffices); not an effect.
    """

    name: str = 'realistic'
    spring_tolerance: float = 0.05
    transmission_coulomb_n: float = 4.0
    transmission_viscous_n_s_per_m: float = 150.0
    ankle_stiffening_per_m: float = 1.6
    contact_point_std: float = 0.05
    foot_mass_kg: float = 0.25
    foot_stiffness: float = 1.5e5
    foot_damping: float = 60.0
    motor_bandwidth_hz: float = 8.0
    motor_damping_ratio: float = 0.8
    substeps: int = 4

    def __post_init__(self) -> None:
        """Validate: every effect is finite and >= 0, the tolerance below 1."""
        for f in fields(self):
            if f.name in ('name', 'substeps'):
                continue
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f'world parameter {f.name} must be finite and >= 0, got '
                                  f'{value!r}')
        if self.spring_tolerance >= 1.0 or self.contact_point_std >= 0.5:
            raise ConfigError('world parameter spring_tolerance must be < 1 and '
                              'contact_point_std < 0.5')
        if self.motor_bandwidth_hz > 0.0 and self.motor_damping_ratio <= 0.0:
            raise ConfigError('world parameter motor_damping_ratio must be > 0 with a motor '
                              'bandwidth')
        if self.substeps < 1:
            raise ConfigError(f'world parameter substeps must be >= 1, got {self.substeps}')

    @property
    def is_ideal(self) -> bool:
        """Return True when every effect is switched off (the ideal chain)."""
        return all(getattr(self, f.name) == 0.0 for f in fields(self)
                   if f.name not in ('name', 'substeps'))


IDEAL = WorldConfig('ideal', spring_tolerance=0.0, transmission_coulomb_n=0.0,
                    transmission_viscous_n_s_per_m=0.0, ankle_stiffening_per_m=0.0,
                    contact_point_std=0.0, foot_mass_kg=0.0, foot_stiffness=0.0,
                    foot_damping=0.0, motor_bandwidth_hz=0.0, motor_damping_ratio=0.0,
                    substeps=10)
REALISTIC = WorldConfig()
WORLDS: dict[str, WorldConfig] = {'ideal': IDEAL, 'realistic': REALISTIC}


def world_named(world: 'WorldConfig | str') -> WorldConfig:
    """Return the world ``world`` names (or ``world`` itself); ConfigError if unknown."""
    if isinstance(world, WorldConfig):
        return world
    if world not in WORLDS:
        raise ConfigError(f'unknown world {world!r}, expected one of {", ".join(WORLDS)}')
    return WORLDS[world]


def ankle_compression(force_n: float, stiffness: float, kappa: float) -> tuple[float, float]:
    """Return the ankle's vertical compression u (m) and du/dF (m/N) at force F (N).

    ``F = K u (1 + kappa u / 2)`` for u >= 0 (tangent ``K (1 + kappa u)``), linear in tension.
    """
    if force_n <= 0.0 or kappa == 0.0:
        return force_n / stiffness, 1.0 / stiffness
    root = math.sqrt(1.0 + 2.0 * kappa * force_n / stiffness)
    return (root - 1.0) / kappa, 1.0 / (stiffness * root)


def narrow_bracket(x: float, r: float, lo: float, hi: float) -> tuple[float, float]:
    """Return the bracket [lo, hi] of the root of an increasing residual, narrowed at x.

    ``r`` is the residual at ``x`` (same units as the residual): positive puts the root below x.
    """
    return (lo, x) if r > 0.0 else (x, hi)


@dataclass(frozen=True)
class ChainParams:
    """The springs and dampers of one run's chain (SI units), tolerances applied."""

    sea_stiffness: float
    sea_damping: float
    coulomb_n: float
    ankle_stiffness: float
    kappa: float
    foot_weight_n: float
    foot_stiffness: float
    foot_damping: float


class SeriesChain:
    """The body-to-ground chain of the realistic world, integrated by backward Euler.

    State: SEA deflection ``x_sea``, sole flexion ``u_foot``, ground penetration ``p`` and its
    plastic share ``p_plastic`` (m). :meth:`solve` takes the chain's compression ``delta``
    (kinematic leg length minus the body's height above the ground's original surface, m) and
    returns the force through the ankle spring (N, negative in the air: the foot hangs on it).
    The ground is given per step by ``kind`` ('rigid', 'kelvin_voigt', 'hunt_crossley'), its
    k and damping (b, or Hunt-Crossley alpha), exponent and plastic ratio.
    """

    def __init__(self, params: ChainParams, h: float) -> None:
        self.c = params
        self.h = h
        self.x_sea = 0.0
        self.u_foot = 0.0
        self.p = 0.0
        self.p_plastic = 0.0
        self.f_last = 0.0
        self.ankle_scale = 1.0     # 1/s^2 of the step's contact point
        self.ground = ('rigid', math.inf, 0.0, 1.0, 0.0)

    def sea(self, f: float) -> tuple[float, float]:
        """Return the SEA deflection after one step at force f and its derivative d x/d f."""
        c = self.c
        cd = c.sea_damping / self.h
        rest = f - c.sea_stiffness * self.x_sea
        if abs(rest) <= c.coulomb_n:
            return self.x_sea, 0.0          # stick
        s = c.coulomb_n if rest > 0.0 else -c.coulomb_n
        a = 1.0 / (c.sea_stiffness + cd)
        return (f - s + cd * self.x_sea) * a, a

    def leg(self, f: float) -> tuple[float, float]:
        """Return the leg's compression (SEA + ankle + sole) at force f (m) and its slope."""
        c = self.c
        x, dx = self.sea(f)
        u, du = ankle_compression(f, c.ankle_stiffness * self.ankle_scale, c.kappa)
        fg = f + c.foot_weight_n
        uf = duf = 0.0
        if c.foot_stiffness > 0.0 and fg > 0.0:
            cf = c.foot_damping / self.h
            duf = 1.0 / (c.foot_stiffness + cf)
            uf = (fg + cf * self.u_foot) * duf
        return x + u + uf, dx + du + duf

    def _ground_of_force(self, fg: float) -> tuple[float, float]:
        """Return a linear ground's penetration at ground force fg (N) and dp/dfg."""
        kind, k, b, _, _ = self.ground
        if kind != 'kelvin_voigt':
            return 0.0, 0.0
        cd = b / self.h
        a = 1.0 / (k + cd)
        if fg <= 0.0:
            return cd * self.p * a, 0.0
        return (fg + cd * self.p) * a, a

    def _hc_force(self, p: float) -> tuple[float, float]:
        """Return the Hunt-Crossley force at penetration p and dF/dp (backward Euler)."""
        _, k, alpha, n, _ = self.ground
        pe = p - self.p_plastic
        if pe <= 0.0:
            return 0.0, 0.0
        rate = 1.0 + alpha * (p - max(self.p, self.p_plastic)) / self.h
        if rate <= 0.0:
            return 0.0, 0.0
        f = k * pe ** n * rate
        return f, k * n * pe ** (n - 1.0) * rate + k * pe ** n * alpha / self.h

    def solve(self, delta: float) -> float:
        """Advance one step at chain compression ``delta`` (m); return the ankle force, N."""
        c = self.c
        f_air = -c.foot_weight_n
        kind = self.ground[0]
        # In the air: the foot hangs, the ground relaxes to its plastic imprint.
        c_air, _ = self.leg(f_air)
        p_free = self.p_plastic if kind == 'hunt_crossley' else self._ground_of_force(0.0)[0]
        if delta <= c_air + p_free:
            self._commit(f_air, p_free)
            return f_air
        if kind == 'hunt_crossley':
            return self._solve_hc(delta)
        # Safeguarded Newton from the last force: the compression is monotone in f.
        lo, hi = f_air, math.inf
        f = max(self.f_last, f_air + 1e-6)
        for _ in range(60):
            cl, dl = self.leg(f)
            pg, dp = self._ground_of_force(f + c.foot_weight_n)
            r = cl + pg - delta
            lo, hi = narrow_bracket(f, r, lo, hi)
            if abs(r) < 1e-11 or hi - lo < 1e-9:
                break
            d = dl + dp
            f_new = f - r / d if d > 0.0 else math.inf
            if not lo < f_new < hi:
                f_new = 0.5 * (lo + hi) if hi < math.inf else 2.0 * f - f_air + 1.0
            f = f_new
        pg, _ = self._ground_of_force(f + c.foot_weight_n)
        self._commit(f, pg)
        return f

    def _solve_hc(self, delta: float) -> float:
        c = self.c
        lo = self.p_plastic
        hi = max(delta - self.leg(-c.foot_weight_n)[0], lo)
        p = min(max(self.p, lo), hi)
        for _ in range(60):
            fg, dfg = self._hc_force(p)
            cl, dl = self.leg(fg - c.foot_weight_n)
            r = cl + p - delta
            lo, hi = narrow_bracket(p, r, lo, hi)
            if abs(r) < 1e-11 or hi - lo < 1e-12:
                break
            d = 1.0 + dl * dfg
            p_new = p - r / d
            p = p_new if lo < p_new < hi else 0.5 * (lo + hi)
        fg, _ = self._hc_force(p)
        f = fg - c.foot_weight_n
        self._commit(f, p)
        if fg > 0.0 and self.ground[4] > 0.0:
            self.p_plastic = max(self.p_plastic, self.ground[4] * p)
        return f

    def _commit(self, f: float, p: float) -> None:
        c = self.c
        self.x_sea = self.sea(f)[0]
        fg = f + c.foot_weight_n
        if c.foot_stiffness > 0.0:
            cf = c.foot_damping / self.h
            self.u_foot = (max(fg, 0.0) + cf * self.u_foot) / (c.foot_stiffness + cf)
        self.p = p
        self.f_last = f


__all__ = ['IDEAL', 'REALISTIC', 'WORLDS', 'ChainParams', 'SeriesChain', 'WorldConfig',
           'ankle_compression', 'world_named']
