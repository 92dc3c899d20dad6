"""A simulator of the HADE leg on its vertical rail (HADE paper, Sec. 4), pure numpy/Python.

Mechanics (vertical only, massless foot):

- the body (COM, mass ``mass_kg``) slides on the rail, height ``z`` (joint ``hade_rail``); a
  mechanical stop at ``stop_height_m`` holds it when the foot is in the air (Sec. 4);
- the hip and knee SEAs are position controlled on their motor side; their positions ``q``
  (joints ``hade_hip``, ``hade_knee``, m) set the kinematic leg length
  ``L = L0 + 0.5 q_hip + 0.5 q_knee`` (the linearised kinematics of the extended leg);
- between the COM and the ground, in series: the SEA springs (effective vertical stiffness
  ``sea_stiffness`` = 15 K_s, "15 times stiffer", with the transmission's damping
  ``sea_damping``), the ankle spring ``K_s = 3,113 N/m`` (pure spring: its encoder measures the
  foot force, 224e-6 m = 0.69 N per count) and the ground;
- grounds (:data:`GROUNDS`): rigid; the adjustable-impedance box (a Kelvin-Voigt element chosen
  so that the total theoretical stiffness is 2,639 N/m); sand and rocks, Hunt-Crossley
  ``F = k p^n (1 + alpha p_dot)`` on the elastic part of the penetration, with plastic
  deformation (a share of the penetration stays) and step-to-step variability of k and alpha.

The series chain is integrated implicitly (backward Euler on each Kelvin-Voigt element, a
safeguarded Newton iteration for Hunt-Crossley), the body semi-implicitly, ``substeps`` per
control tick. Sensors at the control rate (2 kHz): encoders quantize the rail and SEA positions
(50.8e-6 m/count), the ankle deflection (224e-6 m/count) and the SEA forces (1.2 N/count),
after Gaussian noise; the ankle encoder is incremental, zeroed at start with the leg resting on
the ground, so the foot force it gives has the offset ``-m g`` that the estimator must learn
(Sec. 4.1). The protocol of Sec. 4: rest on the ground, then ``cycles`` times: lift the foot
(``move_s``), hold 0.5 s in the air, return to the initial position, hold 0.5 s in contact.

The combined robot-ground displacement the estimator sees is
``delta = L - (z - z_ground) = ankle + SEA compression + ground penetration``, i.e. the default
:class:`~hade_impedance.displacement.DisplacementModel`.
"""

from dataclasses import dataclass, field, replace
import math

import numpy as np
import numpy.typing as npt

from hade_impedance.errors import ConfigError

FloatArray = npt.NDArray[np.float64]

JOINTS = ('hade_rail', 'hade_hip', 'hade_knee', 'hade_ankle')
ANKLE_STIFFNESS = 3113.0


@dataclass(frozen=True)
class Ground:
    """One ground under the foot.

    Attributes:
        name: 'rigid', 'box', 'sand', 'rocks' or a user's name.
        kind: 'rigid', 'kelvin_voigt' (k N/m, b N*s/m) or 'hunt_crossley'
            (``F = k p^n (1 + alpha p_dot)``, k in N/m^n, alpha in s/m).
        stiffness: k.
        damping: b (Kelvin-Voigt) or alpha (Hunt-Crossley).
        exponent: n (Hunt-Crossley).
        plastic_ratio: share of the penetration that stays (Hunt-Crossley), in [0, 1).
        variability: relative standard deviation of k and of the damping between steps (>= 0).
    """

    name: str
    kind: str
    stiffness: float = math.inf
    damping: float = 0.0
    exponent: float = 1.0
    plastic_ratio: float = 0.0
    variability: float = 0.0

    def __post_init__(self) -> None:
        """Validate."""
        if self.kind not in ('rigid', 'kelvin_voigt', 'hunt_crossley'):
            raise ConfigError(f'unknown ground kind {self.kind!r}')
        if self.kind != 'rigid' and not (0.0 < self.stiffness < math.inf):
            raise ConfigError(f'ground {self.name}: stiffness must be finite and > 0')
        if self.damping < 0.0 or not 0.0 <= self.plastic_ratio < 1.0 or self.variability < 0:
            raise ConfigError(f'ground {self.name}: damping, plastic_ratio or variability out '
                              'of range')


