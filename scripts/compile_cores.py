"""Compile the numba kernels of the cores once, into numba's cache (run by scripts/setup.sh).

The first object of each core class compiles its kernels, or loads them from the cache
(``__pycache__`` beside each module) when they are there, which a node would otherwise do on
its first message (and a test on its first wait). The HADE cores are plain Python: nothing to
compile. Running this after the build fills the cache; when the cache is up to date
it only loads it (about a second). Prints what it compiled and how long it took.

Usage: python scripts/compile_cores.py
"""

import sys
import time


def main() -> int:
    """Build one object of every core with compiled kernels and feed it a sample."""
    began = time.perf_counter()
    from legged_terrain import bulkbag

    bulkbag.warm_up()
    print(f'[setup] cores compiled or loaded from the numba cache in '
          f'{time.perf_counter() - began:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
