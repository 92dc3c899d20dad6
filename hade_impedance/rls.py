"""Recursive least squares with a forgetting factor (HADE paper, eqs. 2-4).

Two implementations of the same recursion:

- :class:`UdRls`, the paper's choice (Sec. 2.1): the covariance ``P = U D U^T`` is propagated
  through Bierman's U-D factorization (Ljung and Soderstrom 1987), so that ``P`` stays symmetric
  and positive definite in floating point. Plain Python floats, written out for n = 2 (the
  paper's) and as a loop for any n: the parameter vector is tiny, numpy calls would cost more.
- :class:`CovarianceRls`, the plain covariance form of eqs. (3)-(4), for comparison.

Both carry the same guards:

- non-finite regressor or output: the sample is skipped and counted (``'non_finite'``);
- no excitation (``phi^T P phi`` negligible, e.g. the leg at equilibrium with zero regressor):
  skipped and counted (``'unexcited'``);
- covariance windup: forgetting inflates ``P`` along directions the data do not excite (a leg
  held still in contact). Forgetting is applied only while ``trace(P)`` is below
  ``max_covariance_trace`` (default: the trace of the initial covariance), so ``trace(P)``
  never exceeds that bound by more than one forgetting step (a factor 1/lambda);
- loss of positive definiteness (a non-positive or non-finite D element, or P that fails a
  Cholesky test in the covariance form): the covariance is reset to its initial value, the
  estimate kept, and the event counted (``'pd_reset'``).

The residual variance is tracked with the same forgetting so that the parameter covariance
``sigma^2 P`` gives standard deviations of the estimates.
"""

from collections import Counter
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from hade_impedance.errors import ConfigError

FloatArray = npt.NDArray[np.float64]

#: Update results returned by ``update``.
UPDATED = 'updated'
NON_FINITE = 'non_finite'
UNEXCITED = 'unexcited'
PD_RESET = 'pd_reset'


@dataclass(frozen=True)
class RlsConfig:
    """Configuration of a recursive least-squares estimator.

    Attributes:
        n_params: number of parameters n (>= 1).
        forgetting_factor: lambda of eqs. (3)-(4), in (0, 1]; 1 means no forgetting.
        initial_variance: diagonal of the initial covariance P0 (> 0), in (parameter unit)^2 per
            (output unit)^2 of the normalised problem; large means a weak prior.
        initial_theta: initial parameter vector (length n), zeros when empty.
        max_covariance_trace: windup guard: forgetting is suspended while trace(P) exceeds this
            (> 0); ``None`` means ``trace(P0)``.
        min_excitation: a sample is skipped when ``phi^T P phi <= min_excitation`` (>= 0).
    """

    n_params: int = 2
    forgetting_factor: float = 0.996
    initial_variance: float = 1.0
    initial_theta: tuple[float, ...] = ()
    max_covariance_trace: float | None = None
    min_excitation: float = 1e-12

    def __post_init__(self) -> None:
        """Validate the ranges."""
        if self.n_params < 1:
            raise ConfigError(f'n_params must be >= 1, got {self.n_params}')
        lam = self.forgetting_factor
        if not (math.isfinite(lam) and 0.0 < lam <= 1.0):
            raise ConfigError(f'forgetting_factor must be in (0, 1], got {lam}')
        if not (math.isfinite(self.initial_variance) and self.initial_variance > 0.0):
            raise ConfigError(f'initial_variance must be > 0, got {self.initial_variance}')
        if self.initial_theta and len(self.initial_theta) != self.n_params:
            raise ConfigError(f'initial_theta must have n_params={self.n_params} values, '
                              f'got {len(self.initial_theta)}')
        if not all(math.isfinite(v) for v in self.initial_theta):
            raise ConfigError('initial_theta must be finite')
        if self.max_covariance_trace is not None and not (self.max_covariance_trace > 0.0):
            raise ConfigError(
                f'max_covariance_trace must be > 0 or None, got {self.max_covariance_trace}')
        if not (self.min_excitation >= 0.0):
            raise ConfigError(f'min_excitation must be >= 0, got {self.min_excitation}')

    @property
    def theta0(self) -> list[float]:
        """Return the initial parameter vector as a list."""
        return list(self.initial_theta) if self.initial_theta else [0.0] * self.n_params

    @property
    def trace_limit(self) -> float:
        """Return the covariance trace above which forgetting is suspended."""
        if self.max_covariance_trace is not None:
            return self.max_covariance_trace
        return self.initial_variance * self.n_params * (1.0 + 1e-9)


