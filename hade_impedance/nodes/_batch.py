"""What the hade_impedance nodes share when they take an offline batch of samples."""

import numpy as np

from hade_impedance.contact import EV_NON_FINITE
from legged_terrain.diagnostics import DropCounter


def drop_refused(drops: DropCounter, codes: np.ndarray) -> None:
    """Count the samples a core refused in a batch, as the per-sample callbacks count them.

    ``codes`` are the cores' per-sample results: ``EV_NON_FINITE`` is a 'non_finite' drop,
    any other negative code (a time not after the previous one) a 'stamp_backwards' drop.
    """
    refused = int((codes < 0).sum())
    if not refused:
        return
    non_finite = int((codes == EV_NON_FINITE).sum())
    if non_finite:
        drops.drop('non_finite', non_finite)
    if refused - non_finite:
        drops.drop('stamp_backwards', refused - non_finite)
