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
``delta = L - (z - z_ground)``, i.e. the default
:class:`~hade_impedance.displacement.DisplacementModel`. In the ideal world the hip and knee
positions are the motors' (``L`` is the commanded kinematic length), so delta is the ankle
plus the SEA compression plus the ground's penetration; the realistic world reads the joints,
on the SEAs' output side, as the paper's encoders do (Sec. 3), so there delta is the ankle, the
sole and the ground, and the SEAs are above the measured chain.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
import math

import numpy as np
import numpy.typing as npt

from hade_impedance.errors import ConfigError
from hade_impedance.world import (
    IDEAL,
    ChainParams,
    SeriesChain,
    WorldConfig,
    ankle_compression,
    world_named,
)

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


def _box_ground(joint_side: bool = False) -> Ground:
    """Return the box: the spring that makes the paper's total theoretical 2,639 N/m.

    In series with the chain the displacement measures: the ankle spring alone where the joint
    encoders read the joint side (the realistic world, as the paper computes it: 17,332 N/m),
    the SEA springs and the ankle spring where they read the motor side (the ideal world).
    """
    leg = 1.0 / ANKLE_STIFFNESS
    if not joint_side:
        leg += 1.0 / (15.0 * ANKLE_STIFFNESS)
    return Ground('box', 'kelvin_voigt', stiffness=1.0 / (1.0 / 2639.0 - leg), damping=67.0)


GROUNDS: dict[str, Ground] = {
    'rigid': Ground('rigid', 'rigid'),
    'box': _box_ground(),
    'sand': Ground('sand', 'hunt_crossley', stiffness=9.0e3, damping=2.0, exponent=1.5,
                   plastic_ratio=0.3, variability=0.2),
    'rocks': Ground('rocks', 'hunt_crossley', stiffness=1.8e5, damping=1.0, exponent=1.5,
                    plastic_ratio=0.15, variability=0.3),
}


# The realistic world's sand and rocks (Sec. 5, Table 4): Hunt-Crossley with sinkage (a share
# of the penetration stays), whose own damping at the leg's weight, alpha m g, is the paper's
# measured 528 and 281 N s/m (alpha = 5.3 and 2.8 s/m), and whose step-to-step variability
# (log-normal std of k and alpha between steps) gives spreads of the paper's order (23 % and
# 31 % of the mean): sand is compacted step by step; rocks shift and settle under the foot, so
# the stiffness of the stones under it varies by a factor of about 3.7 (std 1.3 of its log).
REALISTIC_GROUNDS: dict[str, Ground] = {
    'rigid': GROUNDS['rigid'],
    'box': _box_ground(joint_side=True),
    'sand': Ground('sand', 'hunt_crossley', stiffness=9.0e3, damping=5.3, exponent=1.5,
                   plastic_ratio=0.3, variability=0.45),
    'rocks': Ground('rocks', 'hunt_crossley', stiffness=1.2e5, damping=2.8, exponent=1.5,
                    plastic_ratio=0.15, variability=1.3),
}
GROUNDS_BY_WORLD = {'ideal': GROUNDS, 'realistic': REALISTIC_GROUNDS}


def ground_named(name: str, world: WorldConfig | str = 'ideal') -> Ground:
    """Return the ground ``name`` of a world ('ideal' or 'realistic'); ConfigError if unknown."""
    w = world_named(world)
    table = GROUNDS_BY_WORLD.get(w.name, REALISTIC_GROUNDS if not w.is_ideal else GROUNDS)
    if name not in table:
        raise ConfigError(f'unknown ground {name!r}, expected one of {", ".join(table)}')
    return table[name]


# The paper's truth (Table 2): the manufacturer's springs in series; on rigid ground the ankle
# spring alone (the SEA is 15 times stiffer and the leg extended, Sec. 5), the box's known
# combined 2,639 N/m; none for sand and rocks.
PAPER_TRUTH_N_PER_M = {'rigid': ANKLE_STIFFNESS, 'box': 2639.0, 'sand': math.nan,
                       'rocks': math.nan}