@dataclass(frozen=True)
class LegConfig:
    """Parameters of the simulated HADE leg and of the experiment protocol (SI units)."""

    mass_kg: float = 10.0
    gravity: float = 9.81
    ankle_stiffness: float = ANKLE_STIFFNESS
    sea_stiffness: float = 15.0 * ANKLE_STIFFNESS
    sea_damping: float = 450.0
    base_length_m: float = 0.40
    extended_length_m: float = 0.60
    lift_m: float = 0.16
    stop_height_m: float = 0.48
    stop_stiffness: float = 2.0e5
    stop_damping: float = 2.0e3
    control_rate_hz: float = 2000.0
    substeps: int = 10
    position_resolution_m: float = 50.8e-6
    ankle_resolution_m: float = 224e-6
    sea_force_resolution_n: float = 1.2
    position_noise_m: float = 5e-6
    ankle_noise_m: float = 30e-6
    quantize: bool = True
    incremental_ankle: bool = True
    motor_current_per_n: float = 0.05
    initial_hold_s: float = 0.3
    move_s: float = 1.0
    hold_air_s: float = 0.5
    hold_contact_s: float = 0.5
    cycles: int = 2

    def __post_init__(self) -> None:
        """Validate."""
        positive = ('mass_kg', 'ankle_stiffness', 'sea_stiffness', 'control_rate_hz',
                    'move_s', 'extended_length_m')
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ConfigError(f'leg parameter {name} must be > 0')
        if self.substeps < 1 or self.cycles < 1:
            raise ConfigError('substeps and cycles must be >= 1')

    @property
    def protocol_duration_s(self) -> float:
        """Return the duration of one experiment, s."""
        cycle = 2 * self.move_s + self.hold_air_s + self.hold_contact_s
        # A last lift ends the last contact, so that every contact of the protocol has one.
        return self.initial_hold_s + self.cycles * cycle + self.move_s + 0.2


def _box_ground() -> Ground:
    # Box stiffness such that 1/2639 = 1/K_s + 1/K_sea + 1/k_box (total theoretical 2,639 N/m).
    leg = 1.0 / ANKLE_STIFFNESS + 1.0 / (15.0 * ANKLE_STIFFNESS)
    return Ground('box', 'kelvin_voigt', stiffness=1.0 / (1.0 / 2639.0 - leg), damping=67.0)


GROUNDS: dict[str, Ground] = {
    'rigid': Ground('rigid', 'rigid'),
    'box': _box_ground(),
    'sand': Ground('sand', 'hunt_crossley', stiffness=9.0e3, damping=2.0, exponent=1.5,
                   plastic_ratio=0.3, variability=0.2),
    'rocks': Ground('rocks', 'hunt_crossley', stiffness=1.8e5, damping=1.0, exponent=1.5,
                    plastic_ratio=0.15, variability=0.3),
}


def theoretical_impedance(leg: LegConfig, ground: Ground) -> tuple[float, float]:
    """Return the combined robot-ground (k, b) of springs and dampers in series (N/m, N*s/m).

    ``1/k = sum 1/k_i`` (eq. 19); the damping is the low-frequency equivalent
    ``b = k^2 sum b_i / k_i^2`` of Kelvin-Voigt elements in series. NaN for nonlinear grounds.
    """
    inv_k = 1.0 / leg.ankle_stiffness + 1.0 / leg.sea_stiffness
    b_sum = leg.sea_damping / leg.sea_stiffness ** 2
    if ground.kind == 'kelvin_voigt':
        inv_k += 1.0 / ground.stiffness
        b_sum += ground.damping / ground.stiffness ** 2
    elif ground.kind == 'hunt_crossley':
        return math.nan, math.nan
    k = 1.0 / inv_k
    return k, k * k * b_sum


def secant_stiffness(leg: LegConfig, ground: Ground, load_n: float | None = None) -> float:
    """Return the combined secant stiffness F/delta at a static load (default m g), N/m."""
    f = leg.mass_kg * leg.gravity if load_n is None else load_n
    leg_inv = 1.0 / leg.ankle_stiffness + 1.0 / leg.sea_stiffness
    if ground.kind == 'rigid':
        return 1.0 / leg_inv
    if ground.kind == 'kelvin_voigt':
        return 1.0 / (leg_inv + 1.0 / ground.stiffness)
    p = (f / ground.stiffness) ** (1.0 / ground.exponent)
    return f / (f * leg_inv + p)


