"""Per-step ground impedance of FROG-I's legs: the HADE estimator's k and b as a feature group.

The two seeds fused: HADE's contact model ``F = k delta + b delta_dot`` (HADE paper, eq. 1,
identified in its force form, eq. 9) is fitted per leg and per step window on FROG-I's own
measurements, and its k and b join the force, position error and current groups of the FROG-I
vector (eq. 15) as the group ``impedance`` (names ``impedance_<leg>_stiffness`` in N/m and
``impedance_<leg>_damping`` in N*s/m), weighted in the eq. (19) distance like the others.

- Penetration from leg kinematics: ``d = L_thigh cos(q_hip) + L_shank cos(q_hip - q_knee)``,
  the vertical hip-to-shank-end distance, by :class:`hade_impedance.displacement.PlanarLegModel`
  (FROG-I measures its knee angle between thigh and shank, the other way round from the model's
  relative angles, so the knee angle enters negated); ``delta = d - d(touchdown)`` with the
  touchdown reference taken at the last sample of zero force (at most ``zero_n``) before the
  force rose above ``on_n`` (HADE dates its touchdown back the same way). Body
  motion is not in ``d``: what is identified is the combined impedance of the toe spring, the
  position-controlled joints and the ground, as on HADE (paper, Sec. 4.1).
- Foot force: the FSR reading in newtons.
- Per window: the samples of each leg in contact are averaged in bins of ``bin_s`` (an
  anti-alias boxcar that also averages the encoder quantisation, as HADE's 'mean' resampling),
  ``delta_dot`` is the difference of consecutive bins paired with their midpoints (HADE's way),
  and ``theta = [k, b]`` is the least-squares solution of eq. (9) over the window
  (:func:`hade_impedance.rls.batch_least_squares`, the problem the RLS solves recursively; with
  the forgetting factor 1 the RLS ends at this value). A leg with fewer than ``min_bins``
  contact bins in the window (in the air all along) gets k = b = 0: no contact, no impedance.
"""

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from hade_impedance.displacement import PlanarLegModel
from hade_impedance.rls import batch_least_squares

FloatArray = npt.NDArray[np.float64]

FROG_JOINT_SIGNS: tuple[float, ...] = (1.0, -1.0)
"""FROG-I's hip angle turns as the model's; its knee angle is measured from the thigh backwards."""

IMPEDANCE_STATS: tuple[str, ...] = ('stiffness', 'damping')
"""Per leg: k (N/m) and b (N*s/m) of HADE's eq. (1)."""


def impedance_names(legs: tuple[str, ...]) -> tuple[str, ...]:
    """Return the feature names of the impedance group, leg-major."""
    return tuple(f'impedance_{leg}_{stat}' for leg in legs for stat in IMPEDANCE_STATS)


@dataclass(frozen=True)
class ImpedanceConfig:
    """Settings of the per-step impedance fit.

    Attributes:
        thigh_m: thigh length, m (FROG-I: 0.39).
        shank_m: shank length to the toe's spring, m (FROG-I: 0.39).
        on_n: force above which a foot is in contact, N.
        off_n: force below which it is in the air again, N (< on_n).
        zero_n: force at most which a foot bears nothing, N (the touchdown reference; <= off_n).
        bin_s: resampling bin, s (0.01: 100 Hz).
        min_bins: fewest contact bins of a leg in a window for a fit (>= 3).
    """

    thigh_m: float = 0.39
    shank_m: float = 0.39
    on_n: float = 40.0
    off_n: float = 15.0
    zero_n: float = 5.0
    bin_s: float = 0.01
    min_bins: int = 10

    def __post_init__(self) -> None:
        """Check the lengths, thresholds and bins."""
        for name in ('thigh_m', 'shank_m', 'on_n', 'bin_s'):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise FrogTerrainError(f'impedance {name} must be > 0, got {value}')
        if not np.isfinite(self.off_n) or not 0.0 <= self.off_n < self.on_n:
            raise FrogTerrainError(f'impedance off_n must be in [0, on_n = {self.on_n}) N, got '
                                   f'{self.off_n}')
        if not np.isfinite(self.zero_n) or not 0.0 <= self.zero_n <= self.off_n:
            raise FrogTerrainError(f'impedance zero_n must be in [0, off_n = {self.off_n}] N, '
                                   f'got {self.zero_n}')
        if self.min_bins < 3:
            raise FrogTerrainError(f'impedance min_bins must be >= 3, got {self.min_bins}')

    def leg_model(self, hip: str = 'hip', knee: str = 'knee') -> PlanarLegModel:
        """Return the planar kinematics of one leg (the knee angle enters negated)."""
        return PlanarLegModel(joints=(hip, knee), link_lengths_m=(self.thigh_m, self.shank_m),
                              joint_signs=FROG_JOINT_SIGNS)


def leg_extension(model: PlanarLegModel, hip_rad: FloatArray,
                  knee_rad: FloatArray) -> FloatArray:
    """Return d, m: the vertical hip-to-shank-end distance of FROG-I's joint angles (rad)."""
    return model.evaluate_array(np.column_stack([np.asarray(hip_rad, dtype=np.float64),
                                                 np.asarray(knee_rad, dtype=np.float64)]))


