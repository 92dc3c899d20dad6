"""Recursive least squares with a forgetting factor (HADE paper, eqs. 2-4).

Two implementations of the same recursion:

- :class:`UdRls`, the paper's choice (Sec. 2.1): the covariance ``P = U D U^T`` is propagated
  through Bierman's U-D factorization (Ljung and Soderstrom 1987), so that ``P`` stays symmetric
  and positive definite in floating point. Written out for n = 2 (the paper's), as a loop for
  any n.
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

Compiled kernels
----------------
The updates are numba kernels (``@njit(cache=True)``), the one implementation: the classes'
``update`` calls one kernel per sample, ``update_many`` one kernel per batch, and other compiled
code (the identifier's per-sample loop, :mod:`hade_impedance.identification`) calls them
directly: :func:`ud2_update` (n = 2, written out), :func:`udn_update` (any n),
:func:`cov_update` (covariance form) and :func:`rls_update2` (n = 2, either form, for
compiled callers). A kernel works on three arrays that the object holds: ``cfg`` (float64, the
``C_*`` slots), ``st`` (float64, the ``S_*`` slots: residual sums, theta, D and U, or P) and
``ist`` (int64, the ``I_*`` slots: updates and the counts of each outcome with the order in
which they first occurred, from which ``counts`` is built); the regressor of the general
kernels is in ``work[:n]``. The attributes of the pure-Python version (``theta``,
``sum_sq_residual``, ``effective_n``, ``updates``, ``counts``) are properties over these slots.

Each kernel repeats the floating-point operations of the Python it replaced in the same order
(Python's ``sum`` adds left to right from 0.0). The covariance form's products are plain loops
in one fixed order, the same in the kernel and in the reference (numpy's ``@`` goes to a BLAS
whose result depends on the library and the processor, so it fixes no order): ``x @ y`` is a
left-to-right sum of ``x[i] * y[i]`` from 0.0, ``P @ x`` one such dot per row, ``trace(P)``
the diagonal summed left to right from 0.0, and the positive-definiteness test the standard
column-by-column Cholesky algorithm (:func:`_is_positive_definite`); no fused multiply-adds
(no fastmath). A test checks that these agree with numpy's ``@`` and ``np.linalg.cholesky``
within a relative 1e-9 on a well-conditioned stream.
``test/hade_impedance/test_rls_kernel.py`` checks every kernel against the
pure-Python reference (``test/hade_impedance/reference_rls.py``), bit for bit, on random,
ill-conditioned and non-finite streams, for several n and configurations, per sample and in
batches cut anywhere.
"""

from collections import Counter
from dataclasses import dataclass
import math

from numba import njit
import numpy as np
import numpy.typing as npt

from hade_impedance._slots import slot_property
from hade_impedance.errors import ConfigError

FloatArray = npt.NDArray[np.float64]

#: Update results returned by ``update``.
UPDATED = 'updated'
NON_FINITE = 'non_finite'
UNEXCITED = 'unexcited'
PD_RESET = 'pd_reset'

#: The kernels' outcome codes, indexes into :data:`OUTCOMES`.
R_UPDATED, R_NON_FINITE, R_UNEXCITED, R_PD_RESET = 0, 1, 2, 3
OUTCOMES = (UPDATED, NON_FINITE, UNEXCITED, PD_RESET)

#: Algorithm codes (``kind`` of :func:`rls_update2` and :func:`rls_reset`).
KIND_UD, KIND_COVARIANCE = 0, 1

# cfg slots (float64): lambda, windup trace limit, min excitation, initial variance, then the
# initial theta (n values).
C_LAM, C_TRACE_LIMIT, C_MIN_EXC, C_VAR0, C_THETA0 = 0, 1, 2, 3, 4
# st slots (float64): the weighted residual sum of squares and sample count, theta (n values),
# then D (n, U-D form), then U (U-D form) or P (covariance form), n x n row-major.
S_SUM_SQ, S_EFF_N, S_THETA = 0, 1, 2
# ist slots (int64): updates since the last reset, the count of each outcome, the rank of each
# outcome's first occurrence (the insertion order of ``counts``), the next rank.
I_UPDATES, I_COUNT, I_SIZE = 0, 1, 10   # the counters: a block of count_event


