"""FROG-I simulator: a 55 kg quadruped with pitch-pitch legs walking a crawl gait on Tab. 1 ground.

Pure numpy, vectorised over a batch of independent robots so that hundreds of steps simulate in
seconds. The model (see docs/frog_terrain.md for the derivation and every constant):

- body: rigid, 55 kg, with forward position x, height z, pitch and roll (small roll angle);
- legs rf, lf, rh, lh, each a hip and a knee pitch joint (thigh 0.38 m, shank 0.36 m) driven by
  a DC motor under PD position control: ``tau = Kp (q_cmd - q) + Kd (dq_cmd - dq)``, saturated,
  acting on the reflected rotor inertia; the motor current is ``tau / (K_t N)``. The load the
  ground puts on the foot reaches the joints through the Jacobian (``tau_ext = J^T F``), so the
  position errors and currents arise from the dynamics;
- a passive compliant prismatic toe: a 0.3 kg tip on a spring-damper with end stops; the force
  sensing resistor reads the spring force, converted to a voltage by ``fsr.FsrCalibration``;
- foot-ground contact: Hunt-Crossley, eq. (4) with p = n = 1, q = 1 and k = 1 / c (eq. 5);
- tangential friction: eqs. (11)-(14), regularised stick (a stiff bristle holds the foot while the
  external force is below f_max = mu_s |F_N|), slip with Coulomb + viscous + Stribeck terms;
- crawl gait in the order rf, lh, lf, rh (paper, Sec. 4.3) at 0.06 m/s;
- variability: per robot payload and centre-of-mass offset, per contact local ground height and
  local substrate parameters, per step stride and step height; sensor noise on the FSR voltage
  (10-bit ADC), encoders (quantised) and current sensors.

Time integration: semi-implicit Euler at ``substeps`` per sample of the 500 Hz control loop.
"""

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.fsr import FsrCalibration
from frog_terrain.substrates import Substrate, get_substrate

FloatArray = npt.NDArray[np.float64]

LEGS: tuple[str, ...] = ('rf', 'lf', 'rh', 'lh')
"""Leg names, in the column order of every per-leg array."""
JOINTS: tuple[str, ...] = ('hip', 'knee')
"""Joint names of one leg; joint columns are ordered leg-major: rf_hip, rf_knee, lf_hip, ..."""
JOINT_NAMES: tuple[str, ...] = tuple(f'{leg}_{joint}' for leg in LEGS for joint in JOINTS)
GAIT_ORDER: tuple[str, ...] = ('rf', 'lh', 'lf', 'rh')
"""Crawl gait sequence of the paper (Sec. 4.3): right front, left hind, left front, right hind."""

_GRAVITY = 9.81


@dataclass(frozen=True)
class FrogConfig:
    """Physical, control, gait and noise constants of the simulated FROG-I (SI units, rad)."""

    body_mass_kg: float = 55.0
    pitch_inertia_kg_m2: float = 6.0
    roll_inertia_kg_m2: float = 3.0
    hip_x_m: float = 0.45
    hip_y_m: float = 0.30
    thigh_m: float = 0.39
    shank_m: float = 0.39
    toe_length_m: float = 0.03
    toe_mass_kg: float = 0.3
    toe_stiffness_n_per_m: float = 6.0e4
    toe_damping_n_s_per_m: float = 200.0
    attitude_damping_n_m_s: float = 400.0
    toe_stroke_m: float = 0.025
    stop_stiffness_n_per_m: float = 2.0e5
    stop_damping_n_s_per_m: float = 300.0
    rotor_inertia_kg_m2: float = 0.25
    joint_friction_n_m_s: float = 2.0
    kp_n_m_per_rad: float = 1200.0
    kd_n_m_s_per_rad: float = 25.0
    torque_per_amp_n_m: float = 4.0
    current_limit_a: float = 12.0
    nominal_hip_rad: float = float(np.radians(15.0))
    nominal_knee_rad: float = float(np.radians(28.0))
    speed_m_per_s: float = 0.06
    gait_period_s: float = 3.2
    swing_s: float = 0.6
    step_height_m: float = 0.08
    sway_m: float = 0.06
    sample_rate_hz: float = 500.0
    substeps: int = 4
    tangential_stiffness_ratio: float = 0.5
    tangential_damping_n_s_per_m: float = 200.0
    stribeck_velocity_m_per_s: float = 0.01
    # Variability (standard deviations) and sensor noise.
    payload_std_kg: float = 0.5
    com_offset_std_m: float = 0.003
    ground_height_std_m: float = 0.0002
    substrate_variation: float = 0.005
    stride_variation: float = 0.005
    step_height_variation: float = 0.005
    fsr_noise_v: float = 0.02
    fsr_gain_variation: float = 0.01
    encoder_counts_per_rev: int = 16384
    encoder_noise_rad: float = float(np.radians(0.05))
    current_noise_a: float = 0.15
    fsr: FsrCalibration = field(default_factory=FsrCalibration)

    def __post_init__(self) -> None:
        """Check the constants that would make the integration meaningless."""
        positive = ('body_mass_kg', 'thigh_m', 'shank_m', 'toe_mass_kg', 'rotor_inertia_kg_m2',
                    'kp_n_m_per_rad', 'speed_m_per_s', 'gait_period_s', 'swing_s',
                    'sample_rate_hz', 'torque_per_amp_n_m', 'current_limit_a')
        for name in positive:
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise FrogTerrainError(f'simulator {name} must be > 0, got {value}')
        if self.substeps < 1:
            raise FrogTerrainError(f'simulator substeps must be >= 1, got {self.substeps}')
        if not 0.0 < self.swing_s < self.gait_period_s / 2.0:
            raise FrogTerrainError(
                f'swing_s must be in (0, gait_period_s / 2), got {self.swing_s}')

    @property
    def dt_s(self) -> float:
        """Return the sample period of the control loop, s."""
        return 1.0 / self.sample_rate_hz

    @property
    def stride_m(self) -> float:
        """Return the stride length (distance the body moves in one gait period), m."""
        return self.speed_m_per_s * self.gait_period_s


