"""Multilevel weighted kNN of the FROG-I paper (Sec. 2.3, eq. 19), with a KD-tree search.

Distance, eq. (19), per feature group g (force, error, current; any other group weight 1)::

    d(u, v) = ( sum_g w_g * sum_{i in g} |u_i - v_i|^m )^(1/m)

on features standardised with the training set's mean and standard deviation. Scaling each
column of group g by ``w_g^(1/m)`` makes it the plain Minkowski p = m distance, so
``scipy.spatial.cKDTree`` answers the neighbour queries exactly.

Votes (the paper's eq. 20 is not printed; its text: "larger weights are assigned to smaller
distances to solve the problem of uneven distribution of the samples"): the j-th nearest of the
k neighbours (j = 1..k) votes for its class with the linear rank weight
``w(j) = (2k + 1 - j) / sum_i (2k + 1 - i)``: it falls from 2k (nearest) to k + 1 (k-th), so the
nearest counts about twice the farthest, and two farther neighbours of one class outvote the
nearest (with ``k + 1 - j`` the nearest alone would tie the other two at k = 3, making k = 3 the
same as 1-NN). The weights sum to 1. A
class's score is the sum of its neighbours' weights (its "occurrence frequency" C_k). Ties in
score go to the class whose nearest neighbour ranks first; neighbours at equal distance are
ordered by their training-row index, so every prediction is deterministic.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError, NonFiniteFeaturesError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

DEFAULT_GROUP_WEIGHTS: dict[str, float] = {'force': 0.6, 'error': 0.4, 'current': 0.4}
"""w1, w2, w3 of eq. (19) as chosen in the paper's Sec. 4.2."""


def feature_group(name: str) -> str:
    """Return the group of a feature name ``<group>_<rest>`` (the text before the first '_')."""
    return name.split('_', 1)[0]


def group_weight_vector(names: Sequence[str], group_weights: Mapping[str, float],
                        default_weight: float = 1.0) -> FloatArray:
    """Return one eq. (19) weight per feature from its group (``default_weight`` if unlisted)."""
    return np.array([float(group_weights.get(feature_group(n), default_weight)) for n in names])


def rank_weights(k: int) -> FloatArray:
    """Return the vote weights of the 1st..k-th nearest: (2k + 1 - j) / sum, j = 1..k."""
    if k < 1:
        raise FrogTerrainError(f'k must be >= 1, got {k}')
    w = 2.0 * k + 1.0 - np.arange(1, k + 1, dtype=np.float64)
    return w / w.sum()


def weighted_minkowski(u: npt.ArrayLike, v: npt.ArrayLike, weights: npt.ArrayLike,
                       m: float) -> float:
    """Return eq. (19) between two standardised vectors: (sum_i w_i |u_i - v_i|^m)^(1/m)."""
    diff = np.abs(np.asarray(u, dtype=np.float64) - np.asarray(v, dtype=np.float64))
    return float(np.sum(np.asarray(weights, dtype=np.float64) * diff ** m) ** (1.0 / m))


@dataclass(frozen=True)
class KnnConfig:
    """Settings of the classifier.

    Attributes:
        k: number of neighbours (paper: best k = 3 of 2..10).
        m: Minkowski exponent of eq. (19) (paper: 2), >= 1.
        group_weights: eq. (19) weight per feature group.
        default_weight: weight of a group not in ``group_weights``.
    """

    k: int = 3
    m: float = 2.0
    group_weights: Mapping[str, float] = field(
        default_factory=lambda: dict(DEFAULT_GROUP_WEIGHTS))
    default_weight: float = 1.0

    def __post_init__(self) -> None:
        """Check k, m and the weights."""
        if isinstance(self.k, bool) or int(self.k) != self.k or self.k < 1:
            raise FrogTerrainError(f'k must be an integer >= 1, got {self.k!r}')
        if not np.isfinite(self.m) or self.m < 1.0:
            raise FrogTerrainError(f'm (Minkowski exponent) must be >= 1, got {self.m}')
        for group, w in list(self.group_weights.items()) + [('(default)', self.default_weight)]:
            if not np.isfinite(w) or w <= 0.0:
                raise FrogTerrainError(f'weight of group {group!r} must be > 0, got {w}')


@dataclass(frozen=True)
class Prediction:
    """Classification of one or more feature vectors.

    Attributes:
        labels: (n,) predicted class names.
        scores: (n, classes) rank-weighted vote shares, rows sum to 1.
        confidence: (n,) share won by the predicted class; with a ``Calibration``, the accuracy
            observed on held-out rows at that share instead (a probability of being right).
        classes: class names, the columns of ``scores``.
        known: (n,) whether the row matches a class well (its nearest training row is within
            the calibration's ``max_distance``); None without a calibration.
    """

    labels: tuple[str, ...]
    scores: FloatArray
    confidence: FloatArray
    classes: tuple[str, ...]
    known: npt.NDArray[np.bool_] | None = None