def state_size(n: int) -> int:
    """Return the length of the ``st`` array for n parameters."""
    return S_THETA + 2 * n + n * n


def work_size(n: int) -> int:
    """Return the length of the ``work`` array for n parameters."""
    return 5 * n + 3 * n * n


# The kernels never allocate: numba's reference counting of the caller-held arrays (an atomic
# increment and decrement per array argument of every inner call) is left out (``_nrt=False``).
_KERNEL = {'cache': True, '_nrt': False}


# -- the covariance form's products, in one fixed order --------------------------------------
@njit(**_KERNEL)
def _dot(a, i0, b, j0, n):
    """Return ``x @ y`` of ``x = a[i0:i0 + n]``, ``y = b[j0:j0 + n]``: left to right from 0.0."""
    acc = 0.0
    for k in range(n):
        acc += a[i0 + k] * b[j0 + k]
    return acc


@njit(**_KERNEL)
def _is_positive_definite(a, start, n):
    """Return whether the symmetric ``a[start:start + n * n]`` (row-major) has a Cholesky factor.

    The standard column-by-column algorithm (LAPACK's unblocked dpotf2, lower): column j of L is
    ``L[j, j] = sqrt(a[j, j] - L[j, 0]^2 - ... - L[j, j-1]^2)`` and ``L[i, j] = (a[i, j] -
    L[i, 0] L[j, 0] - ... - L[i, j-1] L[j, j-1]) / L[j, j]`` for i > j, the subtractions in
    that order; it fails at the first ``a[j, j] - ...`` that is not > 0 (NaN included). Works in
    place on the lower triangle.
    """
    for j in range(n):
        ajj = a[start + j * n + j]
        for k in range(j):
            ajj -= a[start + j * n + k] * a[start + j * n + k]
        if not ajj > 0.0:
            return False
        ajj = math.sqrt(ajj)
        a[start + j * n + j] = ajj
        for i in range(j + 1, n):
            s = a[start + i * n + j]
            for k in range(j):
                s -= a[start + i * n + k] * a[start + j * n + k]
            a[start + i * n + j] = s / ajj
    return True


# -- kernels ----------------------------------------------------------------------------------
@njit(**_KERNEL)
def count_event(ist, base, code):
    """Count event ``code`` (0-3) in the block of counters at ``ist[base]``.

    A block: 4 counts, the rank of each one's first count, the next rank (9 slots; the order of
    first occurrences is the insertion order of the Counters, see :func:`counter_of`).
    """
    if ist[base + code] == 0:
        ist[base + 4 + code] = ist[base + 8]
        ist[base + 8] += 1
    ist[base + code] += 1


def counter_of(ist: npt.NDArray[np.int64], base: int, names: tuple[str, ...]) -> Counter[str]:
    """Return the block of counters at ``ist[base]`` as a Counter, in the order of first counts."""
    slots = ist[base:base + 9].tolist()
    seen = sorted((slots[4 + c], c) for c in range(4) if slots[c])
    return Counter({names[c]: slots[c] for _, c in seen})


@njit(**_KERNEL)
def rls_reset(kind, cfg, st, ist, n):
    """Reset P to P0, theta to the configured initial one, the residual sums and updates."""
    m = S_THETA + 2 * n
    if kind == KIND_UD:
        for j in range(n):
            st[S_THETA + n + j] = cfg[C_VAR0]
            for i in range(n):
                st[m + i * n + j] = 1.0 if i == j else 0.0
    else:
        for i in range(n):
            for j in range(n):   # np.eye(n) * initial_variance
                st[m + i * n + j] = (1.0 if i == j else 0.0) * cfg[C_VAR0]
    for j in range(n):
        st[S_THETA + j] = cfg[C_THETA0 + j]
    st[S_SUM_SQ] = 0.0
    st[S_EFF_N] = 0.0
    ist[I_UPDATES] = 0