@dataclass(frozen=True)
class FootTrajectory:
    """Gait set-points the simulator applies to each leg from its next lift-off (Sec. 4.3, Fig. 7).

    Attributes:
        hip_initial_rad: hip angle of the stance pose (thigh from the vertical), rad.
        knee_initial_rad: knee angle of the stance pose (between thigh and shank), rad; with
            the hip it places the nominal foot position (the paper's 750 -> 766 mm).
        touchdown_angle_rad: angle from the vertical of the line the foot drops along onto the
            ground (coming from behind), rad: the smaller, the more vertical the landing.
        lift_rate_m_per_s: vertical foot speed at lift-off, m/s.
        drop_rate_m_per_s: vertical foot speed at touchdown, m/s.
        lift_height_m: vertical lift distance of the foot above its stance level, m.

    The lift and drop take ``(pi / 2) h / rate`` each (a quarter sine, so the foot leaves and
    meets the ground at the given rate); when both do not fit in the swing they are shortened
    in proportion (the rates are then higher than asked).
    """

    hip_initial_rad: float
    knee_initial_rad: float
    touchdown_angle_rad: float
    lift_rate_m_per_s: float
    drop_rate_m_per_s: float
    lift_height_m: float

    def __post_init__(self) -> None:
        """Check that the set-points are finite and physically meaningful."""
        for name, value in self.__dict__.items():
            if not np.isfinite(value):
                raise FrogTerrainError(f'foot trajectory {name} must be finite, got {value}')
        for name in ('lift_rate_m_per_s', 'drop_rate_m_per_s', 'lift_height_m'):
            if getattr(self, name) <= 0.0:
                raise FrogTerrainError(f'foot trajectory {name} must be > 0, got '
                                       f'{getattr(self, name)}')
        if not 0.0 <= self.touchdown_angle_rad < np.radians(60.0):
            raise FrogTerrainError('foot trajectory touchdown_angle_rad must be in [0, 60 deg), '
                                   f'got {self.touchdown_angle_rad}')
        if not 0.0 < self.knee_initial_rad < np.pi or abs(self.hip_initial_rad) > np.pi / 2:
            raise FrogTerrainError('foot trajectory initial angles out of range: knee in '
                                   '(0, 180 deg), |hip| <= 90 deg')
        if self.lift_height_m > 0.3:
            raise FrogTerrainError(f'foot trajectory lift_height_m must be <= 0.3 m, got '
                                   f'{self.lift_height_m}')


@dataclass(frozen=True)
class GaitCosts:
    """What a gait cost the simulated robots since the gait started, per robot (B,) each.

    Attributes:
        slip_m_per_step: horizontal sliding of the feet while in contact, m per touchdown.
        sinkage_m: mean over contacts of the deepest ground penetration of the contact, m.
        peak_current_a: largest |motor current| of any joint, A.
        forward_speed_m_per_s: mean forward speed of the body, m/s.
        steps: touchdowns counted.
    """

    slip_m_per_step: FloatArray
    sinkage_m: FloatArray
    peak_current_a: FloatArray
    forward_speed_m_per_s: FloatArray
    steps: npt.NDArray[np.int64]


@dataclass(frozen=True)
class SimSamples:
    """Samples of the 500 Hz control loop for a batch of robots.

    Attributes:
        time_s: (n,) message time of each sample, s.
        position_rad: (n, B, 8) measured joint positions (encoder), columns ``JOINT_NAMES``.
        command_rad: (n, B, 8) commanded joint positions.
        velocity_rad_s: (n, B, 8) measured joint velocities.
        current_a: (n, B, 8) measured motor currents, A.
        force_n: (n, B, 4) toe force read by the FSR and converted to newtons, columns ``LEGS``.
        true_force_n: (n, B, 4) ground normal force (Hunt-Crossley), for checks only.
    """

    time_s: FloatArray
    position_rad: FloatArray
    command_rad: FloatArray
    velocity_rad_s: FloatArray
    current_a: FloatArray
    force_n: FloatArray
    true_force_n: FloatArray