def paper_truth(ground: str) -> float:
    """Return the paper's theoretical stiffness of a ground (N/m; NaN for sand and rocks)."""
    return PAPER_TRUTH_N_PER_M.get(ground, math.nan)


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
class StepDraw:
    """What the realistic world drew for one step, at its touchdown.

    Attributes:
        t: message time of the tick the step began on, s.
        contact_point: the foot-to-ankle arm relative to its nominal length.
        ground: the chain's ground of the step: (kind, k, damping, exponent, plastic ratio),
            as :class:`~hade_impedance.world.SeriesChain` takes it.
    """

    t: float
    contact_point: float
    ground: tuple[str, float, float, float, float]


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
        steps: the realistic world's draws of each step that began in this run (the first
            run: also the step it starts on), in time order; empty in the ideal world.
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
    steps: tuple['StepDraw', ...] = ()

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
                 seed: int = 0, single_experiment: bool = False,
                 world: WorldConfig | str = IDEAL) -> None:
        self.single_experiment = single_experiment
        self.world = world_named(world)
        if isinstance(ground, str):
            ground = ground_named(ground, self.world)
        self.ground = ground
        self.leg = leg or LegConfig()
        self.rng = np.random.default_rng(seed)
        if not self.world.is_ideal:
            self._init_realistic()
            return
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

    # ---- the realistic world (hade_impedance.world) ---------------------------------------
    def _init_realistic(self) -> None:
        """Draw this run's springs, build the chain and rest it on the ground under m g."""
        lg, w, g = self.leg, self.world, self.ground
        tol = w.spring_tolerance

        # Every draw is made whether its effect is on or not, so that switching one effect
        # off leaves the draws of the others as they were (a like-for-like comparison).
        def drawn(nominal: float) -> float:
            return nominal * (1.0 + tol * float(self.rng.uniform(-1.0, 1.0)))

        self.ankle_true = drawn(lg.ankle_stiffness)
        self.sea_true = drawn(lg.sea_stiffness)
        self.ground_stiffness_true = drawn(g.stiffness) if g.kind == 'kelvin_voigt' else \
            g.stiffness
        params = ChainParams(
            sea_stiffness=self.sea_true,
            sea_damping=lg.sea_damping + w.transmission_viscous_n_s_per_m,
            coulomb_n=w.transmission_coulomb_n, ankle_stiffness=self.ankle_true,
            kappa=w.ankle_stiffening_per_m, foot_weight_n=w.foot_mass_kg * lg.gravity,
            foot_stiffness=w.foot_stiffness, foot_damping=w.foot_damping)
        self._substeps = w.substeps
        self._h = 1.0 / (lg.control_rate_hz * w.substeps)
        self.chain = SeriesChain(params, self._h)
        self.tick = 0
        self.steps: list[StepDraw] = []    # every step's draws, the first at the start
        self._steps_reported = 0
        self._new_realistic_step()
        self._rest()
        self._last_pos = None
        self._was_contact = True
        self._virtual_compliance = 0.0
        self.leg_stiffness_set_point_n_per_m = math.nan   # NaN: the passive leg

    def _rest(self) -> None:
        """Rest the leg, extended, on the ground of the current step under m g."""
        lg, g, ch = self.leg, self.ground, self.chain
        params = ch.c
        weight = lg.mass_kg * lg.gravity
        fg = weight + params.foot_weight_n
        ch.x_sea = weight / params.sea_stiffness
        if params.foot_stiffness > 0.0:
            ch.u_foot = fg / params.foot_stiffness
        if g.kind == 'kelvin_voigt':
            ch.p = fg / ch.ground[1]
        elif g.kind == 'hunt_crossley':
            pe = (fg / ch.ground[1]) ** (1.0 / g.exponent)
            ch.p = pe / (1.0 - g.plastic_ratio)
            ch.p_plastic = ch.p - pe
        u0, _ = ankle_compression(weight, params.ankle_stiffness * ch.ankle_scale, params.kappa)
        self.force = weight
        self.z_ground = 0.0
        self.z = lg.extended_length_m - (ch.x_sea + u0 + ch.u_foot + ch.p)
        self.v = 0.0
        self.length = lg.extended_length_m
        self.length_rate = 0.0
        self._ankle_zero = self._force_reading(weight) / lg.ankle_stiffness \
            if lg.incremental_ankle else 0.0

    def use_step(self, step: 'StepDraw') -> None:
        """Rest on the ground ``step`` drew (its contact point and ground), realistic world."""
        if self.world.is_ideal:
            raise ConfigError('the step draws belong to a realistic world')
        self._contact_point = step.contact_point
        self.chain.ankle_scale = 1.0 / (step.contact_point * step.contact_point)
        self.chain.ground = step.ground
        self.chain.p = self.chain.p_plastic = 0.0
        self._rest()

    def set_leg_stiffness(self, stiffness_n_per_m: float | None) -> None:
        """Make the leg a spring of ``stiffness_n_per_m`` (the gait adapter's set-point, N/m).

        The leg's motors become an admittance: the leg length command shortens by
        ``F (1/k_set - 1/K_s)`` under the foot force F the leg measures, so that the passive
        ankle spring (nominal K_s) and the commanded compliance together make a leg of
        ``k_set`` in series with the ground (eq. 19 of the HADE paper: the total leg-ground
        stiffness is held by the leg). ``None`` restores the passive leg. Realistic world only.
        """
        if self.world.is_ideal:
            raise ConfigError('the leg stiffness set-point needs a realistic world')
        if stiffness_n_per_m is None:
            self._virtual_compliance = 0.0
            self.leg_stiffness_set_point_n_per_m = math.nan
            return
        if not (math.isfinite(stiffness_n_per_m) and stiffness_n_per_m > 0.0):
            raise ConfigError(f'leg stiffness set-point must be finite and > 0 N/m, got '
                              f'{stiffness_n_per_m}')
        self._virtual_compliance = 1.0 / stiffness_n_per_m - 1.0 / self.leg.ankle_stiffness
        self.leg_stiffness_set_point_n_per_m = stiffness_n_per_m

    def _new_realistic_step(self) -> None:
        """Draw the step's contact point and ground (a new touchdown)."""
        w, g, ch = self.world, self.ground, self.chain
        s = float(np.exp(w.contact_point_std * self.rng.normal()))   # drawn even at std 0
        self._contact_point = s
        ch.ankle_scale = 1.0 / (s * s)
        if g.kind == 'rigid':
            ch.ground = ('rigid', math.inf, 0.0, 1.0, 0.0)
        elif g.kind == 'kelvin_voigt':
            ch.ground = ('kelvin_voigt', self.ground_stiffness_true, g.damping, 1.0, 0.0)
        else:
            k, b = g.stiffness, g.damping
            if g.variability > 0.0:
                k *= float(np.exp(self.rng.normal(0.0, g.variability)))
                b *= float(np.exp(self.rng.normal(0.0, g.variability)))
            ch.ground = ('hunt_crossley', k, b, g.exponent, g.plastic_ratio)
        self.steps.append(StepDraw(self.tick / self.leg.control_rate_hz, s, ch.ground))

    def _force_reading(self, f: float) -> float:
        """Return the force computed from the ankle spring (nominal K_s, nominal arm), N."""
        return f * self._contact_point * self.leg.ankle_stiffness / self.ankle_true

    def _step_body(self, f: float, h: float) -> None:
        """Advance the body (height z, m; velocity v, m/s) by one substep of h s.

        The leg pushes with f (N) and the end stop below stop_height_m pushes back as a
        one-sided spring-damper; semi-implicit Euler.
        """
        lg = self.leg
        m = lg.mass_kg
        zs = lg.stop_height_m
        f_stop = 0.0
        if self.z < zs:
            f_stop = lg.stop_stiffness * (zs - self.z) - lg.stop_damping * self.v
            if f_stop < 0.0:
                f_stop = 0.0
        self.v += h * (f + f_stop - m * lg.gravity) / m
        self.z += h * self.v

    def _run_realistic(self, n_ticks: int) -> SimulationResult:
        lg, w, ch = self.leg, self.world, self.chain
        out_t = np.empty(n_ticks)
        pos = np.empty((n_ticks, 4))
        cmd = np.empty((n_ticks, 4))
        true_f = np.empty(n_ticks)
        true_d = np.empty(n_ticks)
        contact = np.zeros(n_ticks, dtype=bool)
        k_step = np.empty(n_ticks)
        sea_sum = np.empty(n_ticks)
        dt_tick = 1.0 / lg.control_rate_hz
        h = self._h
        wn = 2.0 * math.pi * w.motor_bandwidth_hz
        zeta = w.motor_damping_ratio
        foot_w = ch.c.foot_weight_n
        f = self.force
        delta = 0.0
        length_cmd = self.length
        for i in range(n_ticks):
            t = self.tick * dt_tick
            for sub in range(self._substeps):
                length_cmd = self.leg_command(t + sub * h)
                if self._virtual_compliance != 0.0 and f > 0.0:
                    length_cmd -= self._virtual_compliance * self._force_reading(f)
                if wn > 0.0:
                    # The motors' position loop: a second-order follower of the command.
                    acc = wn * wn * (length_cmd - self.length) - 2.0 * zeta * wn * self.length_rate
                    self.length_rate += h * acc
                    self.length += h * self.length_rate
                else:
                    self.length = length_cmd
                delta = self.length - (self.z - self.z_ground)
                f = ch.solve(delta)
                self._step_body(f, h)
            self.force = f
            in_c = f + foot_w > 1e-9
            if in_c and not self._was_contact:
                self._new_realistic_step()
            self._was_contact = in_c
            # The joint encoders read the joints, the SEAs' output side (Sec. 3: "incremental
            # encoders are used to measure the position of each joint"): the motor's position
            # less the SEA spring's deflection, so the SEAs are above the measured chain.
            q = self.length - ch.x_sea - lg.base_length_m
            q_cmd = length_cmd - lg.base_length_m
            out_t[i] = t
            pos[i, 0] = self.z
            pos[i, 1] = q
            pos[i, 2] = q
            pos[i, 3] = self._force_reading(f) / lg.ankle_stiffness - self._ankle_zero
            cmd[i] = (math.nan, q_cmd, q_cmd, math.nan)
            true_f[i] = f + foot_w if in_c else 0.0
            true_d[i] = delta - ch.x_sea
            contact[i] = in_c
            k_step[i] = ch.ground[1] if self.ground.kind == 'hunt_crossley' else math.nan
            sea_sum[i] = ch.x_sea * lg.sea_stiffness
            self.tick += 1
        result = self._measure(n_ticks, out_t, pos, cmd, true_f, true_d, contact, k_step,
                               sea_sum)
        result = replace(result, steps=tuple(self.steps[self._steps_reported:]))
        self._steps_reported = len(self.steps)
        return result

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
        if not self.world.is_ideal:
            return self._run_realistic(n_ticks)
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
        sea_sum = np.empty(n_ticks)
        for i in range(n_ticks):
            t = self.tick * dt_tick
            for sub in range(lg.substeps):
                ts = t + sub * h
                length = self.leg_command(ts)
                delta = length - (self.z - self.z_ground)
                f = self._chain_force(delta)
                self._step_body(f, h)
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
        return self._measure(n_ticks, out_t, pos, cmd, true_f, true_d, contact, k_step,
                             sea_sum)

    def _measure(self, n_ticks: int, out_t: FloatArray, pos: FloatArray, cmd: FloatArray,
                 true_f: FloatArray, true_d: FloatArray, contact: npt.NDArray[np.bool_],
                 k_step: FloatArray, sea_sum: FloatArray) -> SimulationResult:
        """Add the sensors' noise and quantization to the true tick values."""
        lg = self.leg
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
                        seed: int = 0, world: WorldConfig | str = IDEAL,
                        leg_stiffness_n_per_m: float | None = None) -> SimulationResult:
    """Simulate one experiment of Sec. 4 (rest, then ``cycles`` lift/hold/return/hold).

    ``leg_stiffness_n_per_m``: a leg stiffness set-point (:meth:`HadeLegSimulator.
    set_leg_stiffness`, realistic world only); None: the passive leg.
    """
    sim = HadeLegSimulator(ground, leg, seed, single_experiment=True, world=world)
    if leg_stiffness_n_per_m is not None:
        sim.set_leg_stiffness(leg_stiffness_n_per_m)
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
                       leg: LegConfig | None = None,
                       world: WorldConfig | str = IDEAL) -> RigResult:
    """Simulate the force-square-wave experiment of [4] on one ground (Sec. 4.1, Figs. 5-8).

    A probe of ``probe_mass_kg`` is pressed onto the ground by a force-controlled actuator
    (first-order lag ``actuator_tau_s``) following :func:`force_rig_command`; the contact force
    and the probe position are measured with the encoder resolutions of the HADE leg (1.2 N,
    50.8e-6 m) after sensor noise. The recording stops where the command drops to zero.
    ``world`` picks the ground's parameters (the realistic world's sand is more damped).
    """
    if isinstance(ground, str):
        ground = ground_named(ground, world)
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
           'theoretical_impedance', 'GROUNDS_BY_WORLD', 'PAPER_TRUTH_N_PER_M',
           'REALISTIC_GROUNDS', 'SmallSignalResult', 'StepDraw', 'ground_named', 'paper_truth',
           'small_signal_impedance', 'step_at']