@dataclass(frozen=True)
class SimulationResult:
    """Control-rate output of a simulation (N ticks).

    Attributes:
        t: message time, s, shape (N,).
        position: measured joint positions (N, 4) in the order of :data:`JOINTS`, m.
        velocity: measured joint velocities (N, 4), m/s (differences of the measurements).
        effort: motor currents (N, 4), A (0 for the rail and the ankle).
        command: commanded joint positions (N, 4), m.
        force: measured foot force, N (ankle encoder x K_s, with the incremental offset).
        true_force: true contact force, N.
        true_delta: true combined displacement from the contact's start, m.
        in_contact: true contact flag.
        step_stiffness: per tick, the Hunt-Crossley k of the current step (NaN for linear).
    """

    t: FloatArray
    position: FloatArray
    velocity: FloatArray
    effort: FloatArray
    command: FloatArray
    force: FloatArray
    true_force: FloatArray
    true_delta: FloatArray
    in_contact: npt.NDArray[np.bool_]
    step_stiffness: FloatArray = field(default_factory=lambda: np.zeros(0))

    def delta_measured(self) -> FloatArray:
        """Return d = L(q) - z from the measured positions (default displacement model), m."""
        return -self.position[:, 0] + 0.5 * self.position[:, 1] + 0.5 * self.position[:, 2]


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