@dataclass(frozen=True)
class Calibration:
    """What held-out rows showed about the vote: its accuracy per share, and the novelty bound.

    Attributes:
        shares: (b,) increasing vote shares of the predicted class, 0..1.
        accuracy: (b,) held-out accuracy of predictions at each share (non-decreasing:
            isotonic, pool-adjacent-violators), 0..1; a share between two is interpolated.
        max_distance: eq. (19) distance to the nearest training row beyond which a row matches
            no class well (it is then 'unknown', not a confident wrong label).
    """

    shares: tuple[float, ...]
    accuracy: tuple[float, ...]
    max_distance: float

    def __post_init__(self) -> None:
        """Check the table."""
        s = np.asarray(self.shares, dtype=np.float64)
        a = np.asarray(self.accuracy, dtype=np.float64)
        if (s.ndim != 1 or len(s) == 0 or s.shape != a.shape or not np.isfinite(s).all()
                or not np.isfinite(a).all() or (np.diff(s) <= 0).any()
                or (np.diff(a) < -1e-12).any() or (a < 0).any() or (a > 1).any()):
            raise FrogTerrainError('calibration needs increasing shares and non-decreasing '
                                   'accuracies in [0, 1], one per share')
        if not np.isfinite(self.max_distance) or self.max_distance <= 0.0:
            raise FrogTerrainError(f'calibration max_distance must be > 0, got '
                                   f'{self.max_distance}')

    def confidence(self, share: npt.ArrayLike) -> FloatArray:
        """Return the held-out accuracy at the given vote shares (n,)."""
        return np.interp(np.asarray(share, dtype=np.float64), self.shares, self.accuracy)


def fit_calibration(share: npt.ArrayLike, correct: npt.ArrayLike,
                    nearest_distance: npt.ArrayLike, novelty_quantile: float = 0.995,
                    novelty_margin: float = 1.25) -> Calibration:
    """Fit a Calibration on held-out predictions.

    Args:
        share: (n,) vote share of the predicted class of each held-out row.
        correct: (n,) whether its prediction was right.
        nearest_distance: (n,) eq. (19) distance of each held-out row to its nearest training
            row (of the model that classified it).
        novelty_quantile: quantile of those distances that a known row may reach.
        novelty_margin: factor on that quantile: ``max_distance``.
    """
    s = np.asarray(share, dtype=np.float64)
    c = np.asarray(correct, dtype=np.float64)
    d = np.asarray(nearest_distance, dtype=np.float64)
    if s.ndim != 1 or len(s) == 0 or s.shape != c.shape or s.shape != d.shape:
        raise FrogTerrainError('fit_calibration needs one share, outcome and distance per row')
    values, inverse = np.unique(np.round(s, 9), return_inverse=True)
    hits = np.bincount(inverse, weights=c, minlength=len(values))
    count = np.bincount(inverse, minlength=len(values)).astype(np.float64)
    # Pool adjacent violators: merge neighbouring blocks until the accuracies rise.
    blocks: list[list[float]] = []  # [hits, count, number of share values]
    for h, n in zip(hits, count, strict=True):
        blocks.append([h, n, 1.0])
        while len(blocks) > 1 and blocks[-2][0] / blocks[-2][1] > blocks[-1][0] / blocks[-1][1]:
            h2, n2, m2 = blocks.pop()
            blocks[-1][0] += h2
            blocks[-1][1] += n2
            blocks[-1][2] += m2
    accuracy = np.concatenate([np.full(int(m), h / n) for h, n, m in blocks])
    finite = d[np.isfinite(d)]
    reach = float(np.quantile(finite, novelty_quantile)) if len(finite) else 1.0
    return Calibration(tuple(float(v) for v in values), tuple(float(a) for a in accuracy),
                       max(reach * novelty_margin, 1e-9))


_NON_FINITE = 'feature vector has non-finite values (NaN or inf)'
_OVERFLOW = 'feature vector is too far from every training row: its distances overflow'


