"""Compile the numba kernels of the cores once, into numba's cache (run by scripts/setup.sh).

The first object of each core class compiles its kernels, or loads them from the cache
(``__pycache__`` beside each module) when they are there: with an empty cache that takes about
15 s for the identifier, which a node would otherwise spend on its first message (and a test
on its first wait). Running this after the build fills the cache; when the cache is up to date
it only loads it (about a second). Prints what it compiled and how long it took.

Usage: python scripts/compile_cores.py
"""

import sys
import time


def main() -> int:
    """Build one object of every core with compiled kernels and feed it a sample."""
    began = time.perf_counter()
    from hade_impedance.contact import ContactDetector
    from hade_impedance.identification import IdentificationConfig, LegIdentifier
    from hade_impedance.rls import CovarianceRls, RlsConfig, UdRls

    ContactDetector().step(0.0, 0.0)
    for algorithm in ('ud', 'covariance'):
        LegIdentifier(IdentificationConfig(algorithm=algorithm)).push(0.0, 0.0, 0.0)
    for n_params in (2, 3):
        for cls in (UdRls, CovarianceRls):
            cls(RlsConfig(n_params=n_params)).update([1.0] * n_params, 1.0)
    print(f'[setup] cores compiled or loaded from the numba cache in '
          f'{time.perf_counter() - began:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