class HadeLegSimulator:
    """Stateful HADE leg simulator; :meth:`run` continues the protocol for ``n`` ticks.

    The protocol repeats (``cycles`` per experiment, then it starts over without the initial
    rest) so a source node can run it forever; with ``single_experiment`` (as in
    :func:`simulate_experiment`) the leg lifts a last time after the last cycle and stays up.
    """

    def __init__(self, ground: Ground | str = 'rigid', leg: LegConfig | None = None,
                 seed: int = 0, single_experiment: bool = False) -> None:
        self.single_experiment = single_experiment
        if isinstance(ground, str):
            if ground not in GROUNDS:
                raise ConfigError(f'unknown ground {ground!r}, expected one of '
                                  f'{", ".join(GROUNDS)}')
            ground = GROUNDS[ground]
        self.ground = ground
        self.leg = leg or LegConfig()
        self.rng = np.random.default_rng(seed)
        self.tick = 0
        lg = self.leg
        self._h = 1.0 / (lg.control_rate_hz * lg.substeps)
        weight = lg.mass_kg * lg.gravity
        self._new_step_params()
        # Static equilibrium on the ground, leg extended, weight on the leg.
        self.x_sea = weight / lg.sea_stiffness
        self.p = 0.0
        self.p_plastic = 0.0
        if ground.kind == 'kelvin_voigt':
            self.p = weight / ground.stiffness
        elif ground.kind == 'hunt_crossley':
            # At rest after the first loading: the plastic share of the penetration stays.
            pe = (weight / self._k_g) ** (1.0 / ground.exponent)
            self.p = pe / (1.0 - ground.plastic_ratio)
            self.p_plastic = self.p - pe
        self.force = weight
        self.z_ground = 0.0
        self.z = lg.extended_length_m - (weight / lg.ankle_stiffness + self.x_sea + self.p)
        self.v = 0.0
        self._ankle_zero = weight / lg.ankle_stiffness if lg.incremental_ankle else 0.0
        self._last_pos: list[float] | None = None
        self._contact_start_delta = 0.0
        self._was_contact = True

    def _new_step_params(self) -> None:
        g = self.ground
        if g.variability > 0.0:
            self._k_g = g.stiffness * float(np.exp(self.rng.normal(0.0, g.variability)))
            self._b_g = g.damping * float(np.exp(self.rng.normal(0.0, g.variability)))
        else:
            self._k_g, self._b_g = g.stiffness, g.damping

    def leg_command(self, t: float) -> float:
        """Return the commanded kinematic leg length at protocol time t, m (Sec. 4)."""
        lg = self.leg
        up = lg.extended_length_m - lg.lift_m
        t -= lg.initial_hold_s
        if t <= 0.0:
            return lg.extended_length_m
        cycle = 2 * lg.move_s + lg.hold_air_s + lg.hold_contact_s
        if self.single_experiment and t >= lg.cycles * cycle:
            return lg.extended_length_m - lg.lift_m * _min_jerk((t - lg.cycles * cycle)
                                                                / lg.move_s)
        s = t % cycle
        if s < lg.move_s:
            return lg.extended_length_m - lg.lift_m * _min_jerk(s / lg.move_s)
        s -= lg.move_s
        if s < lg.hold_air_s:
            return up
        s -= lg.hold_air_s
        if s < lg.move_s:
            return up + lg.lift_m * _min_jerk(s / lg.move_s)
        return lg.extended_length_m

    def _chain_force(self, delta: float) -> float:
        """Solve the series chain for the contact force at chain compression ``delta`` (m)."""
        lg, g, h = self.leg, self.ground, self._h
        c_s = lg.sea_damping / h
        a_s = 1.0 / (lg.sea_stiffness + c_s)
        base = c_s * self.x_sea * a_s                 # SEA relaxation term
        leg_c = 1.0 / lg.ankle_stiffness + a_s         # leg compliance at this step
        if g.kind == 'rigid':
            f = (delta - base) / leg_c
            if f <= 0.0:
                f = 0.0
        elif g.kind == 'kelvin_voigt':
            c_g = g.damping / h
            a_g = 1.0 / (g.stiffness + c_g)
            f = (delta - base - c_g * self.p * a_g) / (leg_c + a_g)
            if f <= 0.0:
                f = 0.0
            self.p = (f + c_g * self.p) * a_g
        else:
            f = self._hunt_crossley(delta - base, leg_c)
        self.x_sea = (f + c_s * self.x_sea) * a_s
        return f

    def _hunt_crossley(self, a: float, leg_c: float) -> float:
        """Solve (a - p)/leg_c = k pe^n (1 + alpha p_dot), pe = p - p_plastic, for p."""
        g, h = self.ground, self._h
        k, alpha, n = self._k_g, self._b_g, g.exponent
        pp = self.p_plastic
        p_old = max(self.p, pp)
        if a <= pp:
            self.p = pp
            return 0.0
        lo, hi = pp, a
        p = min(max(p_old, lo), hi)
        for _ in range(40):
            pe = p - pp
            fg = k * pe ** n * (1.0 + alpha * (p - p_old) / h) if pe > 0.0 else 0.0
            if fg < 0.0:
                fg = 0.0
            r = (a - p) / leg_c - fg
            if r > 0.0:
                lo = p
            else:
                hi = p
            if hi - lo < 1e-12:
                break
            # Newton step on r(p), falling back to bisection outside the bracket.
            if pe > 0.0:
                dfg = (k * n * pe ** (n - 1.0) * (1.0 + alpha * (p - p_old) / h)
                       + k * pe ** n * alpha / h)
            else:
                dfg = 0.0
            dr = -1.0 / leg_c - dfg
            p_new = p - r / dr
            p = p_new if lo < p_new < hi else 0.5 * (lo + hi)
        self.p = p
        f = (a - p) / leg_c
        if f < 0.0:
            f = 0.0
        if p - pp > 0.0 and g.plastic_ratio > 0.0:
            self.p_plastic = max(pp, g.plastic_ratio * p)
        return f

    def run(self, n_ticks: int) -> SimulationResult:
        """Simulate ``n_ticks`` control ticks from the current state; return the measurements."""
        lg = self.leg
        out_t = np.empty(n_ticks)
        pos = np.empty((n_ticks, 4))
        cmd = np.empty((n_ticks, 4))
        true_f = np.empty(n_ticks)
        true_d = np.empty(n_ticks)
        contact = np.zeros(n_ticks, dtype=bool)
        k_step = np.empty(n_ticks)
        dt_tick = 1.0 / lg.control_rate_hz
        h = self._h
        m, grav = lg.mass_kg, lg.gravity
        zs, ks, bs = lg.stop_height_m, lg.stop_stiffness, lg.stop_damping
        sea_sum = np.empty(n_ticks)
        for i in range(n_ticks):
            t = self.tick * dt_tick
            for sub in range(lg.substeps):
                ts = t + sub * h
                length = self.leg_command(ts)
                delta = length - (self.z - self.z_ground)
                f = self._chain_force(delta)
                f_stop = 0.0
                if self.z < zs:
                    f_stop = ks * (zs - self.z) - bs * self.v
                    if f_stop < 0.0:
                        f_stop = 0.0
                self.v += h * (f + f_stop - m * grav) / m
                self.z += h * self.v
            self.force = f
            in_c = f > 0.0
            if in_c and not self._was_contact:
                self._new_step_params()
                self._contact_start_delta = delta - f / lg.ankle_stiffness - self.x_sea - (
                    self.p - self.p_plastic)
            self._was_contact = in_c
            q = length - lg.base_length_m
            out_t[i] = t
            pos[i, 0] = self.z
            pos[i, 1] = q
            pos[i, 2] = q
            pos[i, 3] = f / lg.ankle_stiffness - self._ankle_zero
            cmd[i] = (math.nan, q, q, math.nan)
            true_f[i] = f
            true_d[i] = delta
            contact[i] = in_c
            k_step[i] = self._k_g if self.ground.kind == 'hunt_crossley' else math.nan
            sea_sum[i] = self.x_sea * lg.sea_stiffness
            self.tick += 1
        meas = pos.copy()
        rng = self.rng
        if lg.position_noise_m > 0.0:
            meas[:, :3] += rng.normal(0.0, lg.position_noise_m, size=(n_ticks, 3))
        if lg.ankle_noise_m > 0.0:
            meas[:, 3] += rng.normal(0.0, lg.ankle_noise_m, size=n_ticks)
        sea_force = sea_sum.copy()
        if lg.quantize:
            meas[:, :3] = np.round(meas[:, :3] / lg.position_resolution_m) * \
                lg.position_resolution_m
            meas[:, 3] = np.round(meas[:, 3] / lg.ankle_resolution_m) * lg.ankle_resolution_m
            sea_force = np.round(sea_force / lg.sea_force_resolution_n) * \
                lg.sea_force_resolution_n
        vel = np.zeros_like(meas)
        prev = np.asarray(self._last_pos) if self._last_pos is not None else meas[0]
        vel[0] = (meas[0] - prev) * lg.control_rate_hz
        vel[1:] = np.diff(meas, axis=0) * lg.control_rate_hz
        self._last_pos = meas[-1].tolist()
        effort = np.zeros_like(meas)
        effort[:, 1] = sea_force * lg.motor_current_per_n
        effort[:, 2] = sea_force * lg.motor_current_per_n
        force = meas[:, 3] * lg.ankle_stiffness
        return SimulationResult(t=out_t, position=meas, velocity=vel, effort=effort,
                                command=cmd, force=force, true_force=true_f,
                                true_delta=true_d, in_contact=contact, step_stiffness=k_step)