class ImpedanceTracker:
    """Buffer FROG-I's samples and fit each leg's k and b over a step window.

    Feed every sample (:meth:`add_sample`, stamps strictly increasing) and ask for the features
    of a window (:meth:`window_features`) once its last sample is in; samples older than
    ``keep_s`` before the newest are forgotten.
    """

    def __init__(self, n_legs: int, config: ImpedanceConfig | None = None,
                 keep_s: float = 6.0) -> None:
        """Start with no samples, every foot in the air."""
        if n_legs < 1:
            raise FrogTerrainError(f'the impedance tracker needs >= 1 leg, got {n_legs}')
        self.config = config or ImpedanceConfig()
        self._model = self.config.leg_model()
        self._n = n_legs
        self._keep_ns = int(keep_s * 1e9)
        self._stamps: list[int] = []
        self._force: list[FloatArray] = []
        self._delta: list[FloatArray] = []  # NaN where the foot is in the air
        self._contact = np.zeros(n_legs, dtype=bool)
        self._ref = np.zeros(n_legs)
        self._prev_d = np.full(n_legs, np.nan)
        self._zero_d = np.full(n_legs, np.nan)  # d at the last zero-force sample in the air

    def add_sample(self, stamp_ns: int, force_n: npt.ArrayLike, hip_rad: npt.ArrayLike,
                   knee_rad: npt.ArrayLike) -> None:
        """Add one sample: (legs,) foot forces N, hip and knee angles rad."""
        force = np.asarray(force_n, dtype=np.float64).reshape(self._n)
        d = leg_extension(self._model, np.asarray(hip_rad).reshape(self._n),
                          np.asarray(knee_rad).reshape(self._n))
        c = self.config
        start = ~self._contact & (force > c.on_n)
        # The touchdown reference (eq. 1's delta = 0): the last zero-force sample in the air,
        # else the sample before the force rose.
        before = np.where(np.isfinite(self._prev_d), self._prev_d, d)
        self._ref = np.where(start, np.where(np.isfinite(self._zero_d), self._zero_d, before),
                             self._ref)
        ended = self._contact & (force <= c.off_n)
        self._contact = np.where(self._contact, force > c.off_n, start)
        self._zero_d = np.where(ended | start, np.nan, self._zero_d)
        self._zero_d = np.where(~self._contact & (force <= c.zero_n), d, self._zero_d)
        self._prev_d = d
        self._stamps.append(int(stamp_ns))
        self._force.append(force)
        self._delta.append(np.where(self._contact, d - self._ref, np.nan))
        if self._stamps[-1] - self._stamps[0] > 2 * self._keep_ns:
            cut = int(np.searchsorted(np.asarray(self._stamps), self._stamps[-1] - self._keep_ns))
            del self._stamps[:cut], self._force[:cut], self._delta[:cut]

    def window_features(self, first_ns: int, last_ns: int) -> FloatArray:
        """Return (2 legs,) k N/m and b N*s/m of each leg over the samples in [first, last]."""
        stamps = np.asarray(self._stamps, dtype=np.int64)
        lo = int(np.searchsorted(stamps, first_ns, side='left'))
        hi = int(np.searchsorted(stamps, last_ns, side='right'))
        out = np.zeros(2 * self._n)
        if hi - lo < 2:
            return out
        t = (stamps[lo:hi] - stamps[lo]) / 1e9
        force = np.asarray(self._force[lo:hi])
        delta = np.asarray(self._delta[lo:hi])
        for leg in range(self._n):
            out[2 * leg:2 * leg + 2] = fit_impedance(t, force[:, leg], delta[:, leg],
                                                     self.config)
        return out


def fit_impedance(time_s: FloatArray, force_n: FloatArray, delta_m: FloatArray,
                  config: ImpedanceConfig) -> tuple[float, float]:
    """Return (k N/m, b N*s/m) of eq. (1) fitted to one leg's contact samples (NaN delta = air).

    Args:
        time_s: (n,) sample times, s, increasing.
        force_n: (n,) foot force, N.
        delta_m: (n,) penetration from the touchdown, m; NaN while the foot is in the air.
        config: the bin and the fewest bins.

    Returns:
        (0, 0) when the leg has fewer than ``min_bins`` contact bins or the fit is degenerate.
    """
    ok = np.isfinite(delta_m)
    if not ok.any():
        return 0.0, 0.0
    bins = np.floor(time_s[ok] / config.bin_s).astype(np.int64)
    ids, inverse, counts = np.unique(bins, return_inverse=True, return_counts=True)
    if len(ids) < config.min_bins:
        return 0.0, 0.0
    tb = np.bincount(inverse, time_s[ok]) / counts
    fb = np.bincount(inverse, force_n[ok]) / counts
    db = np.bincount(inverse, delta_m[ok]) / counts
    # Midpoint pairing of the bins' difference (HADE's delta_dot), only between adjacent bins.
    adjacent = np.diff(ids) == 1
    v = np.diff(db) / np.diff(tb)
    f_mid = 0.5 * (fb[1:] + fb[:-1])
    d_mid = 0.5 * (db[1:] + db[:-1])
    if adjacent.sum() < config.min_bins - 1:
        return 0.0, 0.0
    phi = np.column_stack([d_mid[adjacent], v[adjacent]])  # eq. (9): F = [delta, delta_dot] th
    theta = batch_least_squares(phi, f_mid[adjacent])
    if not np.isfinite(theta).all():
        return 0.0, 0.0
    return float(theta[0]), float(theta[1])


__all__ = ['IMPEDANCE_STATS', 'ImpedanceConfig', 'ImpedanceTracker', 'fit_impedance',
           'impedance_names', 'leg_extension']