@njit(**_KERNEL)
def _reset_to(kind, cfg, st, ist, n, work, start):
    """Reset P to P0 with the estimate ``work[start:start + n]``."""
    rls_reset(kind, cfg, st, ist, n)
    for j in range(n):
        st[S_THETA + j] = work[start + j]


@njit(**_KERNEL)
def _reset_keeping_theta(kind, cfg, st, ist, work, n):
    """Reset P to P0, keeping the estimate (through work[5n:6n])."""
    for j in range(n):
        work[5 * n + j] = st[S_THETA + j]
    _reset_to(kind, cfg, st, ist, n, work, 5 * n)


@njit(**_KERNEL)
def _pd_reset(kind, cfg, st, ist, n, work, start, theta_ok):
    """Count a PD reset and reset P to P0; return R_PD_RESET.

    The estimate is then the new one, ``work[start:start + n]``, when it is finite
    (``theta_ok``), else the configured initial one.
    """
    count_event(ist, I_COUNT, R_PD_RESET)
    if theta_ok:
        _reset_to(kind, cfg, st, ist, n, work, start)
    else:
        rls_reset(kind, cfg, st, ist, n)
    return R_PD_RESET


@njit(**_KERNEL)
def _track_residual(cfg, st, post):
    lam = cfg[C_LAM]   # the configured lambda, whatever the windup guard chose
    st[S_SUM_SQ] = lam * st[S_SUM_SQ] + post * post
    st[S_EFF_N] = lam * st[S_EFF_N] + 1.0


@njit(**_KERNEL)
def ud2_update(cfg, st, ist, p1, p2, y):
    """Bierman's update written out for n = 2 (U = [[1, u], [0, 1]], D = diag(d1, d2)).

    Returns an ``R_*`` code. Slots: theta st[2:4], D st[4:6], U st[6:10] (u = st[7]).
    """
    if not (math.isfinite(p1) and math.isfinite(p2) and math.isfinite(y)):
        count_event(ist, I_COUNT, R_NON_FINITE)
        return R_NON_FINITE
    u = st[7]
    d1 = st[4]
    d2 = st[5]
    if not (d1 > 0.0 and d2 > 0.0):
        count_event(ist, I_COUNT, R_PD_RESET)
        t1 = st[2]
        t2 = st[3]
        rls_reset(KIND_UD, cfg, st, ist, 2)
        st[2] = t1
        st[3] = t2
        return R_PD_RESET
    f1 = p1
    f2 = p2 + u * p1            # f = U^T phi
    g1 = d1 * f1
    g2 = d2 * f2                # g = D f
    if f1 * g1 + f2 * g2 <= cfg[C_MIN_EXC]:   # phi^T P phi
        count_event(ist, I_COUNT, R_UNEXCITED)
        return R_UNEXCITED
    # Windup guard: forget only while P is not larger than P0.
    lam = cfg[C_LAM] if d1 + d2 * (1.0 + u * u) < cfg[C_TRACE_LIMIT] else 1.0
    b1 = lam + f1 * g1
    d1n = d1 / b1
    b2 = b1 + f2 * g2
    d2n = d2 * b1 / (b2 * lam)
    un = u - g1 * f2 / b1
    k1 = (g1 + u * g2) / b2     # gain L of eq. (3)
    k2 = g2 / b2
    t1 = st[2]
    t2 = st[3]
    e = y - (p1 * t1 + p2 * t2)  # a-priori error, eq. (8)
    t1 += k1 * e
    t2 += k2 * e
    if not (d1n > 0.0 and d2n > 0.0 and math.isfinite(d1n + d2n + un + t1 + t2)):
        count_event(ist, I_COUNT, R_PD_RESET)
        rls_reset(KIND_UD, cfg, st, ist, 2)
        if math.isfinite(t1 + t2):
            st[2] = t1
            st[3] = t2
        return R_PD_RESET
    st[7] = un
    st[4] = d1n
    st[5] = d2n
    st[2] = t1
    st[3] = t2
    ist[I_UPDATES] += 1
    count_event(ist, I_COUNT, R_UPDATED)
    _track_residual(cfg, st, y - (p1 * t1 + p2 * t2))
    return R_UPDATED