def simulate_experiment(ground: Ground | str = 'rigid', leg: LegConfig | None = None,
                        seed: int = 0) -> SimulationResult:
    """Simulate one experiment of Sec. 4 (rest, then ``cycles`` lift/hold/return/hold)."""
    sim = HadeLegSimulator(ground, leg, seed, single_experiment=True)
    n = int(round(sim.leg.protocol_duration_s * sim.leg.control_rate_hz))
    return sim.run(n)


def leg_for_rate(leg: LegConfig, **changes: object) -> LegConfig:
    """Return a copy of ``leg`` with some fields changed (dataclasses.replace)."""
    return replace(leg, **changes)



@dataclass(frozen=True)
class RigResult:
    """Output of :func:`simulate_force_rig` at the control rate (shape (N,) each)."""

    t: FloatArray
    force: FloatArray
    delta: FloatArray
    command: FloatArray


def force_rig_command(t: float, scale: float = 1.0) -> float:
    """Return the force command of the identification experiments of [4] (Sec. 4.1), N.

    60 N for 15 s; a square wave of +/-10 N around 60 N for 10 s; +/-40 N for 10 s; the same
    at 1.5 Hz for 10 s; 0 N for the last 10 s. ``scale`` shortens every segment (quick runs).
    The first square waves are taken at 0.5 Hz (the paper gives only the 1.5 Hz of the fourth).
    """
    s = t / scale
    if s < 15.0:
        return 60.0
    if s < 25.0:
        return 60.0 + (10.0 if math.sin(2 * math.pi * 0.5 * t) >= 0 else -10.0)
    if s < 35.0:
        return 60.0 + (40.0 if math.sin(2 * math.pi * 0.5 * t) >= 0 else -40.0)
    if s < 45.0:
        return 60.0 + (40.0 if math.sin(2 * math.pi * 1.5 * t) >= 0 else -40.0)
    return 0.0