@dataclass(frozen=True)
class SmallSignalResult:
    """The world's effective impedance at rest under m g, by :func:`small_signal_impedance`.

    Attributes:
        stiffness: k of ``F - F0 = k (delta - delta0) + b delta_dot`` fitted by least squares
            over the last periods, N/m.
        damping: b, N*s/m.
    """

    stiffness: float
    damping: float


def step_at(steps: Sequence[StepDraw], t_s: float) -> StepDraw | None:
    """Return the step of ``steps`` that began nearest to ``t_s`` (a contact's touchdown, s)."""
    return min(steps, key=lambda d: abs(d.t - t_s)) if steps else None


def small_signal_impedance(ground: Ground | str, world: WorldConfig | str = 'realistic',
                           leg: LegConfig | None = None, seed: int = 0,
                           amplitude_m: float = 2e-3, frequency_hz: float = 1.0,
                           periods: int = 3, step: StepDraw | None = None) -> SmallSignalResult:
    """Measure the world's combined k and b by a small sinusoidal compression at rest.

    The body is held at its resting height under its weight; the chain's compression is
    ``delta0 + A sin(2 pi f t)``; the true ankle force is fitted by least squares against the
    true compression of the chain below the joints (the ankle, the sole and the ground: what
    the joint-side displacement spans) and its rate over the last ``periods - 1`` periods (the
    first lets the plastic ground and the friction settle). One draw of the run's springs
    (``seed``) and of one step's contact point and ground, or the step ``step`` of an
    experiment of the same seed (:attr:`SimulationResult.steps`), so that a contact's estimate
    is judged against the ground it stood on. Returns the linear impedance the world presents
    at the operating point, the reference the estimates of a nonlinear ground are judged by.
    """
    sim = HadeLegSimulator(ground, leg, seed=seed, world=world)
    if step is not None:
        sim.use_step(step)
    if sim.world.is_ideal:
        k, b = theoretical_impedance(sim.leg, sim.ground)
        if math.isfinite(k):
            return SmallSignalResult(k, b)
        raise ConfigError('the small-signal experiment of a nonlinear ground needs a '
                          'realistic world')
    ch, h = sim.chain, 1.0 / (sim.leg.control_rate_hz * sim.world.substeps)
    delta0 = sim.leg.extended_length_m - sim.z
    n = int(round(periods / frequency_hz / h))
    w = 2.0 * math.pi * frequency_hz
    t = np.arange(1, n + 1) * h
    delta = delta0 + amplitude_m * np.sin(w * t)
    force = np.empty(n)
    measured = np.empty(n)     # the chain below the joints, what the displacement spans
    for i in range(n):
        force[i] = ch.solve(float(delta[i])) + ch.c.foot_weight_n
        measured[i] = delta[i] - ch.x_sea
    keep = t >= 1.0 / frequency_hz
    rate = np.gradient(measured, h)[keep]
    a = np.column_stack([measured[keep] - measured[keep][0], rate,
                         np.ones(int(keep.sum()))])
    coef, *_ = np.linalg.lstsq(a, force[keep], rcond=None)
    return SmallSignalResult(float(coef[0]), float(coef[1]))