def leg_kinematics(q1: FloatArray, q2: FloatArray, thigh_m: float,
                   shank_m: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return the shank end (x forward, z up) relative to the hip and the 2x2 Jacobian.

    ``q1`` is the hip angle (thigh from the vertical, forward positive) and ``q2`` the knee
    angle (between thigh and shank), as defined in the paper's Sec. 4.3. Shapes broadcast; the
    Jacobian has shape ``q1.shape + (2, 2)`` with rows (x, z) and columns (hip, knee).
    """
    a = q1 - q2
    fx = thigh_m * np.sin(q1) + shank_m * np.sin(a)
    fz = -thigh_m * np.cos(q1) - shank_m * np.cos(a)
    jac = np.empty(np.shape(q1) + (2, 2))
    jac[..., 0, 0] = thigh_m * np.cos(q1) + shank_m * np.cos(a)
    jac[..., 0, 1] = -shank_m * np.cos(a)
    jac[..., 1, 0] = thigh_m * np.sin(q1) + shank_m * np.sin(a)
    jac[..., 1, 1] = -shank_m * np.sin(a)
    return fx, fz, jac


def leg_inverse_kinematics(x: FloatArray, z: FloatArray, thigh_m: float,
                           shank_m: float) -> tuple[FloatArray, FloatArray]:
    """Return (hip, knee) angles, rad, that put the shank end at (x, z) relative to the hip."""
    r2 = x * x + z * z
    cos_knee = np.clip((r2 - thigh_m ** 2 - shank_m ** 2) / (2.0 * thigh_m * shank_m), -1.0, 1.0)
    knee = np.arccos(cos_knee)  # knee >= 0: the shank points backwards of the thigh
    # Direction of the hip-to-foot line from the vertical, then the thigh's offset from it.
    line = np.arctan2(x, -z)
    offset = np.arctan2(shank_m * np.sin(knee), thigh_m + shank_m * np.cos(knee))
    return line + offset, knee


class FrogSimulator:
    """Batch of FROG-I robots walking the crawl gait on one substrate each.

    Usage: ``sim = FrogSimulator(['ESBR', 'PS4'], seed=1)``, then ``sim.run(n)`` returns the next
    ``n`` samples of every robot (state is kept between calls, so a node can stream).
    """

    def __init__(self, substrates: list[str] | tuple[str, ...], seed: int = 0,
                 config: FrogConfig | None = None, standing_s: float = 2.0) -> None:
        """Place every robot standing on its substrate; the gait starts after ``standing_s``."""
        if len(substrates) == 0:
            raise FrogTerrainError('the simulator needs at least one robot (one substrate)')
        if not np.isfinite(standing_s) or standing_s < 0.0:
            raise FrogTerrainError(f'standing_s must be >= 0, got {standing_s}')
        self.config = config or FrogConfig()
        self._rng = np.random.default_rng(seed)
        self.batch = len(substrates)
        self.gait_start_s = float(standing_s)
        self._tick = 0
        cfg = self.config
        b = self.batch
        rng = self._rng
        self._hip_x = np.array([1.0, 1.0, -1.0, -1.0]) * cfg.hip_x_m
        self._hip_y = np.array([-1.0, 1.0, -1.0, 1.0]) * cfg.hip_y_m
        phase = {'rf': 0.0, 'lh': 0.25, 'lf': 0.5, 'rh': 0.75}
        self._phase = np.array([phase[leg] for leg in LEGS])
        # Per robot: payload and centre of mass offset.
        self._mass = cfg.body_mass_kg + rng.normal(0.0, cfg.payload_std_kg, b)
        self._com = rng.normal(0.0, cfg.com_offset_std_m, (b, 2))
        self._fsr_gain = 1.0 + rng.normal(0.0, cfg.fsr_gain_variation, (b, 4))
        self.set_substrates(substrates)
        # Nominal foot position (shank end) in the hip frame, from the paper's initial angles.
        fx0, fz0, _ = leg_kinematics(np.array(cfg.nominal_hip_rad), np.array(cfg.nominal_knee_rad),
                                     cfg.thigh_m, cfg.shank_m)
        self._foot_x0 = float(fx0)
        self._foot_z0 = float(fz0)
        # Applied foot trajectories (set_gait): None keeps the built-in trajectory exactly.
        self._gait_active = False
        self._pending: dict[str, FloatArray] | None = None
        self._leg_x0 = np.full((b, 4), float(fx0))
        self._leg_z0 = np.full((b, 4), float(fz0))
        self._prev_x0 = self._leg_x0.copy()
        self._prev_z0 = self._leg_z0.copy()
        self._lift_h = np.full((b, 4), cfg.step_height_m)
        self._lift_rate = np.full((b, 4), 0.2)
        self._drop_rate = np.full((b, 4), 0.2)
        self._tan_td = np.full((b, 4), np.tan(cfg.nominal_knee_rad - cfg.nominal_hip_rad))
        # Cost accumulators (costs()): off until set_gait or reset_costs (they cost time).
        self._track_costs = False
        self._jac = np.zeros((b, 4, 2, 2))
        self._slip = np.zeros((b, 4))
        self._sink_now = np.zeros((b, 4))
        self._sink_sum = np.zeros((b, 4))
        self._contacts = np.zeros((b, 4), dtype=np.int64)
        self._peak_current = np.zeros(b)
        self._cost_t0 = 0.0
        self._cost_x0 = np.zeros(b)
        # Per contact variability, redrawn at each lift-off.
        self._stride_factor = np.ones((b, 4))
        self._height_factor = np.ones((b, 4))
        self._ground_z = np.zeros((b, 4))
        self._local_k = np.ones((b, 4))
        self._local_lambda = np.ones((b, 4))
        self._was_swing = np.zeros((b, 4), dtype=bool)
        self._redraw(np.ones((b, 4), dtype=bool))
        self._ground_z[:] = 0.0
        # State. Joints start at the commanded pose; the body at the height where the toes touch.
        q1c, q2c, _, _, _ = self._commands(0.0)
        self.q1 = q1c.copy()
        self.q2 = q2c.copy()
        self.dq1 = np.zeros((b, 4))
        self.dq2 = np.zeros((b, 4))
        # Static load of a quarter of the weight on each foot: toe compression s0 and ground
        # penetration x0 (Hunt-Crossley at rest, eq. 4); the shank end sits at x0 + s0 below.
        load = self._mass[:, None] * _GRAVITY / 4.0 * np.ones((1, 4))
        x0 = load / (self._k[:, None] * self._local_k)
        s0 = load / cfg.toe_stiffness_n_per_m
        self.z = (-self._foot_z0 + cfg.toe_length_m) - (x0 + s0).mean(axis=1)
        self.vz = np.zeros(b)
        self.x = np.zeros(b)
        self.vx = np.zeros(b)
        self.pitch = np.zeros(b)
        self.dpitch = np.zeros(b)
        self.roll = np.zeros(b)
        self.droll = np.zeros(b)
        xse, _, _, _ = self._shank_end()
        self.tip_z = -x0
        self.tip_vz = np.zeros((b, 4))
        self.stuck = np.zeros((b, 4), dtype=bool)
        self.anchor = xse.copy()

    @property
    def time_s(self) -> float:
        """Return the message time of the next sample, s."""
        return self._tick * self.config.dt_s

    def set_gait(self, gait: FootTrajectory | list[FootTrajectory]) -> None:
        """Apply a foot trajectory (one for all, or one per robot) from each leg's next lift-off.

        The pose change (initial angles) is blended over that swing.
        """
        gaits = gait if isinstance(gait, list) else [gait] * self.batch
        if len(gaits) != self.batch:
            raise FrogTerrainError(f'expected {self.batch} foot trajectories, got {len(gaits)}')
        cfg = self.config
        x0, z0, _ = leg_kinematics(np.array([g.hip_initial_rad for g in gaits]),
                                   np.array([g.knee_initial_rad for g in gaits]),
                                   cfg.thigh_m, cfg.shank_m)
        self._pending = {
            'x0': x0[:, None], 'z0': z0[:, None],
            'h': np.array([g.lift_height_m for g in gaits])[:, None],
            'lr': np.array([g.lift_rate_m_per_s for g in gaits])[:, None],
            'dr': np.array([g.drop_rate_m_per_s for g in gaits])[:, None],
            'tan': np.tan(np.array([g.touchdown_angle_rad for g in gaits]))[:, None]}
        # Legs not yet lifted keep the built-in pose until their lift-off.
        self._gait_active = True
        self._track_costs = True

    def _take_pending(self, mask: npt.NDArray[np.bool_]) -> None:
        """Give the legs in ``mask`` (they just lifted off) the pending foot trajectory."""
        pending = self._pending
        if pending is None:
            return
        self._prev_x0 = np.where(mask, self._leg_x0, self._prev_x0)
        self._prev_z0 = np.where(mask, self._leg_z0, self._prev_z0)
        self._leg_x0 = np.where(mask, pending['x0'], self._leg_x0)
        self._leg_z0 = np.where(mask, pending['z0'], self._leg_z0)
        self._lift_h = np.where(mask, pending['h'], self._lift_h)
        self._lift_rate = np.where(mask, pending['lr'], self._lift_rate)
        self._drop_rate = np.where(mask, pending['dr'], self._drop_rate)
        self._tan_td = np.where(mask, pending['tan'], self._tan_td)

    def reset_costs(self) -> None:
        """Start counting the gait costs afresh from the next sample (e.g. after a transient)."""
        self._track_costs = True
        self._slip[:] = 0.0
        self._sink_sum[:] = 0.0
        self._contacts[:] = 0
        self._peak_current[:] = 0.0
        self._cost_t0 = self.time_s
        self._cost_x0 = self.x.copy()

    def costs(self) -> GaitCosts:
        """Return the gait costs per robot since ``set_gait`` or the last ``reset_costs``.

        Costs are counted only from one of those calls on (zero before): counting them costs
        simulation time that a plain walk does not need.
        """
        steps = self._contacts.sum(axis=1)
        elapsed = max(self.time_s - self._cost_t0, 1e-9)
        with np.errstate(invalid='ignore', divide='ignore'):
            slip = self._slip.sum(axis=1) / np.maximum(steps, 1)
            sink = self._sink_sum.sum(axis=1) / np.maximum(steps, 1)
        return GaitCosts(slip, sink, self._peak_current.copy(),
                         (self.x - self._cost_x0) / elapsed, steps)

    def _applied_targets(self, t: float, swing: npt.NDArray[np.bool_], p: FloatArray,
                         sigma: float, stride: FloatArray, sway: float
                         ) -> tuple[FloatArray, FloatArray]:
        """Return the foot targets x, z (B, 4) of the applied foot trajectories at time t."""
        cfg = self.config
        t_sw = cfg.swing_s
        tau = np.clip(p / sigma, 0.0, 1.0) * t_sw
        z_end = self._leg_z0
        z_top = np.maximum(self._prev_z0, z_end) + self._lift_h
        t_l = 0.5 * np.pi * (z_top - self._prev_z0) / self._lift_rate
        t_d = 0.5 * np.pi * self._lift_h / self._drop_rate
        scale = np.minimum(1.0, 0.9 * t_sw / (t_l + t_d))
        t_l = t_l * scale
        t_d = t_d * scale
        lift = self._prev_z0 + (z_top - self._prev_z0) * np.sin(
            0.5 * np.pi * np.clip(tau / t_l, 0.0, 1.0))
        drop = z_end + self._lift_h * np.sin(0.5 * np.pi * np.clip((t_sw - tau) / t_d, 0.0, 1.0))
        z_sw = np.where(tau < t_sw - t_d, lift, drop)
        # Horizontal: a cycloid from the lift-off point to the top of the drop line, then down
        # the line at the touchdown angle onto the landing point.
        x_land = self._leg_x0 + stride / 2.0
        x_start = self._prev_x0 - stride / 2.0
        x_top = x_land - self._tan_td * self._lift_h
        u = np.clip(tau / (t_sw - t_d), 0.0, 1.0)
        two_pi = 2.0 * np.pi
        x_move = x_start + (x_top - x_start) * (u - np.sin(two_pi * u) / two_pi)
        x_drop = x_land - self._tan_td * (drop - z_end)
        x_sw = np.where(tau < t_sw - t_d, x_move, x_drop)
        s_st = np.clip((p - sigma) / (1.0 - sigma), 0.0, 1.0)
        x_st = np.where(p < sigma, self._leg_x0 - stride / 2.0,
                        self._leg_x0 + stride / 2.0 - stride * s_st)
        x = np.where(swing, x_sw, x_st) + sway
        z = np.where(swing, z_sw, self._leg_z0)
        # A pose that would stretch the leg straight (a straight-legged stance pose with a long
        # stride) is held at 99 % of the leg's reach: the knee never locks (singular Jacobian).
        reach = 0.99 * (cfg.thigh_m + cfg.shank_m)
        shrink = np.minimum(1.0, reach / np.maximum(np.hypot(x, z), 1e-9))
        return x * shrink, z * shrink

    def set_substrates(self, substrates: list[str] | tuple[str, ...]) -> None:
        """Put each robot of the batch on the named Tab. 1 substrate (from the next sample on)."""
        if len(substrates) != self.batch:
            raise FrogTerrainError(
                f'expected {self.batch} substrate names (one per robot), got {len(substrates)}')
        subs: list[Substrate] = [get_substrate(name) for name in substrates]
        self.substrates = tuple(s.name for s in subs)
        self._k = np.array([s.stiffness_n_per_m for s in subs])
        self._lam = np.array([s.hunt_crossley_damping for s in subs])
        self._mu_c = np.array([s.mu_kinetic for s in subs])
        self._mu_v = np.array([s.mu_viscous for s in subs])
        self._mu_s = np.array([s.mu_static for s in subs])

    def _redraw(self, mask: npt.NDArray[np.bool_]) -> None:
        """Draw new per-contact variability for the legs in ``mask`` (at lift-off)."""
        cfg = self.config
        rng = self._rng
        shape = mask.shape
        self._stride_factor = np.where(
            mask, 1.0 + rng.normal(0.0, cfg.stride_variation, shape), self._stride_factor)
        self._height_factor = np.where(
            mask, 1.0 + rng.normal(0.0, cfg.step_height_variation, shape), self._height_factor)
        self._ground_z = np.where(
            mask, rng.normal(0.0, cfg.ground_height_std_m, shape), self._ground_z)
        self._local_k = np.where(
            mask, np.exp(rng.normal(0.0, cfg.substrate_variation, shape)), self._local_k)
        self._local_lambda = np.where(
            mask, np.exp(rng.normal(0.0, cfg.substrate_variation, shape)), self._local_lambda)

    def _commands(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                           npt.NDArray[np.bool_]]:
        """Return commanded hip, knee angles and rates (B, 4) and the swing mask at time t."""
        cfg = self.config
        sigma = cfg.swing_s / cfg.gait_period_s
        tg = max(t - self.gait_start_s, 0.0)
        p = np.mod(tg / cfg.gait_period_s - self._phase, 1.0)
        p = np.broadcast_to(p, (self.batch, 4))
        swing = p < sigma
        stride = cfg.stride_m * self._stride_factor
        height = cfg.step_height_m * self._height_factor
        s_sw = np.clip(p / sigma, 0.0, 1.0)
        s_st = np.clip((p - sigma) / (1.0 - sigma), 0.0, 1.0)
        two_pi = 2.0 * np.pi
        # Swing: cycloid forward, raised-cosine lift; stance: straight back at the body speed.
        x_sw = self._foot_x0 - stride / 2.0 + stride * (s_sw - np.sin(two_pi * s_sw) / two_pi)
        z_sw = self._foot_z0 + height * 0.5 * (1.0 - np.cos(two_pi * s_sw))
        x_st = np.where(p < sigma, self._foot_x0 - stride / 2.0,
                        self._foot_x0 + stride / 2.0 - stride * s_st)
        gait_on = t >= self.gait_start_s
        # Fore-aft body sway: the body moves back while a front leg swings and forward while a
        # hind leg swings, so that the centre of mass lies inside the support triangle (without
        # it a crawl gait's centre of mass sits on the diagonal of the two other legs).
        # The sway fades in during the last half period of standing, before the first swing.
        ts = t - self.gait_start_s
        arg = 4.0 * np.pi * (ts / cfg.gait_period_s - sigma / 2.0)
        ramp = float(np.clip(ts / (0.5 * cfg.gait_period_s) + 1.0, 0.0, 1.0))
        sway = cfg.sway_m * ramp * np.cos(arg)
        dsway = -cfg.sway_m * ramp * np.sin(arg) * 4.0 * np.pi / cfg.gait_period_s
        x_sw = x_sw + sway
        x_st = x_st + sway
        # Before the gait starts every foot holds its position of the gait's first sample.
        swing = swing & gait_on
        if self._gait_active:
            # Applied foot trajectories: velocities by a central difference of the targets.
            x, z = self._applied_targets(t, swing, p, sigma, stride, sway)
            eps = 1e-4
            ts2 = t + eps - self.gait_start_s
            p2 = np.broadcast_to(np.mod(max(ts2, 0.0) / cfg.gait_period_s - self._phase, 1.0),
                                 (self.batch, 4))
            arg2 = 4.0 * np.pi * (ts2 / cfg.gait_period_s - sigma / 2.0)
            ramp2 = float(np.clip(ts2 / (0.5 * cfg.gait_period_s) + 1.0, 0.0, 1.0))
            x2, z2 = self._applied_targets(t + eps, swing, p2, sigma, stride,
                                           cfg.sway_m * ramp2 * np.cos(arg2))
            # A phase wrap between t and t + eps (start of a swing) would fake a jump.
            wrap = np.abs(p2 - p) > 0.5
            dx = np.where(wrap, 0.0, (x2 - x) / eps)
            dz = np.where(wrap, 0.0, (z2 - z) / eps)
        else:
            x = np.where(swing, x_sw, x_st)
            z = np.where(swing, z_sw, self._foot_z0)
            dsw = 1.0 / (sigma * cfg.gait_period_s)
            dst = 1.0 / ((1.0 - sigma) * cfg.gait_period_s)
            dx = np.where(swing, stride * (1.0 - np.cos(two_pi * s_sw)) * dsw,
                          -stride * dst) + dsway
            dz = np.where(swing, height * np.pi * np.sin(two_pi * s_sw) * dsw, 0.0)
        if not gait_on:
            dx = dx * 0.0
            dz = dz * 0.0
        q1, q2 = leg_inverse_kinematics(x, z, cfg.thigh_m, cfg.shank_m)
        _, _, jac = leg_kinematics(q1, q2, cfg.thigh_m, cfg.shank_m)
        det = jac[..., 0, 0] * jac[..., 1, 1] - jac[..., 0, 1] * jac[..., 1, 0]
        dq1 = (jac[..., 1, 1] * dx - jac[..., 0, 1] * dz) / det
        dq2 = (-jac[..., 1, 0] * dx + jac[..., 0, 0] * dz) / det
        return q1, q2, dq1, dq2, swing

    def _shank_end(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Return the shank ends' world x, z and velocities vx, vz, each (B, 4)."""
        cfg = self.config
        fx, fz, jac = leg_kinematics(self.q1, self.q2, cfg.thigh_m, cfg.shank_m)
        c = np.cos(self.pitch)[:, None]
        s = np.sin(self.pitch)[:, None]
        rx = self._hip_x[None, :] - self._com[:, :1]
        ry = self._hip_y[None, :] - self._com[:, 1:]
        # Pitch rotates (x, z) from x towards z (nose up positive); roll lifts the left side.
        hx = self.x[:, None] + rx * c
        hz = self.z[:, None] + rx * s + ry * self.roll[:, None]
        wx = fx * c - fz * s
        wz = fx * s + fz * c
        lvx = jac[..., 0, 0] * self.dq1 + jac[..., 0, 1] * self.dq2
        lvz = jac[..., 1, 0] * self.dq1 + jac[..., 1, 1] * self.dq2
        w = self.dpitch[:, None]
        vx = self.vx[:, None] - rx * s * w + lvx * c - lvz * s - wz * w
        vz = self.vz[:, None] + rx * c * w + ry * self.droll[:, None] + lvx * s + lvz * c + wx * w
        self._jac = jac  # the legs' Jacobian at this state, reused by _substep
        return hx + wx, hz + wz, vx, vz

    def _substep(self, dt: float, q1c: FloatArray, q2c: FloatArray, dq1c: FloatArray,
                 dq2c: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Advance the batch by dt; return the motor torques and the toe, ground forces."""
        cfg = self.config
        xse, zse, vxse, vzse = self._shank_end()
        # Toe: compression s of the spring between the shank end and the tip (eq. of Fig. 3b).
        comp = self.tip_z - (zse - cfg.toe_length_m)
        dcomp = self.tip_vz - vzse
        spring = np.where(
            comp > 0.0, cfg.toe_stiffness_n_per_m * comp + cfg.toe_damping_n_s_per_m * dcomp,
            cfg.stop_stiffness_n_per_m * comp + cfg.stop_damping_n_s_per_m * dcomp)
        over = comp - cfg.toe_stroke_m
        spring = spring + np.where(over > 0.0, cfg.stop_stiffness_n_per_m * over, 0.0)
        # Ground: Hunt-Crossley, eq. (4) with p = n = 1, q = 1: F = lambda x dx + k x, x >= 0.
        pen = self._ground_z - self.tip_z
        dpen = -self.tip_vz
        k = self._k[:, None] * self._local_k
        lam = self._lam[:, None] * self._local_lambda
        contact = pen > 0.0
        normal = np.where(contact, np.maximum(lam * pen * dpen + k * pen, 0.0), 0.0)
        # Friction, eqs. (11)-(14), at the tip (which moves horizontally with the shank end).
        # Elasto-plastic form of eq. (11): a stiff tangential "bristle" anchored where the foot
        # landed holds it (friction = the external force f_e) while |f_e| stays under the
        # limit; beyond it the friction is the sliding law and the anchor follows the foot.
        # The limit is f_max = mu_s |F_N| at rest (eq. 24) and falls with the speed through the
        # Stribeck term towards Coulomb + viscous (eqs. 12-14), so friction is continuous in
        # the state and a tiny perturbation cannot flip a foot between sticking and slipping.
        touch = contact & ~self._in_contact_prev
        self.anchor = np.where(touch | ~contact, xse, self.anchor)
        kt = cfg.tangential_stiffness_ratio * k
        bt = cfg.tangential_damping_n_s_per_m
        v = vxse
        f_ext = -kt * (xse - self.anchor) - bt * v
        f_max = self._mu_s[:, None] * normal  # eq. (24)
        coulomb = self._mu_c[:, None] * normal  # eq. (12)
        viscous = self._mu_v[:, None] * np.abs(v)  # eq. (13), delta_v = 1
        # eq. (14): the Stribeck term decays from f_max - f_c at rest as |v| grows (the printed
        # exponent's sign is taken so that it decays), delta_str = 2.
        stribeck = (f_max - coulomb) * np.exp(-(v / cfg.stribeck_velocity_m_per_s) ** 2)
        limit = coulomb + viscous + stribeck
        sticking = np.abs(f_ext) <= limit
        friction = np.where(sticking, f_ext, np.sign(f_ext) * limit)
        friction = np.where(contact, friction, 0.0)
        self.anchor = np.where(contact & ~sticking,
                               xse + (friction + bt * v) / np.maximum(kt, 1.0), self.anchor)
        self.stuck = contact & sticking
        if self._track_costs:
            # Gait costs: sliding distance in contact; deepest penetration of each contact.
            self._slip += dt * np.abs(v) * (contact & ~sticking)
            self._sink_now = np.where(contact, np.maximum(self._sink_now, pen), self._sink_now)
            ended = self._in_contact_prev & ~contact
            self._sink_sum += np.where(ended, self._sink_now, 0.0)
            self._contacts += (contact & ~self._in_contact_prev)
            self._sink_now = np.where(ended, 0.0, self._sink_now)
        self._in_contact_prev = contact
        # Forces on the shank end (world): toe spring up, friction horizontal.
        fzw = spring
        fxw = friction
        c = np.cos(self.pitch)[:, None]
        s = np.sin(self.pitch)[:, None]
        fxb = fxw * c + fzw * s
        fzb = -fxw * s + fzw * c
        jac = self._jac  # of the same joint state: _shank_end computed it above
        tau_ext1 = jac[..., 0, 0] * fxb + jac[..., 1, 0] * fzb
        tau_ext2 = jac[..., 0, 1] * fxb + jac[..., 1, 1] * fzb
        tau_lim = cfg.current_limit_a * cfg.torque_per_amp_n_m
        tau1 = np.clip(cfg.kp_n_m_per_rad * (q1c - self.q1)
                       + cfg.kd_n_m_s_per_rad * (dq1c - self.dq1), -tau_lim, tau_lim)
        tau2 = np.clip(cfg.kp_n_m_per_rad * (q2c - self.q2)
                       + cfg.kd_n_m_s_per_rad * (dq2c - self.dq2), -tau_lim, tau_lim)
        ddq1 = (tau1 + tau_ext1 - cfg.joint_friction_n_m_s * self.dq1) / cfg.rotor_inertia_kg_m2
        ddq2 = (tau2 + tau_ext2 - cfg.joint_friction_n_m_s * self.dq2) / cfg.rotor_inertia_kg_m2
        # Body: the legs are massless, so each leg's force acts on the body at its shank end.
        rx = xse - (self.x[:, None] + self._com[:, :1] * c)
        rz = zse - self.z[:, None]
        ry = self._hip_y[None, :] - self._com[:, 1:]
        ax = fxw.sum(axis=1) / self._mass
        az = fzw.sum(axis=1) / self._mass - _GRAVITY
        # The attitude stabiliser (gyroscope feedback onto the stance legs, lumped) damps the
        # body's pitch and roll rates.
        apitch = ((rx * fzw - rz * fxw).sum(axis=1)
                  - cfg.attitude_damping_n_m_s * self.dpitch) / cfg.pitch_inertia_kg_m2
        aroll = ((ry * fzw).sum(axis=1)
                 - cfg.attitude_damping_n_m_s * self.droll) / cfg.roll_inertia_kg_m2
        atip = (normal + friction * 0.0 - spring) / cfg.toe_mass_kg - _GRAVITY
        # Semi-implicit Euler: velocities first, then positions with the new velocities.
        self.dq1 += dt * ddq1
        self.dq2 += dt * ddq2
        self.q1 += dt * self.dq1
        self.q2 += dt * self.dq2
        self.vx += dt * ax
        self.vz += dt * az
        self.dpitch += dt * apitch
        self.droll += dt * aroll
        self.x += dt * self.vx
        self.z += dt * self.vz
        self.pitch += dt * self.dpitch
        self.roll += dt * self.droll
        self.tip_vz += dt * atip
        self.tip_z += dt * self.tip_vz
        return tau1, tau2, spring, normal

    _in_contact_prev: npt.NDArray[np.bool_] = np.zeros((0, 4), dtype=bool)

    def run(self, n_samples: int) -> SimSamples:
        """Simulate the next ``n_samples`` samples of the 500 Hz loop for every robot."""
        if n_samples < 0:
            raise FrogTerrainError(f'n_samples must be >= 0, got {n_samples}')
        cfg = self.config
        b = self.batch
        if self._in_contact_prev.shape != (b, 4):
            self._in_contact_prev = np.zeros((b, 4), dtype=bool)
        out_t = np.empty(n_samples)
        out_q = np.empty((n_samples, b, 8))
        out_c = np.empty((n_samples, b, 8))
        out_v = np.empty((n_samples, b, 8))
        out_i = np.empty((n_samples, b, 8))
        out_f = np.empty((n_samples, b, 4))
        out_g = np.empty((n_samples, b, 4))
        dt = cfg.dt_s / cfg.substeps
        quantum = 2.0 * np.pi / cfg.encoder_counts_per_rev
        rng = self._rng
        for i in range(n_samples):
            t = self._tick * cfg.dt_s
            q1c, q2c, dq1c, dq2c, swing = self._commands(t)
            # New contact variability for the legs that just started their swing.
            started = swing & ~self._was_swing
            if started.any():
                self._redraw(started)
                if self._gait_active:
                    self._take_pending(started)
            self._was_swing = swing
            # Sample (the measurement precedes this tick's control update).
            out_t[i] = t
            q = np.stack([self.q1, self.q2], axis=-1).reshape(b, 8)
            qn = q + rng.normal(0.0, cfg.encoder_noise_rad, q.shape)
            out_q[i] = np.round(qn / quantum) * quantum
            out_c[i] = np.stack([q1c, q2c], axis=-1).reshape(b, 8)
            out_v[i] = np.stack([self.dq1, self.dq2], axis=-1).reshape(b, 8)
            for _ in range(cfg.substeps):
                tau1, tau2, spring, normal = self._substep(dt, q1c, q2c, dq1c, dq2c)
            current = np.stack([tau1, tau2], axis=-1).reshape(b, 8) / cfg.torque_per_amp_n_m
            if self._track_costs:
                self._peak_current = np.maximum(self._peak_current,
                                                np.abs(current).max(axis=1))
            out_i[i] = current + rng.normal(0.0, cfg.current_noise_a, current.shape)
            # FSR: the toe spring's force read as a divider voltage with noise and a 10-bit ADC,
            # converted back to newtons as a driver would (the wrench carries newtons).
            toe_force = np.maximum(spring, 0.0) * self._fsr_gain
            volts = cfg.fsr.volts(toe_force) + rng.normal(0.0, cfg.fsr_noise_v, toe_force.shape)
            lsb = cfg.fsr.supply_v / 1024.0
            volts = np.clip(np.round(volts / lsb) * lsb, 0.0, cfg.fsr.supply_v - lsb)
            out_f[i] = cfg.fsr.newtons(volts)
            out_g[i] = normal
            self._tick += 1
        return SimSamples(out_t, out_q, out_c, out_v, out_i, out_f, out_g)



__all__ = ['FootTrajectory', 'FrogConfig', 'FrogSimulator', 'GAIT_ORDER', 'GaitCosts', 'JOINTS',
           'JOINT_NAMES', 'LEGS', 'SimSamples', 'leg_inverse_kinematics', 'leg_kinematics']