@njit(**_KERNEL)
def ud_trace(st, n):
    """Return the trace of P = U D U^T."""
    d = S_THETA + n
    m = d + n
    acc = 0.0
    for j in range(n):
        inner = 0.0
        for i in range(j + 1):
            inner += st[m + i * n + j] * st[m + i * n + j]
        acc += st[d + j] * inner
    return acc


@njit(**_KERNEL)
def udn_update(cfg, st, ist, work, n, y):
    """Bierman's U-D measurement update with forgetting for any n (regressor in work[:n])."""
    for j in range(n):
        if not math.isfinite(work[j]):
            count_event(ist, I_COUNT, R_NON_FINITE)
            return R_NON_FINITE
    if not math.isfinite(y):
        count_event(ist, I_COUNT, R_NON_FINITE)
        return R_NON_FINITE
    d = S_THETA + n
    m = d + n
    for j in range(n):
        if not st[d + j] > 0.0:
            count_event(ist, I_COUNT, R_PD_RESET)
            _reset_keeping_theta(KIND_UD, cfg, st, ist, work, n)
            return R_PD_RESET
    f = n        # work: phi [0, n), f [n, 2n), g [2n, 3n), v [3n, 4n), new d [4n, 5n),
    g = 2 * n    # new theta [5n, 6n), new U [6n, 6n + n^2)
    v = 3 * n
    nd = 4 * n
    nt = 5 * n
    nu = 6 * n
    for j in range(n):
        acc = 0.0
        for i in range(j):
            acc += st[m + i * n + j] * work[i]
        work[f + j] = work[j] + acc            # f = U^T phi
        work[g + j] = st[d + j] * work[f + j]  # g = D f
    acc = 0.0
    for j in range(n):
        acc += work[f + j] * work[g + j]
    if acc <= cfg[C_MIN_EXC]:
        count_event(ist, I_COUNT, R_UNEXCITED)
        return R_UNEXCITED
    lam = cfg[C_LAM] if ud_trace(st, n) < cfg[C_TRACE_LIMIT] else 1.0
    for k in range(n * n):
        work[nu + k] = st[m + k]
    for j in range(n):
        work[nd + j] = st[d + j]
        work[v + j] = 0.0           # running unnormalised gain
    beta = lam
    for j in range(n):
        beta_prev = beta
        beta = beta_prev + work[f + j] * work[g + j]
        work[nd + j] = st[d + j] * beta_prev / (beta * lam)
        mu = -work[f + j] / beta_prev
        for i in range(j):
            work[nu + i * n + j] = st[m + i * n + j] + work[v + i] * mu
            work[v + i] += st[m + i * n + j] * work[g + j]
        work[v + j] = work[g + j]
    acc = 0.0
    for j in range(n):
        acc += work[j] * st[S_THETA + j]
    e = y - acc
    for j in range(n):
        work[nt + j] = st[S_THETA + j] + work[v + j] / beta * e
    ok = True
    theta_ok = True
    for j in range(n):
        dj = work[nd + j]
        if not (dj > 0.0 and math.isfinite(dj)):
            ok = False
        if not math.isfinite(work[nt + j]):
            theta_ok = False
    for k in range(n * n):
        if not math.isfinite(work[nu + k]):
            ok = False
    if not (ok and theta_ok):
        return _pd_reset(KIND_UD, cfg, st, ist, n, work, nt, theta_ok)
    for k in range(n * n):
        st[m + k] = work[nu + k]
    for j in range(n):
        st[d + j] = work[nd + j]
        st[S_THETA + j] = work[nt + j]
    ist[I_UPDATES] += 1
    count_event(ist, I_COUNT, R_UPDATED)
    acc = 0.0
    for j in range(n):
        acc += work[j] * st[S_THETA + j]
    _track_residual(cfg, st, y - acc)
    return R_UPDATED