class WeightedKnn:
    """Multilevel weighted kNN classifier (eq. 19 distance, rank-weighted votes)."""

    def __init__(self, names: Sequence[str], features: npt.ArrayLike, labels: Sequence[str],
                 config: KnnConfig | None = None, mean: npt.ArrayLike | None = None,
                 std: npt.ArrayLike | None = None,
                 calibration: Calibration | None = None) -> None:
        """Store the training set and build the KD-tree.

        Args:
            names: feature names (``<group>_<name>``), one per column.
            features: (n, d) training features, finite.
            labels: (n,) class names.
            config: k, m and weights.
            mean: standardisation offsets (default: the mean of ``features``).
            std: standardisation scales (default: the std of ``features``; a column with zero
                spread gets 1).
            calibration: held-out accuracy per vote share and the novelty distance (optional):
                ``predict`` then reports calibrated confidences and which rows are known.
        """
        self.config = config or KnnConfig()
        self.calibration = calibration
        x = np.asarray(features, dtype=np.float64)
        self.names = tuple(str(n) for n in names)
        if x.ndim != 2 or x.shape[0] == 0:
            raise FrogTerrainError(f'training features must be a non-empty 2-D array, got '
                                   f'shape {x.shape}')
        if x.shape[1] != len(self.names):
            raise FrogTerrainError(
                f'{x.shape[1]} feature columns but {len(self.names)} feature names')
        if len(set(self.names)) != len(self.names):
            raise FrogTerrainError('feature names must be unique')
        if len(labels) != x.shape[0]:
            raise FrogTerrainError(f'{len(labels)} labels for {x.shape[0]} training rows')
        if not np.isfinite(x).all():
            raise FrogTerrainError('training features must be finite (no NaN or inf)')
        self.features = x
        self.classes = tuple(sorted({str(label) for label in labels}))
        index = {c: i for i, c in enumerate(self.classes)}
        self.label_index = np.array([index[str(label)] for label in labels], dtype=np.int64)
        if mean is None or std is None:
            # Values near the float64 limit (1e308) overflow the sums: refused below by name.
            with np.errstate(over='ignore', invalid='ignore'):
                mean = x.mean(axis=0)
                std = x.std(axis=0)
            std = np.where(std > 1e-12 * np.maximum(np.abs(mean), 1.0), std, 1.0)
            overflow = ~(np.isfinite(mean) & np.isfinite(std))
            if overflow.any():
                raise FrogTerrainError(
                    'training features too large to standardise (their mean or spread '
                    'overflows float64) in column(s) '
                    f'{", ".join(n for n, o in zip(self.names, overflow, strict=True) if o)}; '
                    'expected |values| below about 1e150')
        self.mean = np.asarray(mean, dtype=np.float64)
        self.std = np.asarray(std, dtype=np.float64)
        if self.mean.shape != (x.shape[1],) or self.std.shape != (x.shape[1],) or (
                self.std <= 0.0).any() or not np.isfinite(self.std).all() or not np.isfinite(
                self.mean).all():
            raise FrogTerrainError('standardisation mean/std must be finite, one per feature, '
                                   'std > 0')
        self.weights = group_weight_vector(self.names, self.config.group_weights,
                                           self.config.default_weight)
        # Column scale w_g^(1/m): plain Minkowski p = m on scaled columns equals eq. (19).
        self._scale = self.weights ** (1.0 / self.config.m) / self.std
        with np.errstate(over='ignore', invalid='ignore'):
            points = (x - self.mean) * self._scale
        if not np.isfinite(points).all():
            raise FrogTerrainError('training features overflow once standardised (values '
                                   'near 1e308, or a tiny spread given); expected |values| '
                                   'below about 1e150')
        # Imported here: scipy costs start-up time to every command that imports this module
        # without fitting (the command line, the HADE graph).
        from scipy.spatial import cKDTree

        self._tree = cKDTree(points)
        # The largest |coordinate| of a training row: bounds the distances of a query (usable()).
        self._reach = float(np.abs(points).max(initial=0.0))
        # Distances are sums of |difference|^m: a large m overflows them between the training
        # rows themselves, and every query would be 'too far' (labelled unknown).
        span = np.float64(2.0 * self._reach)
        with np.errstate(over='ignore'):
            overflows = not np.isfinite(span ** self.config.m * len(self.names))
        if overflows:
            largest = np.log(np.finfo(np.float64).max / len(self.names)) / np.log(span)
            raise FrogTerrainError(
                f'm = {self.config.m:g} overflows the distances between the training rows '
                f'(float64); expected m below {largest:.0f} for these features')

    @property
    def n_samples(self) -> int:
        """Return the number of training rows."""
        return int(self.features.shape[0])

    def transform(self, features: npt.ArrayLike) -> FloatArray:
        """Return features standardised and scaled into the KD-tree's space."""
        x = np.atleast_2d(np.asarray(features, dtype=np.float64))
        self._check_width(x.shape[1])
        with np.errstate(over='ignore', invalid='ignore'):
            return (x - self.mean) * self._scale

    def usable(self, features: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """Return, per row of features (n, d), whether it can be classified.

        A row cannot be when it holds NaN or inf, or when it lies so far from the training
        set (values near 1e308) that its eq. (19) distances overflow float64.
        """
        z = self.transform(features)
        with np.errstate(over='ignore', invalid='ignore'):
            # An upper bound of the distance to any training row, to the power m.
            bound = np.sum((np.abs(z) + self._reach) ** self.config.m, axis=1)
        return np.isfinite(z).all(axis=1) & np.isfinite(bound)

    def _check_width(self, width: int) -> None:
        """Raise FrogTerrainError unless a feature vector of ``width`` values fits the model."""
        if width != len(self.names):
            raise FrogTerrainError(
                f'feature vector has {width} values, the model expects {len(self.names)}')

    def _check_k(self, k: int) -> None:
        """Raise FrogTerrainError unless 1 <= k <= the training rows."""
        if k < 1:
            raise FrogTerrainError(f'k must be >= 1, got {k}')
        if k > self.n_samples:
            raise FrogTerrainError(f'k = {k} exceeds the {self.n_samples} training samples')

    def _query_points(self, features: npt.ArrayLike, k: int) -> FloatArray:
        """Check k and the features; return them in the KD-tree's space."""
        self._check_k(k)
        z = self.transform(features)
        if not np.isfinite(z).all():
            raise NonFiniteFeaturesError(_NON_FINITE)
        return z

    def _tree_query(self, z: FloatArray, k: int) -> tuple[FloatArray, IntArray]:
        """Return (n, e) distances and indices of the e >= k nearest rows to each row of ``z``.

        The tree returns any of the rows tied at a distance, so e grows (from 2k + 2) until the
        farthest returned is farther than the k-th for every query, or every row is returned:
        all rows tied with the k-th are then among them, and ordering by index is well defined.
        """
        extra = min(self.n_samples, 2 * k + 2)
        while True:
            dist, idx = self._tree.query(z, k=extra, p=self.config.m)
            dist = np.asarray(dist, dtype=np.float64).reshape(z.shape[0], extra)
            idx = np.asarray(idx, dtype=np.int64).reshape(z.shape[0], extra)
            if np.isinf(dist[:, k - 1]).any():  # the tree marks missing neighbours with inf
                raise NonFiniteFeaturesError(_OVERFLOW)
            key = np.round(dist, 12)
            if extra == self.n_samples or (key[:, -1] > key[:, k - 1]).all():
                return dist, idx
            extra = min(self.n_samples, 2 * extra)

    def neighbours(self, features: npt.ArrayLike, k: int) -> tuple[FloatArray, IntArray]:
        """Return the distances (eq. 19) and training indices of the k nearest, (n, k) each.

        Neighbours at equal distance are ordered by training index (deterministic).
        """
        z = self._query_points(features, k)
        dist, idx = self._tree_query(z, k)
        # Round the distance so that float noise does not break index order among equals.
        key = np.round(dist, 12)
        order = np.lexsort((idx, key), axis=1)
        dist = np.take_along_axis(dist, order, axis=1)[:, :k]
        idx = np.take_along_axis(idx, order, axis=1)[:, :k]
        return dist, idx

    def vote(self, idx: IntArray, k: int) -> Prediction:
        """Return the rank-weighted vote of neighbour indices (n, >= k), nearest first."""
        idx = np.asarray(idx)[:, :k]
        n = idx.shape[0]
        classes = self.label_index[idx]
        w = rank_weights(k)
        scores = np.zeros((n, len(self.classes)))
        np.add.at(scores, (np.repeat(np.arange(n), k), classes.ravel()), np.tile(w, n))
        # Ties: the class whose nearest neighbour has the smallest rank wins.
        first_rank = np.full((n, len(self.classes)), k + 1, dtype=np.int64)
        for j in range(k - 1, -1, -1):
            first_rank[np.arange(n), classes[:, j]] = j
        best = scores.max(axis=1, keepdims=True)
        tied = np.isclose(scores, best, rtol=0.0, atol=1e-12)
        winner = np.argmin(np.where(tied, first_rank, k + 2), axis=1)
        labels = tuple(self.classes[i] for i in winner)
        return Prediction(labels, scores, scores[np.arange(n), winner], self.classes)

    def predict(self, features: npt.ArrayLike, k: int | None = None) -> Prediction:
        """Classify feature vectors (n, d) or (d,) with k neighbours (default: config.k)."""
        k = int(self.config.k if k is None else k)
        dist, idx = self.neighbours(features, k)
        pred = self.vote(idx, k)
        if self.calibration is None:
            return pred
        return Prediction(pred.labels, pred.scores, self.calibration.confidence(pred.confidence),
                          pred.classes, dist[:, 0] <= self.calibration.max_distance)


__all__ = ['Calibration', 'DEFAULT_GROUP_WEIGHTS', 'KnnConfig', 'Prediction', 'WeightedKnn',
           'feature_group', 'fit_calibration', 'group_weight_vector', 'rank_weights',
           'weighted_minkowski']
