"""FSR calibration of the FROG-I toe contact sensor: newtons <-> volts (a documented model).

FROG-I reads its toe force with a force-sensing resistor (FSR) in a bleeder (voltage divider)
circuit (paper, Fig. 3b). An FSR's resistance falls roughly inversely with force, R = a / F, so
with a fixed resistor R0 the divider output is ``V = V_s * F / (F + F_half)`` with
``F_half = a / R0``: linear for small forces, saturating towards the supply voltage. The paper
counts samples above 3 V (eq. 16); with the defaults here (V_s = 5 V, F_half = 120 N) 3 V is
180 N, the load of one foot when three feet carry the 55 kg robot.
"""

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class FsrCalibration:
    """Divider model of the FSR: ``V = supply_v * F / (F + half_force_n)``.

    Attributes:
        supply_v: divider supply voltage, V (the asymptote for large forces).
        half_force_n: force at which the output is half the supply, N.
    """

    supply_v: float = 5.0
    half_force_n: float = 120.0

    def __post_init__(self) -> None:
        """Check that both constants are finite and positive."""
        for name in ('supply_v', 'half_force_n'):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise FrogTerrainError(f'FSR calibration {name} must be > 0, got {value}')

    def volts(self, force_n: npt.ArrayLike) -> FloatArray:
        """Return the divider voltage (V) for normal forces (N); negative forces read 0 V."""
        force = np.maximum(np.asarray(force_n, dtype=np.float64), 0.0)
        return self.supply_v * force / (force + self.half_force_n)

    def newtons(self, volts: npt.ArrayLike) -> FloatArray:
        """Return the force (N) for divider voltages (V), the inverse of ``volts``.

        Voltages are clipped to [0, 0.999 * supply_v] so that a saturated reading stays finite.
        """
        v = np.clip(np.asarray(volts, dtype=np.float64), 0.0, 0.999 * self.supply_v)
        return self.half_force_n * v / (self.supply_v - v)


__all__ = ['FsrCalibration']