def simulate_force_rig(ground: Ground | str = 'box', seed: int = 0, scale: float = 1.0,
                       rate_hz: float = 2000.0, probe_mass_kg: float = 0.5,
                       actuator_tau_s: float = 0.02, substeps: int = 4,
                       leg: LegConfig | None = None) -> RigResult:
    """Simulate the force-square-wave experiment of [4] on one ground (Sec. 4.1, Figs. 5-8).

    A probe of ``probe_mass_kg`` is pressed onto the ground by a force-controlled actuator
    (first-order lag ``actuator_tau_s``) following :func:`force_rig_command`; the contact force
    and the probe position are measured with the encoder resolutions of the HADE leg (1.2 N,
    50.8e-6 m) after sensor noise. The recording stops where the command drops to zero.
    """
    if isinstance(ground, str):
        ground = GROUNDS[ground]
    lg = leg or LegConfig()
    rng = np.random.default_rng(seed)
    if ground.variability > 0.0:
        k_g = ground.stiffness * float(np.exp(rng.normal(0.0, ground.variability)))
        b_g = ground.damping * float(np.exp(rng.normal(0.0, ground.variability)))
    else:
        k_g, b_g = ground.stiffness, ground.damping
    if ground.kind == 'rigid':
        raise ConfigError('the force rig needs a compliant ground')
    h = 1.0 / (rate_hz * substeps)
    n = int(45.0 * scale * rate_hz)
    t_out = np.arange(n) / rate_hz
    f_out = np.empty(n)
    x_out = np.empty(n)
    c_out = np.empty(n)
    x = v = 0.0
    f_act = 60.0
    pp = 0.0
    m = probe_mass_kg
    nexp = ground.exponent
    for i in range(n):
        t = t_out[i]
        cmd = force_rig_command(t, scale)
        for _ in range(substeps):
            f_act += h / actuator_tau_s * (cmd - f_act)
            # Implicit in the ground force: m (v' - v)/h = f_act - F_g(x + h v', v').
            if ground.kind == 'kelvin_voigt':
                v = (m * v + h * (f_act - k_g * x)) / (m + h * b_g + h * h * k_g)
                x += h * v
                f_g = k_g * x + b_g * v
            else:
                pe = x - pp
                if pe > 0.0:
                    kt = nexp * k_g * pe ** (nexp - 1.0)
                    f_g0 = k_g * pe ** nexp
                    c_d = k_g * pe ** nexp * b_g
                    v = (m * v + h * (f_act - f_g0)) / (m + h * c_d + h * h * kt)
                    x += h * v
                    pe = x - pp
                    f_g = k_g * pe ** nexp * (1.0 + b_g * v) if pe > 0.0 else 0.0
                    f_g = max(f_g, 0.0)
                    pp = max(pp, ground.plastic_ratio * x)
                else:
                    v += h * f_act / m
                    x += h * v
                    f_g = 0.0
        f_out[i] = f_g
        x_out[i] = x
        c_out[i] = cmd
    f_meas = f_out + rng.normal(0.0, 0.3, n)
    x_meas = x_out + rng.normal(0.0, lg.position_noise_m, n)
    if lg.quantize:
        f_meas = np.round(f_meas / lg.sea_force_resolution_n) * lg.sea_force_resolution_n
        x_meas = np.round(x_meas / lg.position_resolution_m) * lg.position_resolution_m
    return RigResult(t=t_out, force=f_meas, delta=x_meas, command=c_out)


__all__ = ['ANKLE_STIFFNESS', 'GROUNDS', 'JOINTS', 'Ground', 'HadeLegSimulator', 'LegConfig',
           'RigResult', 'force_rig_command', 'simulate_force_rig',
           'SimulationResult', 'leg_for_rate', 'secant_stiffness', 'simulate_experiment',
           'theoretical_impedance']