@njit(**_KERNEL)
def cov_trace(st, n):
    """Return the trace of P: its diagonal summed left to right from 0.0."""
    m = S_THETA + 2 * n
    acc = 0.0
    for j in range(n):
        acc += st[m + j * n + j]
    return acc


@njit(**_KERNEL)
def cov_update(cfg, st, ist, work, iw, n, y):
    """Update the covariance form (eqs. 2-4) with the regressor in work[:n]; return a code.

    The products in the fixed order of the module docstring. ``iw`` (an int64 array) is not
    used; it stays in the signature shared with the compiled callers.
    """
    for j in range(n):
        if not math.isfinite(work[j]):
            count_event(ist, I_COUNT, R_NON_FINITE)
            return R_NON_FINITE
    if not math.isfinite(y):
        count_event(ist, I_COUNT, R_NON_FINITE)
        return R_NON_FINITE
    m = S_THETA + 2 * n
    for j in range(n):
        if not st[m + j * n + j] > 0.0:
            count_event(ist, I_COUNT, R_PD_RESET)
            _reset_keeping_theta(KIND_COVARIANCE, cfg, st, ist, work, n)
            return R_PD_RESET
    px = n          # work: phi [0, n), P phi [n, 2n), new theta [2n, 3n),
    nt = 2 * n      # (P - ...) / lambda [3n, 3n + n^2), new P, its Cholesky factor
    pn = 3 * n
    q = pn + n * n
    ch = q + n * n
    for i in range(n):
        work[px + i] = _dot(st, m + i * n, work, 0, n)    # P @ x, one dot per row
    s = _dot(work, 0, work, px, n)
    if s <= cfg[C_MIN_EXC]:
        count_event(ist, I_COUNT, R_UNEXCITED)
        return R_UNEXCITED
    lam = cfg[C_LAM] if cov_trace(st, n) < cfg[C_TRACE_LIMIT] else 1.0
    denom = lam + s
    e = y - _dot(work, 0, st, S_THETA, n)
    for i in range(n):
        work[nt + i] = st[S_THETA + i] + work[px + i] / denom * e   # eqs. (2)-(3)
    for i in range(n):
        for j in range(n):                                              # eq. (4)
            work[pn + i * n + j] = (st[m + i * n + j]
                                    - work[px + i] * work[px + j] / denom) / lam
    for i in range(n):
        for j in range(n):
            work[q + i * n + j] = 0.5 * (work[pn + i * n + j] + work[pn + j * n + i])
            work[ch + i * n + j] = work[q + i * n + j]
    pd = _is_positive_definite(work, ch, n)
    theta_ok = True
    for i in range(n):
        if not math.isfinite(work[nt + i]):
            theta_ok = False
    if not (pd and theta_ok):
        return _pd_reset(KIND_COVARIANCE, cfg, st, ist, n, work, nt, theta_ok)
    for k in range(n * n):
        st[m + k] = work[q + k]
    for i in range(n):
        st[S_THETA + i] = work[nt + i]
    ist[I_UPDATES] += 1
    count_event(ist, I_COUNT, R_UPDATED)
    _track_residual(cfg, st, y - _dot(work, 0, st, S_THETA, n))
    return R_UPDATED


@njit(**_KERNEL)
def rls_update2(kind, cfg, st, ist, work, iw, p1, p2, y):
    """Update an n = 2 estimator of either form (``KIND_*``) with one sample; return a code."""
    if kind == KIND_UD:
        return ud2_update(cfg, st, ist, p1, p2, y)
    work[0] = p1
    work[1] = p2
    return cov_update(cfg, st, ist, work, iw, 2, y)


