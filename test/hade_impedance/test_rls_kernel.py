"""The compiled RLS kernels against the pure-Python reference (reference_rls.py), bit for bit.

Every output (outcome, theta after each sample) and the observable state (theta, residual sums,
updates, counts with their order, covariance, trace, D and U or P) must be identical: floats are
compared as bit patterns, so NaN, -0.0 and the last bit count. Streams: random at several
scales, ill-conditioned, unexcited, non-finite, overflowing (covariance resets), held still
(windup), with corrupted factorizations and resets in between; n = 1 .. 8; per sample and in
batches cut at arbitrary points.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from support.references import load_reference

from hade_impedance import rls


def _sibling(name: str):
    """Return the reference module ``name`` beside this file."""
    return load_reference(Path(__file__).with_name(f'{name}.py'))


ref = _sibling('reference_rls')


def bits(x):
    return np.asarray(x, dtype=np.float64).reshape(-1).view(np.int64).tolist()


def snapshot(r, kind):
    out = {
        'theta': bits(r.theta), 'sum_sq': bits(r.sum_sq_residual), 'eff_n': bits(r.effective_n),
        'updates': r.updates, 'counts': list(r.counts.items()), 'cov': bits(r.covariance()),
        'trace': bits(r.trace()), 'rv': bits(r.residual_variance()),
        'pcov': bits(r.parameter_covariance()),
    }
    if kind == 'ud':
        out['d'] = bits(list(r._d))
        out['u'] = bits([list(row) for row in r._u])
    else:
        out['p'] = bits(r._p)
    return out


def make_pair(kind, **cfg):
    new_cls = rls.UdRls if kind == 'ud' else rls.CovarianceRls
    ref_cls = ref.UdRls if kind == 'ud' else ref.CovarianceRls
    return new_cls(rls.RlsConfig(**cfg)), ref_cls(ref.RlsConfig(**cfg))


def stream(seed, n, length=600):
    """Return (phi, y): a mix of regimes, with the special values of every guard."""
    rng = np.random.default_rng(seed)
    theta = rng.normal(size=n) * 10.0 ** rng.integers(-2, 3)
    phi = rng.normal(size=(length, n)) * 10.0 ** rng.uniform(-3, 3, size=(length, 1))
    third = length // 3
    # Ill-conditioned: nearly collinear columns.
    if n > 1:
        phi[third:2 * third, 1] = phi[third:2 * third, 0] * (1 + 1e-9 * rng.normal(size=third))
    # Held still: a constant regressor (windup guard).
    phi[2 * third:2 * third + 60] = phi[2 * third]
    y = phi @ theta + 0.01 * rng.normal(size=length)
    specials = rng.choice(length, size=length // 10, replace=False)
    for k, i in enumerate(specials):
        what = k % 9
        if what == 0:
            phi[i] = 0.0                                     # unexcited
        elif what == 1:
            phi[i, rng.integers(n)] = math.nan
        elif what == 2:
            phi[i, rng.integers(n)] = -math.inf
        elif what == 3:
            y[i] = math.nan
        elif what == 4:
            y[i] = 1.7e308 * (1 if k % 2 else -1)            # overflow: pd_reset
        elif what == 5:
            phi[i] = 1e200                                   # overflow in P
        elif what == 6:
            phi[i] = -0.0
        elif what == 7:
            phi[i] *= 1e-160                                 # underflowing products
        else:
            y[i] = -0.0
    return phi, y


CONFIGS = [
    {},
    {'forgetting_factor': 1.0, 'initial_variance': 1e6},
    {'forgetting_factor': 0.95, 'initial_variance': 1e-3, 'min_excitation': 0.0},
    {'forgetting_factor': 0.996, 'initial_variance': 1e4, 'max_covariance_trace': 1e12},
    {'forgetting_factor': 0.9, 'initial_variance': 10.0, 'max_covariance_trace': 5.0,
     'min_excitation': 1.0},
]


def _with_theta0(cfg, n, seed):
    if seed % 2:
        return {**cfg, 'n_params': n,
                'initial_theta': tuple(np.random.default_rng(seed).normal(size=n).tolist())}
    return {**cfg, 'n_params': n}


@pytest.mark.parametrize('kind', ['ud', 'covariance'])
@pytest.mark.parametrize('n', [1, 2, 3, 4, 5, 8])
@pytest.mark.parametrize('ci', range(len(CONFIGS)))
def test_per_sample_update_is_bit_identical(kind, n, ci):
    for seed in range(3):
        cfg = _with_theta0(CONFIGS[ci], n, seed + 10 * n + 100 * ci)
        new, old = make_pair(kind, **cfg)
        phi, y = stream(seed + 7 * n + 31 * ci, n, length=400)
        rows = phi.tolist()
        ys = y.tolist()
        for i, (row, yi) in enumerate(zip(rows, ys, strict=True)):
            if i == 150:        # corrupt the factorization as round-off could
                if kind == 'ud':
                    new._d[n - 1] = -1.0
                    old._d[n - 1] = -1.0
                else:
                    new._p = -np.eye(n)
                    old._p = -np.eye(n)
            if i == 250:
                new.reset(theta=[0.5] * n)
                old.reset(theta=[0.5] * n)
            if i == 300:
                new.reset_covariance()
                old.reset_covariance()
            a = new.update(row, yi)
            b = old.update(row, yi)
            assert a == b, (i, a, b)
            assert bits(new.theta) == bits(old.theta), i
            if i % 25 == 0 or a != rls.UPDATED:
                assert snapshot(new, kind) == snapshot(old, kind), i
        assert snapshot(new, kind) == snapshot(old, kind)
        assert sum(new.counts.values()) == len(rows) == sum(old.counts.values())


@pytest.mark.parametrize('kind', ['ud', 'covariance'])
@pytest.mark.parametrize('n', [1, 2, 3, 6])
def test_update_many_is_bit_identical_and_cuts_anywhere(kind, n):
    rng = np.random.default_rng(n)
    for seed in range(4):
        cfg = _with_theta0(CONFIGS[seed % len(CONFIGS)], n, seed)
        new, old = make_pair(kind, **cfg)
        whole, _ = make_pair(kind, **cfg)
        phi, y = stream(100 + seed, n, length=700)
        expected = np.empty_like(phi)
        for i, (row, yi) in enumerate(zip(phi.tolist(), y.tolist(), strict=True)):
            old.update(row, yi)
            expected[i] = old.theta
        cuts = np.sort(rng.choice(np.arange(1, len(y)), size=6, replace=False))
        parts = [new.update_many(p, q) for p, q in zip(np.split(phi, cuts), np.split(y, cuts),
                                                         strict=True)]
        assert bits(np.concatenate(parts)) == bits(expected)
        assert snapshot(new, kind) == snapshot(old, kind)
        assert bits(whole.update_many(phi, y)) == bits(expected)
        assert snapshot(whole, kind) == snapshot(old, kind)


@pytest.mark.parametrize('kind', ['ud', 'covariance'])
def test_batch_and_per_sample_mixed(kind):
    new, old = make_pair(kind)
    phi, y = stream(5, 2, length=500)
    for lo, hi in ((0, 1), (1, 120), (120, 121), (121, 499), (499, 500)):
        for row, yi in zip(phi[lo:hi].tolist(), y[lo:hi].tolist(), strict=True):
            old.update(row, yi)
        if hi - lo == 1:
            new.update(phi[lo].tolist(), float(y[lo]))
        else:
            new.update_many(phi[lo:hi], y[lo:hi])
        assert snapshot(new, kind) == snapshot(old, kind)


def test_trace_of_the_covariance_form_is_the_diagonal_summed_left_to_right():
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 7, 8, 9, 16, 17, 40):
        r = rls.CovarianceRls(rls.RlsConfig(n_params=n))
        for _ in range(50):
            p = rng.normal(size=(n, n)) * 10.0 ** rng.integers(-20, 20, size=(n, n))
            p[rng.random((n, n)) < 0.1] = -0.0
            r._p = p
            acc = 0.0
            for i in range(n):
                acc += float(p[i, i])
            assert bits(r.trace()) == bits(acc)
            if n < 8:                    # numpy's pairwise sum is sequential below 8 terms
                assert bits(r.trace()) == bits(float(np.trace(p)))


@pytest.mark.parametrize('n', [1, 2, 3, 5])
def test_covariance_form_agrees_with_numpy_on_a_well_conditioned_stream(n):
    """A sanity check of the loops: the same update with numpy's @ and np.linalg.cholesky."""
    rng = np.random.default_rng(42 + n)
    lam = 0.99
    r = rls.CovarianceRls(rls.RlsConfig(n_params=n, forgetting_factor=lam,
                                        max_covariance_trace=1e12))
    p = np.eye(n)
    theta = np.zeros(n)
    true = rng.normal(size=n)
    for _ in range(500):
        x = rng.normal(size=n)
        y = float(x @ true + 0.01 * rng.normal())
        assert r.update(x.tolist(), y) == rls.UPDATED
        px = p @ x
        denom = lam + x @ px
        theta = theta + px / denom * (y - x @ theta)
        p = (p - np.outer(px, px) / denom) / lam
        p = 0.5 * (p + p.T)
        np.linalg.cholesky(p)
        for got, want in ((r.theta_array(), theta), (r.covariance(), p),
                          (np.array([r.trace()]), np.array([np.trace(p)]))):
            assert np.max(np.abs(got - want)) <= 1e-9 * np.max(np.abs(want))
        assert np.all(np.isfinite(r.theta_array()))


def test_api_types_and_errors_unchanged():
    r = rls.UdRls(rls.RlsConfig(n_params=3))
    with pytest.raises(rls.ConfigError):
        r.update([1.0, 2.0], 1.0)
    c = rls.CovarianceRls(rls.RlsConfig(n_params=2))
    with pytest.raises(rls.ConfigError):
        c.update([1.0, 2.0, 3.0], 1.0)
    u = rls.UdRls()
    assert u.update([1, 2], 3) == rls.UPDATED        # ints are taken as floats
    assert type(u.theta) is list and all(type(v) is float for v in u.theta)
    assert type(u.sum_sq_residual) is float and type(u.updates) is int
    assert u.counts == {'updated': 1}
