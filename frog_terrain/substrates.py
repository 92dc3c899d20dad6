"""The five ground substrates of the FROG-I paper, Tab. 1 (ESBR mat and four polystyrene mats)."""

from dataclasses import dataclass

from frog_terrain.errors import FrogTerrainError


@dataclass(frozen=True)
class Substrate:
    """Contact and friction parameters of one substrate (FROG-I paper, Tab. 1).

    Attributes:
        name: label, e.g. 'ESBR', 'PS1'.
        compliance_m_per_n: compliance c of eq. (5); the Hunt-Crossley stiffness is
            ``k = beta / c`` with ``beta = 1`` (n = 1, so k is in N/m).
        hunt_crossley_damping: lambda of eq. (4), N*s/m^2 (with p = n = 1, q = 1).
        mu_kinetic: mu_c of eq. (12), Coulomb (kinetic) coefficient.
        mu_viscous: mu_v of eq. (13), viscous coefficient, N*s/m (delta_v = 1).
        mu_static: mu_s of eq. (24), static coefficient (f_max = mu_s |F_n|).
    """

    name: str
    compliance_m_per_n: float
    hunt_crossley_damping: float
    mu_kinetic: float
    mu_viscous: float
    mu_static: float

    @property
    def stiffness_n_per_m(self) -> float:
        """Return the Hunt-Crossley elastic parameter k = beta / c (eq. 5, beta = 1), N/m."""
        return 1.0 / self.compliance_m_per_n


# Tab. 1 of the FROG-I paper, in the order ESBR -> PS4 (compliance, damping and viscous friction
# increase, kinetic and static friction decrease).
SUBSTRATES: dict[str, Substrate] = {
    s.name: s for s in (
        Substrate('ESBR', 1.111e-5, 2000.0, 0.50, 0.2, 0.80),
        Substrate('PS1', 2.000e-5, 5000.0, 0.30, 1.0, 0.50),
        Substrate('PS2', 2.174e-5, 6000.0, 0.28, 1.1, 0.45),
        Substrate('PS3', 3.333e-5, 8000.0, 0.25, 1.6, 0.40),
        Substrate('PS4', 1.667e-4, 12000.0, 0.16, 10.0, 0.27),
    )
}

SUBSTRATE_NAMES: tuple[str, ...] = tuple(SUBSTRATES)


def get_substrate(name: str) -> Substrate:
    """Return the Tab. 1 substrate called ``name`` (case-sensitive), or raise FrogTerrainError."""
    try:
        return SUBSTRATES[name]
    except KeyError:
        raise FrogTerrainError(
            f'unknown substrate {name!r}; expected one of {", ".join(SUBSTRATE_NAMES)}') from None


__all__ = ['SUBSTRATES', 'SUBSTRATE_NAMES', 'Substrate', 'get_substrate']
