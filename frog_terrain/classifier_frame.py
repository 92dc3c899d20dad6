"""The moving leg's frame: a step's whole-body features reordered relative to the leg that moved.

A step window opens at the touchdown of one leg (the moving leg) and holds the features of every
leg (eq. 15). In the fixed frame the columns are per named leg (``force_rf_*``, ...), so a window
of rf and one of lf on the same substrate are different patterns: the classifier must learn four
of them per substrate, each from a quarter of the windows. In the moving leg's frame the columns
of the leg that moved are put in the slot of the first leg of the gait order, those of the next
leg to move after it in the slot of the second, and so on (FROG-I's crawl: rf, lh, lf, rh, Sec.
4.3), so the windows of every leg fill one pattern per substrate with four times the windows.
The values are unchanged; only the columns move, and the feature names stay those of the fixed
frame (the slot names).
"""

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError

CRAWL_ORDER: tuple[str, ...] = ('rf', 'lh', 'lf', 'rh')
"""FROG-I's crawl gait order of the legs (Sec. 4.3)."""


def _leg_of(name: str, order: Sequence[str]) -> str | None:
    """Return the leg a feature name belongs to (``<group>_<leg>_...``), None if no leg."""
    parts = name.split('_')
    return parts[1] if len(parts) > 2 and parts[1] in order else None


def frame_permutation(names: Sequence[str], order: Sequence[str],
                      leg: str) -> npt.NDArray[np.int64]:
    """Return column indices p such that ``values[p]`` is ``values`` in ``leg``'s frame.

    Args:
        names: feature names of the fixed frame, ``<group>_<leg>_<rest>`` for per-leg columns
            (columns of no leg in ``order`` stay in place).
        order: the gait order of the legs (the slots of the moving frame).
        leg: the moving leg of the window.

    Raises:
        FrogTerrainError: ``leg`` is not in ``order``, or a slot's column has no counterpart
            for another leg.
    """
    order = tuple(order)
    if leg not in order:
        raise FrogTerrainError(f'leg {leg!r} is not one of the frame legs {", ".join(order)}')
    index = {n: i for i, n in enumerate(names)}
    shift = order.index(leg)
    out = np.arange(len(names), dtype=np.int64)
    for i, name in enumerate(names):
        slot = _leg_of(name, order)
        if slot is None:
            continue
        source = order[(order.index(slot) + shift) % len(order)]
        parts = name.split('_')
        parts[1] = source
        other = '_'.join(parts)
        if other not in index:
            raise FrogTerrainError(f'feature {name!r} has no counterpart {other!r} for leg '
                                   f'{source!r}')
        out[i] = index[other]
    return out


def to_moving_frame(names: Sequence[str], values: npt.ArrayLike, legs: Sequence[str],
                    order: Sequence[str] = CRAWL_ORDER) -> npt.NDArray[np.float64]:
    """Return feature vectors (n, d) in their moving leg's frame.

    Args:
        names: (d,) feature names of the fixed frame.
        values: (n, d) or (d,) feature values.
        legs: (n,) the moving leg of each vector.
        order: gait order of the legs.
    """
    x = np.asarray(values, dtype=np.float64)
    one = x.ndim == 1
    x2 = x.reshape(1, -1) if one else x
    if x2.shape != (len(legs), len(names)):
        raise FrogTerrainError(f'expected ({len(legs)}, {len(names)}) feature values, got '
                               f'{x2.shape}')
    out = np.empty_like(x2)
    perms = {leg: frame_permutation(names, order, leg) for leg in set(legs)}
    for i, leg in enumerate(legs):
        out[i] = x2[i, perms[leg]]
    return out[0] if one else out


__all__ = ['CRAWL_ORDER', 'frame_permutation', 'to_moving_frame']
