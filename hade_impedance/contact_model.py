"""The spring-dashpot contact model of eq. (1) and its three regression forms (eqs. 9-11).

The model is ``F = k*delta + b*delta_dot`` (HADE paper, eq. 1).

=============== ============ ======================== ==================== ==============
form            equation     output y                 regressor phi        theta
=============== ============ ======================== ==================== ==============
'displacement'  (5)-(7),(10) delta                    [-delta_dot, F]      [b/k, 1/k]
'force'         (9)          F                        [delta, delta_dot]   [k, b]
'velocity'      (11)         delta_dot                [F, -delta]          [1/b, k/b]
=============== ============ ======================== ==================== ==============

The default is the displacement form, which Table 1 of the paper shows has the lowest normalized
error. (Eq. 10 as printed has ``-(1/b) delta_dot``; eqs. 5-7 give ``-(b/k) delta_dot``, which is
the algebraically correct rearrangement of eq. 1 and what is used here. Eq. 11 is likewise
taken as ``delta_dot = F/b - (k/b) delta``.)
"""

import math

import numpy as np
import numpy.typing as npt

from hade_impedance.errors import ConfigError

FloatArray = npt.NDArray[np.float64]

FORMS = ('displacement', 'force', 'velocity')
DEFAULT_FORM = 'displacement'


def check_form(form: str) -> str:
    """Return ``form`` if it is one of :data:`FORMS`, else raise ConfigError."""
    if form not in FORMS:
        raise ConfigError(f'model form must be one of {", ".join(FORMS)}, got {form!r}')
    return form


def regression(form: str, force_n: FloatArray, delta_m: FloatArray,
               delta_dot_m_per_s: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Build the regressor and the output of one form (eqs. 5-7, 9, 11).

    Args:
        form: one of :data:`FORMS`.
        force_n: contact force F, N, shape (N,).
        delta_m: combined displacement delta, m, shape (N,).
        delta_dot_m_per_s: its rate, m/s, shape (N,).

    Returns:
        ``(phi, y)`` with phi of shape (N, 2) and y of shape (N,).
    """
    f = np.asarray(force_n, dtype=np.float64)
    d = np.asarray(delta_m, dtype=np.float64)
    v = np.asarray(delta_dot_m_per_s, dtype=np.float64)
    if form == 'displacement':
        return np.column_stack([-v, f]), d
    if form == 'force':
        return np.column_stack([d, v]), f
    if form == 'velocity':
        return np.column_stack([f, -d]), v
    raise ConfigError(f'model form must be one of {", ".join(FORMS)}, got {form!r}')


def regression_row(form: str, force_n: float, delta_m: float,
                   delta_dot_m_per_s: float) -> tuple[float, float, float]:
    """Return ``(phi_1, phi_2, y)`` of one sample (scalar version of :func:`regression`)."""
    if form == 'displacement':
        return -delta_dot_m_per_s, force_n, delta_m
    if form == 'force':
        return delta_m, delta_dot_m_per_s, force_n
    return force_n, -delta_m, delta_dot_m_per_s


def theta_to_kb(form: str, theta: FloatArray | list[float]) -> tuple[float, float]:
    """Return ``(k, b)`` (N/m, N*s/m) from the parameter vector of a form (NaN if undefined)."""
    t1, t2 = float(theta[0]), float(theta[1])
    with np.errstate(all='ignore'):
        if form == 'displacement':     # theta = [b/k, 1/k]
            k = 1.0 / t2 if t2 != 0.0 else math.nan
            return k, t1 * k
        if form == 'force':            # theta = [k, b]
            return t1, t2
        if form == 'velocity':         # theta = [1/b, k/b]
            b = 1.0 / t1 if t1 != 0.0 else math.nan
            return t2 * b, b
    raise ConfigError(f'model form must be one of {", ".join(FORMS)}, got {form!r}')


def kb_to_theta(form: str, stiffness: float, damping: float) -> tuple[float, float]:
    """Return the parameter vector of a form for given k (N/m) and b (N*s/m)."""
    if form == 'displacement':
        return damping / stiffness, 1.0 / stiffness
    if form == 'force':
        return stiffness, damping
    if form == 'velocity':
        return 1.0 / damping, stiffness / damping
    raise ConfigError(f'model form must be one of {", ".join(FORMS)}, got {form!r}')


def kb_std(form: str, theta: FloatArray | list[float],
           theta_cov: FloatArray) -> tuple[float, float]:
    """Return the one-sigma uncertainty of k and b by first-order propagation.

    Args:
        form: the regression form of ``theta``.
        theta: parameter vector, shape (2,).
        theta_cov: its covariance, shape (2, 2) (RLS ``sigma^2 P``).

    Returns:
        ``(std_k, std_b)`` in N/m and N*s/m; NaN when the covariance is unknown.
    """
    t1, t2 = float(theta[0]), float(theta[1])
    cov = np.asarray(theta_cov, dtype=np.float64)
    if cov.shape != (2, 2):
        return math.nan, math.nan
    # Plain floats: called for every provisional estimate, where numpy's per-call cost on 2 x 2
    # arrays was most of the time.
    (c00, c01), (c10, c11) = cov.tolist()
    if not all(math.isfinite(c) for c in (c00, c01, c10, c11)):
        return math.nan, math.nan
    try:
        if form == 'displacement':   # k = 1/t2, b = t1/t2
            jac = ((0.0, -1.0 / t2 ** 2), (1.0 / t2, -t1 / t2 ** 2))
        elif form == 'force':
            jac = ((1.0, 0.0), (0.0, 1.0))
        else:                        # b = 1/t1, k = t2/t1
            jac = ((-t2 / t1 ** 2, 1.0 / t1), (-1.0 / t1 ** 2, 0.0))
        var = [a * (a * c00 + b * c01) + b * (a * c10 + b * c11) for a, b in jac]
    except (ZeroDivisionError, OverflowError):  # a zero or vanishing parameter
        return math.nan, math.nan
    return tuple(math.sqrt(v) if v >= 0.0 and math.isfinite(v) else math.nan
                 for v in var)  # type: ignore[return-value]


def normalized_error(residuals: FloatArray, outputs: FloatArray) -> float:
    """Return the normalized modelling error of eq. (18): sum(E^2) / sum(Y^2) (NaN if Y = 0)."""
    e = np.asarray(residuals, dtype=np.float64)
    y = np.asarray(outputs, dtype=np.float64)
    den = float(np.dot(y, y))
    return float(np.dot(e, e)) / den if den > 0.0 else math.nan


__all__ = ['DEFAULT_FORM', 'FORMS', 'check_form', 'kb_std', 'kb_to_theta', 'normalized_error',
           'regression', 'regression_row', 'theta_to_kb']
