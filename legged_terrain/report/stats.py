"""Statistics of the report: k and b per ground, the confusion matrix, the scaled bells.

Pure numpy: the HADE paper's Table 2 errors and eq. (20) bells, the FROG-I paper's Tab. 3
confusion and average correct rate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from legged_terrain.report.tables import (
    NO_GROUND,
    UNKNOWN_LABEL,
    ReportData,
    StepEstimate,
    TerrainPoint,
)

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class GroundStatistics:
    """k and b over the FINAL steps of one ground (NaN where undefined).

    ``*_error_of_mean_pct`` is (mean - theoretical) / theoretical * 100 (signed);
    ``*_mean_abs_error_pct`` is the mean over the steps of |value - theoretical| / theoretical *
    100, the HADE paper's "mean of the estimation error" (Table 2). Standard deviations are
    sample standard deviations (n - 1), NaN for a single step.
    """

    ground: str
    count: int
    stiffness_mean: float
    stiffness_std: float
    stiffness_theoretical: float
    stiffness_error_of_mean_pct: float
    stiffness_mean_abs_error_pct: float
    damping_mean: float
    damping_std: float
    damping_theoretical: float
    damping_error_of_mean_pct: float
    damping_mean_abs_error_pct: float


@dataclass(frozen=True)
class Confusion:
    """Confusion of the classifier: rows = true grounds, columns = estimated labels.

    ``counts`` has shape (len(truth), len(predicted)); ``recall`` is per true ground the share
    of its estimates that named it (an 'unknown' estimate counts as a miss); ``mean_recall`` is
    their mean, the FROG-I paper's average correct rate.
    """

    truth: tuple[str, ...]
    predicted: tuple[str, ...]
    counts: npt.NDArray[np.int64]
    recall: FloatArray
    mean_recall: float
    unlabelled: int
    """Estimates stamped before the first ground-truth message, left out of the matrix."""

    @property
    def row_percent(self) -> FloatArray:
        """Return the counts as percentages of their row (each true ground sums to 100)."""
        c = self.counts.astype(np.float64)
        return 100.0 * c / np.maximum(c.sum(axis=1, keepdims=True), 1.0)

    @property
    def total(self) -> int:
        """Return the number of estimates in the matrix."""
        return int(self.counts.sum())



def ordered_grounds(data: ReportData) -> list[str]:
    """Return the grounds of the steps and estimates in the order they first come in time."""
    order: list[str] = []
    for segment in data.ground_truth:
        if segment.label not in order:
            order.append(segment.label)
    used = {s.ground for s in data.steps} | {e.truth for e in data.estimates}
    order = [g for g in order if g in used]
    if NO_GROUND in used:
        order.insert(0, NO_GROUND)
    return order


def mean_std(values: FloatArray) -> tuple[float, float]:
    if values.size == 0:
        return math.nan, math.nan
    std = float(np.std(values, ddof=1)) if values.size > 1 else math.nan
    return float(np.mean(values)), std


def _errors(values: FloatArray, theoretical: FloatArray, mean: float) -> tuple[float, float]:
    ok = np.isfinite(theoretical) & (theoretical != 0.0)
    if not np.any(ok):
        return math.nan, math.nan
    reference = float(np.mean(theoretical[ok]))
    of_mean = (mean - reference) / reference * 100.0
    abs_error = float(np.mean(np.abs(values[ok] - theoretical[ok]) / np.abs(theoretical[ok])))
    return of_mean, abs_error * 100.0


def ground_statistics(steps: Sequence[StepEstimate],
                      grounds: Sequence[str] | None = None) -> list[GroundStatistics]:
    """Return the statistics of k and b per ground, in the order of ``grounds``.

    Steps whose k (or b) is not finite are left out of that quantity. The theoretical value of a
    ground is the one of its ground-truth message(s), ignored when NaN.
    """
    if grounds is None:
        grounds = list(dict.fromkeys(s.ground for s in steps))
    result = []
    for ground in grounds:
        chosen = [s for s in steps if s.ground == ground]
        if not chosen:
            continue
        k = np.array([s.stiffness_n_per_m for s in chosen], dtype=np.float64)
        k_th = np.array([s.theoretical_stiffness_n_per_m for s in chosen], dtype=np.float64)
        b = np.array([s.damping_n_s_per_m for s in chosen], dtype=np.float64)
        b_th = np.array([s.theoretical_damping_n_s_per_m for s in chosen], dtype=np.float64)
        k_ok, b_ok = np.isfinite(k), np.isfinite(b)
        k_mean, k_std = mean_std(k[k_ok])
        b_mean, b_std = mean_std(b[b_ok])
        k_err = _errors(k[k_ok], k_th[k_ok], k_mean)
        b_err = _errors(b[b_ok], b_th[b_ok], b_mean)
        k_ref = k_th[np.isfinite(k_th)]
        b_ref = b_th[np.isfinite(b_th)]
        result.append(GroundStatistics(
            ground=ground, count=int(np.count_nonzero(k_ok)), stiffness_mean=k_mean,
            stiffness_std=k_std,
            stiffness_theoretical=float(np.mean(k_ref)) if k_ref.size else math.nan,
            stiffness_error_of_mean_pct=k_err[0], stiffness_mean_abs_error_pct=k_err[1],
            damping_mean=b_mean, damping_std=b_std,
            damping_theoretical=float(np.mean(b_ref)) if b_ref.size else math.nan,
            damping_error_of_mean_pct=b_err[0], damping_mean_abs_error_pct=b_err[1]))
    return result


def confusion_matrix(estimates: Sequence[TerrainPoint],
                     truth_order: Sequence[str] | None = None) -> Confusion:
    """Tally estimated labels against the true grounds at the estimates' stamps.

    Rows are the true grounds (in ``truth_order``, then by first appearance); columns are the
    true grounds, then any other label estimated, then 'unknown' when it occurs. Estimates
    without a ground in force are counted in ``unlabelled`` only.
    """
    labelled = [e for e in estimates if e.truth != NO_GROUND]
    truth: list[str] = [g for g in (truth_order or ()) if any(e.truth == g for e in labelled)]
    for e in labelled:
        if e.truth not in truth:
            truth.append(e.truth)
    others = sorted({e.label for e in labelled} - set(truth) - {UNKNOWN_LABEL})
    predicted = truth + others
    if any(e.label == UNKNOWN_LABEL for e in labelled) and UNKNOWN_LABEL not in predicted:
        predicted.append(UNKNOWN_LABEL)
    counts = np.zeros((len(truth), len(predicted)), dtype=np.int64)
    for e in labelled:
        counts[truth.index(e.truth), predicted.index(e.label)] += 1
    rows = counts.sum(axis=1)
    diagonal = np.array([counts[i, predicted.index(t)] for i, t in enumerate(truth)],
                        dtype=np.float64)
    recall = diagonal / np.maximum(rows, 1)
    mean_recall = float(np.mean(recall)) if len(truth) else math.nan
    return Confusion(tuple(truth), tuple(predicted), counts, recall, mean_recall,
                     unlabelled=len(estimates) - len(labelled))


def scaled_gaussian_bell(values: npt.ArrayLike, edges: npt.ArrayLike,
                         x: npt.ArrayLike) -> FloatArray:
    """Return the scaled Gaussian bell of ``values`` at ``x`` (HADE paper, eq. 20).

    f is the Gaussian of the values' mean and standard deviation, n the histogram of the values
    over the bins ``edges``. The bell is f scaled so that its sum over the bin centres equals
    the sum of n: G = f * sum(n) / sum(f), which draws it over the histogram in the same unit
    (steps per bin). Zeros when fewer than two values or no spread.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    xs = np.asarray(x, dtype=np.float64)
    e = np.asarray(edges, dtype=np.float64)
    if v.size < 2 or float(np.std(v)) == 0.0:
        return np.zeros_like(xs)
    mean, std = float(np.mean(v)), float(np.std(v, ddof=1))
    counts, _ = np.histogram(v, e)
    centres = 0.5 * (e[1:] + e[:-1])

    def gaussian(points: FloatArray) -> FloatArray:
        return np.exp(-0.5 * ((points - mean) / std) ** 2) / (std * math.sqrt(2.0 * math.pi))

    at_centres = gaussian(centres)
    if float(at_centres.sum()) <= 0.0:
        return np.zeros_like(xs)
    return gaussian(xs) * float(counts.sum()) / float(at_centres.sum())



def ground_bins(values: npt.ArrayLike, max_bins: int = 60) -> FloatArray:
    """Return histogram bin edges for one ground's values (unit of the values).

    numpy's 'auto' rule, narrowed to at most half a standard deviation per bin (up to
    ``max_bins``) so that the scaled bell of eq. (20), sampled at the bin centres, is not
    distorted by bins wider than the bell itself.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return np.array([0.0, 1.0])
    low, high = float(np.min(v)), float(np.max(v))
    if high <= low:
        pad = max(abs(low) * 0.02, 1e-6)
        return np.array([low - pad, low + pad])
    edges = np.histogram_bin_edges(v, bins='auto')
    std = float(np.std(v, ddof=1))
    if len(edges) > 1 and edges[1] - edges[0] > std / 2.0 and std > 0.0:
        count = min(max_bins, math.ceil((high - low) / (std / 2.0)))
        edges = np.linspace(low, high, max(count, 1) + 1)
    if len(edges) - 1 > max_bins:
        edges = np.linspace(low, high, max_bins + 1)
    return np.asarray(edges, dtype=np.float64)