class _RlsBase:
    """State shared by both forms: estimate, residual statistics and counters."""

    def __init__(self, config: RlsConfig) -> None:
        self.config = config
        self.n = config.n_params
        self._lam = config.forgetting_factor
        self._trace_limit = config.trace_limit
        self._min_exc = config.min_excitation
        self.counts: Counter[str] = Counter()
        self.theta: list[float] = config.theta0
        self.sum_sq_residual = 0.0   # exponentially weighted sum of a-posteriori residuals^2
        self.effective_n = 0.0       # exponentially weighted sample count
        self.updates = 0

    def _track_residual(self, post: float) -> None:
        lam = self._lam
        self.sum_sq_residual = lam * self.sum_sq_residual + post * post
        self.effective_n = lam * self.effective_n + 1.0

    def reset(self, theta: list[float] | None = None) -> None:  # pragma: no cover - overridden
        """Reset P to P0 and the estimate to ``theta`` (default: the configured initial one)."""
        raise NotImplementedError

    def residual_variance(self) -> float:
        """Return the estimated output-noise variance (NaN with too few samples)."""
        dof = self.effective_n - self.n
        if dof <= 0.0:
            return math.nan
        return self.sum_sq_residual / dof

    def parameter_covariance(self) -> FloatArray:
        """Return ``sigma^2 P``, the covariance of the estimate (n x n, NaN when unknown)."""
        return self.residual_variance() * self.covariance()

    def covariance(self) -> FloatArray:  # pragma: no cover - overridden
        """Return P (n x n)."""
        raise NotImplementedError

    def theta_array(self) -> FloatArray:
        """Return the current estimate as an array of shape (n,)."""
        return np.array(self.theta, dtype=np.float64)

    def update_many(self, phi: FloatArray, y: FloatArray) -> FloatArray:
        """Run ``update`` over the rows of ``phi`` (N x n) and ``y`` (N,); return theta history.

        Returns:
            Array (N x n) of the estimate after each sample (unchanged on skipped samples).
        """
        phi = np.asarray(phi, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if phi.ndim != 2 or phi.shape[1] != self.n or y.shape != (phi.shape[0],):
            raise ConfigError(f'phi must be (N, {self.n}) and y (N,), got {phi.shape} and '
                              f'{y.shape}')
        out = np.empty_like(phi)
        update = self.update
        for i, (row, yi) in enumerate(zip(phi.tolist(), y.tolist(), strict=True)):
            update(row, yi)
            out[i] = self.theta
        return out

    def update(self, phi: list[float], y: float) -> str:  # pragma: no cover - overridden
        """Update with one sample."""
        raise NotImplementedError


class UdRls(_RlsBase):
    """RLS with forgetting, P propagated as U D U^T by Bierman's algorithm (HADE Sec. 2.1).

    ``update(phi, y)`` takes the regressor (length n, list or array) and the output of one
    sample and returns one of ``'updated'``, ``'non_finite'``, ``'unexcited'``, ``'pd_reset'``.
    """

    def __init__(self, config: RlsConfig | None = None) -> None:
        super().__init__(config or RlsConfig())
        self.reset()

    def reset(self, theta: list[float] | None = None) -> None:
        """Reset P to P0 and the estimate to ``theta`` (default: the configured initial one)."""
        n = self.n
        self._u = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
        self._d = [self.config.initial_variance] * n
        self.theta = list(theta) if theta is not None else self.config.theta0
        self.sum_sq_residual = 0.0
        self.effective_n = 0.0
        self.updates = 0

    def covariance(self) -> FloatArray:
        """Return P = U D U^T (n x n)."""
        if self.n == 2:  # written out, as the update is
            u = self._u[0][1]
            d1, d2 = self._d
            return np.array([[d1 + (u * d2) * u, u * d2], [u * d2, d2]])
        u = np.array(self._u)
        return u @ np.diag(self._d) @ u.T

    def trace(self) -> float:
        """Return the trace of P."""
        n, u, d = self.n, self._u, self._d
        return sum(d[j] * sum(u[i][j] * u[i][j] for i in range(j + 1)) for j in range(n))

    def update(self, phi: list[float], y: float) -> str:
        """Update the estimate with one sample (eqs. 2-4 in U-D form); return the outcome."""
        if self.n == 2:
            return self._update2(phi[0], phi[1], y)
        return self._update_n(list(phi), y)

    def _update2(self, p1: float, p2: float, y: float) -> str:
        """Bierman's update written out for n = 2 (U = [[1, u], [0, 1]], D = diag(d1, d2))."""
        if not (math.isfinite(p1) and math.isfinite(p2) and math.isfinite(y)):
            self.counts[NON_FINITE] += 1
            return NON_FINITE
        u = self._u[0][1]
        d1, d2 = self._d
        if not (d1 > 0.0 and d2 > 0.0):
            self.counts[PD_RESET] += 1
            self.reset(theta=list(self.theta))
            return PD_RESET
        f1 = p1
        f2 = p2 + u * p1            # f = U^T phi
        g1 = d1 * f1
        g2 = d2 * f2                # g = D f
        if f1 * g1 + f2 * g2 <= self._min_exc:   # phi^T P phi
            self.counts[UNEXCITED] += 1
            return UNEXCITED
        # Windup guard: forget only while P is not larger than P0.
        lam = self._lam if d1 + d2 * (1.0 + u * u) < self._trace_limit else 1.0
        b1 = lam + f1 * g1
        d1n = d1 / b1
        b2 = b1 + f2 * g2
        d2n = d2 * b1 / (b2 * lam)
        un = u - g1 * f2 / b1
        k1 = (g1 + u * g2) / b2     # gain L of eq. (3)
        k2 = g2 / b2
        t1, t2 = self.theta
        e = y - (p1 * t1 + p2 * t2)  # a-priori error, eq. (8)
        t1 += k1 * e
        t2 += k2 * e
        if not (d1n > 0.0 and d2n > 0.0 and math.isfinite(d1n + d2n + un + t1 + t2)):
            self.counts[PD_RESET] += 1
            self.reset(theta=[t1, t2] if math.isfinite(t1 + t2) else None)
            return PD_RESET
        self._u[0][1] = un
        self._d[0] = d1n
        self._d[1] = d2n
        self.theta = [t1, t2]
        self.updates += 1
        self.counts[UPDATED] += 1
        self._track_residual(y - (p1 * t1 + p2 * t2))
        return UPDATED

    def _update_n(self, phi: list[float], y: float) -> str:
        """Bierman's U-D measurement update with forgetting for any n."""
        n = self.n
        if len(phi) != n:
            raise ConfigError(f'phi must have {n} values, got {len(phi)}')
        if not (all(math.isfinite(v) for v in phi) and math.isfinite(y)):
            self.counts[NON_FINITE] += 1
            return NON_FINITE
        u, d = self._u, self._d
        if not all(dj > 0.0 for dj in d):
            self.counts[PD_RESET] += 1
            self.reset(theta=list(self.theta))
            return PD_RESET
        f = [phi[j] + sum(u[i][j] * phi[i] for i in range(j)) for j in range(n)]
        g = [d[j] * f[j] for j in range(n)]
        if sum(fj * gj for fj, gj in zip(f, g, strict=True)) <= self._min_exc:
            self.counts[UNEXCITED] += 1
            return UNEXCITED
        lam = self._lam if self.trace() < self._trace_limit else 1.0
        new_u = [row[:] for row in u]
        new_d = d[:]
        v = [0.0] * n                # running unnormalised gain
        beta = lam
        for j in range(n):
            beta_prev = beta
            beta = beta_prev + f[j] * g[j]
            new_d[j] = d[j] * beta_prev / (beta * lam)
            mu = -f[j] / beta_prev
            for i in range(j):
                new_u[i][j] = u[i][j] + v[i] * mu
                v[i] += u[i][j] * g[j]
            v[j] = g[j]
        e = y - sum(p * t for p, t in zip(phi, self.theta, strict=True))
        theta = [t + vi / beta * e for t, vi in zip(self.theta, v, strict=True)]
        if not (all(dj > 0.0 and math.isfinite(dj) for dj in new_d)
                and all(math.isfinite(t) for t in theta)
                and all(math.isfinite(x) for row in new_u for x in row)):
            self.counts[PD_RESET] += 1
            self.reset(theta=theta if all(math.isfinite(t) for t in theta) else None)
            return PD_RESET
        self._u, self._d, self.theta = new_u, new_d, theta
        self.updates += 1
        self.counts[UPDATED] += 1
        self._track_residual(y - sum(p * t for p, t in zip(phi, theta, strict=True)))
        return UPDATED


def _dot(x: list[float], y: list[float]) -> float:
    """Return ``x @ y``: the products summed left to right from 0.0."""
    acc = 0.0
    for xi, yi in zip(x, y, strict=True):
        acc += xi * yi
    return acc


def _is_positive_definite(a: list[list[float]]) -> bool:
    """Return whether the symmetric ``a`` has a Cholesky factor ``L`` (``a = L L^T``).

    The standard column-by-column algorithm (LAPACK's unblocked dpotf2, lower triangle), the
    subtractions in the order of k; it fails at the first pivot that is not > 0 (NaN included).
    """
    n = len(a)
    low = [row[:] for row in a]
    for j in range(n):
        ajj = low[j][j]
        for k in range(j):
            ajj -= low[j][k] * low[j][k]
        if not ajj > 0.0:
            return False
        ajj = math.sqrt(ajj)
        low[j][j] = ajj
        for i in range(j + 1, n):
            s = low[i][j]
            for k in range(j):
                s -= low[i][k] * low[j][k]
            low[i][j] = s / ajj
    return True


class CovarianceRls(_RlsBase):
    """RLS with forgetting in the plain covariance form of eqs. (2)-(4), for comparison.

    The products are plain Python loops in one fixed order (``x @ y`` summed left to right from
    0.0, ``P @ x`` one such dot per row, the column-by-column Cholesky test), so that the result
    does not depend on the BLAS library or the processor.
    """

    def __init__(self, config: RlsConfig | None = None) -> None:
        super().__init__(config or RlsConfig())
        self.reset()

    def reset(self, theta: list[float] | None = None) -> None:
        """Reset P to P0 and the estimate to ``theta`` (default: the configured initial one)."""
        self._p = np.eye(self.n) * self.config.initial_variance
        self.theta = list(theta) if theta is not None else self.config.theta0
        self.sum_sq_residual = 0.0
        self.effective_n = 0.0
        self.updates = 0

    def covariance(self) -> FloatArray:
        """Return P (n x n)."""
        return self._p.copy()

    def trace(self) -> float:
        """Return the trace of P (the diagonal summed left to right from 0.0)."""
        acc = 0.0
        for i, row in enumerate(self._p.tolist()):
            acc += row[i]
        return acc

    def update(self, phi: list[float], y: float) -> str:
        """Update with one sample (eqs. 2-4); return the outcome."""
        x = np.asarray(phi, dtype=np.float64)
        if x.shape != (self.n,):
            raise ConfigError(f'phi must have {self.n} values, got shape {x.shape}')
        if not (np.all(np.isfinite(x)) and math.isfinite(y)):
            self.counts[NON_FINITE] += 1
            return NON_FINITE
        if not np.all(np.diag(self._p) > 0.0):
            self.counts[PD_RESET] += 1
            self.reset(theta=list(self.theta))
            return PD_RESET
        n = self.n
        xs = x.tolist()
        p = self._p.tolist()
        px = [_dot(row, xs) for row in p]                  # P @ x
        s = _dot(xs, px)
        if s <= self._min_exc:
            self.counts[UNEXCITED] += 1
            return UNEXCITED
        lam = self._lam if self.trace() < self._trace_limit else 1.0
        denom = lam + s
        e = y - _dot(xs, self.theta)
        theta = [t + g / denom * e for t, g in zip(self.theta, px, strict=True)]  # eqs. (2)-(3)
        p_new = [[(p[i][j] - px[i] * px[j] / denom) / lam for j in range(n)]
                 for i in range(n)]                         # eq. (4)
        p_new = [[0.5 * (p_new[i][j] + p_new[j][i]) for j in range(n)] for i in range(n)]
        theta_ok = all(math.isfinite(t) for t in theta)
        if not (_is_positive_definite(p_new) and theta_ok):
            self.counts[PD_RESET] += 1
            self.reset(theta=theta if theta_ok else None)
            return PD_RESET
        self._p = np.array(p_new, dtype=np.float64)
        self.theta = theta
        self.updates += 1
        self.counts[UPDATED] += 1
        self._track_residual(y - _dot(xs, theta))
        return UPDATED


def batch_least_squares(phi: FloatArray, y: FloatArray,
                        forgetting_factor: float = 1.0) -> FloatArray:
    """Solve the (exponentially weighted) least-squares problem that RLS solves recursively.

    Minimises ``sum_i lambda^(N-1-i) (y_i - phi_i^T theta)^2`` over the N samples.

    Args:
        phi: regressors, shape (N, n).
        y: outputs, shape (N,).
        forgetting_factor: lambda in (0, 1]; 1 gives ordinary least squares.

    Returns:
        theta, shape (n,).
    """
    phi = np.asarray(phi, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if phi.ndim != 2 or y.shape != (phi.shape[0],):
        raise ConfigError(f'phi must be (N, n) and y (N,), got {phi.shape} and {y.shape}')
    if not 0.0 < forgetting_factor <= 1.0:
        raise ConfigError(f'forgetting_factor must be in (0, 1], got {forgetting_factor}')
    n_samples = phi.shape[0]
    w = np.sqrt(forgetting_factor ** np.arange(n_samples - 1, -1, -1, dtype=np.float64))
    theta, *_ = np.linalg.lstsq(phi * w[:, None], y * w, rcond=None)
    return theta


__all__ = ['NON_FINITE', 'PD_RESET', 'UNEXCITED', 'UPDATED', 'CovarianceRls', 'RlsConfig',
           'UdRls', 'batch_least_squares']