@njit(**_KERNEL)
def _run(kind, cfg, st, ist, work, iw, phi, y, out):
    """Update with the rows of phi (N x n) and y (N,); write theta after each into out."""
    n = phi.shape[1]
    for k in range(y.shape[0]):
        if kind == KIND_UD and n == 2:
            ud2_update(cfg, st, ist, phi[k, 0], phi[k, 1], y[k])
        else:
            for j in range(n):
                work[j] = phi[k, j]
            if kind == KIND_UD:
                udn_update(cfg, st, ist, work, n, y[k])
            else:
                cov_update(cfg, st, ist, work, iw, n, y[k])
        for j in range(n):
            out[k, j] = st[S_THETA + j]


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
    """State shared by both forms: estimate, residual statistics and counters, in slot arrays."""

    _kind = KIND_UD

    def __init__(self, config: RlsConfig) -> None:
        self.config = config
        n = self.n = config.n_params
        self._lam = config.forgetting_factor
        self._trace_limit = config.trace_limit
        self._min_exc = config.min_excitation
        self._cfg = np.array([self._lam, self._trace_limit, self._min_exc,
                              config.initial_variance, *config.theta0], dtype=np.float64)
        self._st = np.zeros(state_size(n), dtype=np.float64)
        self._ist = np.zeros(I_SIZE, dtype=np.int64)
        self._work = np.zeros(work_size(n), dtype=np.float64)
        self._iw = np.zeros(4, dtype=np.int64)   # unused by the kernels (kept in signatures)
        self._views()

    def _views(self) -> None:
        """Make the views on the slot arrays."""
        n = self.n
        self._x = self._work[:n]                 # the regressor of the general kernels
        self._theta = self._st[S_THETA:S_THETA + n]
        self._matrix = self._st[S_THETA + 2 * n:].reshape(n, n)   # U or P

    def __getstate__(self) -> dict:
        """Return the state to pickle or copy: the slot arrays, not their views."""
        views = ('_x', '_theta', '_matrix', '_d', '_u')
        return {k: v for k, v in self.__dict__.items() if k not in views}

    def __setstate__(self, state: dict) -> None:
        """Restore a pickled or copied estimator."""
        self.__dict__.update(state)
        self._views()

    # -- the attributes of the pure-Python version, over the slots ------------------------------
    @property
    def theta(self) -> list[float]:
        """The current estimate (a new list of n floats)."""
        return self._theta.tolist()

    @theta.setter
    def theta(self, value: list[float]) -> None:
        self._theta[:] = value

    sum_sq_residual = slot_property(
        '_st', '_st', S_SUM_SQ, 'Exponentially weighted sum of the a-posteriori residuals '
        'squared.', float)
    effective_n = slot_property('_st', '_st', S_EFF_N, 'Exponentially weighted sample count.',
                                float)
    updates = slot_property('_ist', '_ist', I_UPDATES, 'Updates since the last reset.', int)

    @property
    def counts(self) -> Counter[str]:
        """Outcomes of ``update`` by name (a new Counter, in the order they first occurred)."""
        return counter_of(self._ist, I_COUNT, OUTCOMES)

    # -- methods ----------------------------------------------------------------------------
    def reset(self, theta: list[float] | None = None) -> None:
        """Reset P to P0 and the estimate to ``theta`` (default: the configured initial one)."""
        rls_reset(self._kind, self._cfg, self._st, self._ist, self.n)
        if theta is not None:
            self._theta[:] = list(theta)

    def reset_covariance(self) -> None:
        """Reset P to P0, keeping the estimate (warm start)."""
        self.reset(theta=list(self.theta))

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

        One kernel call for the whole batch.

        Returns:
            Array (N x n) of the estimate after each sample (unchanged on skipped samples).
        """
        phi = np.asarray(phi, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if phi.ndim != 2 or phi.shape[1] != self.n or y.shape != (phi.shape[0],):
            raise ConfigError(f'phi must be (N, {self.n}) and y (N,), got {phi.shape} and '
                              f'{y.shape}')
        out = np.empty(phi.shape, dtype=np.float64)
        _run(self._kind, self._cfg, self._st, self._ist, self._work, self._iw,
             np.ascontiguousarray(phi), np.ascontiguousarray(y), out)
        return out

    def update(self, phi: list[float], y: float) -> str:  # pragma: no cover - overridden
        """Update with one sample."""
        raise NotImplementedError


class UdRls(_RlsBase):
    """RLS with forgetting, P propagated as U D U^T by Bierman's algorithm (HADE Sec. 2.1).

    ``update(phi, y)`` takes the regressor (length n, list or array) and the output of one
    sample and returns one of ``'updated'``, ``'non_finite'``, ``'unexcited'``, ``'pd_reset'``.
    """

    _kind = KIND_UD

    def __init__(self, config: RlsConfig | None = None) -> None:
        super().__init__(config or RlsConfig())
        self.reset()

    def _views(self) -> None:
        super()._views()
        n = self.n
        self._d = self._st[S_THETA + n:S_THETA + 2 * n]   # views: writes reach the state
        self._u = self._matrix

    def covariance(self) -> FloatArray:
        """Return P = U D U^T (n x n)."""
        if self.n == 2:  # written out, as the update is
            u = float(self._u[0, 1])
            d1, d2 = self._d.tolist()
            return np.array([[d1 + (u * d2) * u, u * d2], [u * d2, d2]])
        u = np.array(self._u)
        return u @ np.diag(self._d) @ u.T

    def trace(self) -> float:
        """Return the trace of P."""
        return ud_trace(self._st, self.n)

    def update(self, phi: list[float], y: float) -> str:
        """Update the estimate with one sample (eqs. 2-4 in U-D form); return the outcome."""
        if self.n == 2:
            return OUTCOMES[ud2_update(self._cfg, self._st, self._ist, float(phi[0]),
                                       float(phi[1]), float(y))]
        if len(phi) != self.n:
            raise ConfigError(f'phi must have {self.n} values, got {len(phi)}')
        self._x[:] = phi
        return OUTCOMES[udn_update(self._cfg, self._st, self._ist, self._work, self.n,
                                   float(y))]


class CovarianceRls(_RlsBase):
    """RLS with forgetting in the plain covariance form of eqs. (2)-(4), for comparison."""

    _kind = KIND_COVARIANCE

    def __init__(self, config: RlsConfig | None = None) -> None:
        super().__init__(config or RlsConfig())
        self.reset()

    @property
    def _p(self) -> FloatArray:
        """P, a view on the state (n x n)."""
        return self._matrix

    @_p.setter
    def _p(self, value: FloatArray) -> None:
        self._matrix[...] = value

    def covariance(self) -> FloatArray:
        """Return P (n x n)."""
        return self._matrix.copy()

    def trace(self) -> float:
        """Return the trace of P."""
        return cov_trace(self._st, self.n)

    def update(self, phi: list[float], y: float) -> str:
        """Update with one sample (eqs. 2-4); return the outcome."""
        x = np.asarray(phi, dtype=np.float64)
        if x.shape != (self.n,):
            raise ConfigError(f'phi must have {self.n} values, got shape {x.shape}')
        self._x[:] = x
        return OUTCOMES[cov_update(self._cfg, self._st, self._ist, self._work, self._iw,
                                   self.n, float(y))]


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


__all__ = ['KIND_COVARIANCE', 'KIND_UD', 'NON_FINITE', 'OUTCOMES', 'PD_RESET',
           'R_NON_FINITE', 'R_PD_RESET', 'R_UNEXCITED', 'R_UPDATED', 'UNEXCITED', 'UPDATED',
           'CovarianceRls', 'RlsConfig', 'UdRls', 'batch_least_squares', 'cov_trace',
           'cov_update', 'rls_reset', 'rls_update2', 'state_size', 'ud2_update', 'ud_trace',
           'udn_update', 'work_size']
