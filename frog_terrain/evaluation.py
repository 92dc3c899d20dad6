"""Held-out evaluation of the multilevel weighted kNN: cross-validation over k.

Folds are stratified (each class spread over them), or one per group (leave-one-group-out:
each bag or walk held out in turn, since real data comes as one walk per surface and rows of
one walk resemble each other more than any other walk's).

"Accuracy" is the paper's average correct rate (Tab. 2): the mean over classes of the per-class
correct rate (recall), so that the small PS4 class counts as much as the others. The plain share
of correct rows is reported too.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.knn import KnnConfig, WeightedKnn

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

K_RANGE: tuple[int, ...] = tuple(range(2, 11))
"""The k of the paper's Tab. 2."""


@dataclass(frozen=True)
class Evaluation:
    """Accuracy for every k, and confusion matrices.

    Attributes:
        classes: class names (rows and columns of the confusion matrices).
        ks: the k evaluated.
        mean_recall: (len(ks),) mean per-class correct rate for each k.
        accuracy: (len(ks),) share of correctly classified rows for each k.
        confusion: (len(ks), classes, classes) counts, row = true class, column = predicted.
        folds: number of folds (0 for train = test).
        n_samples: rows evaluated.
    """

    classes: tuple[str, ...]
    ks: tuple[int, ...]
    mean_recall: FloatArray
    accuracy: FloatArray
    confusion: npt.NDArray[np.int64]
    folds: int
    n_samples: int

    @property
    def best_index(self) -> int:
        """Return the index of the best k (highest mean recall; smallest k on ties)."""
        return int(np.argmax(self.mean_recall))

    @property
    def best_k(self) -> int:
        """Return the best k."""
        return self.ks[self.best_index]

    def recall_matrix(self, k: int) -> FloatArray:
        """Return the confusion matrix at k as row shares (each true class sums to 1)."""
        c = self.confusion[self.ks.index(k)].astype(np.float64)
        return c / np.maximum(c.sum(axis=1, keepdims=True), 1.0)


def check_classes(labels: Sequence[str], min_per_class: int = 2) -> dict[str, int]:
    """Return the count of each class; raise if fewer than 2 classes or a class is too small."""
    values, counts = np.unique(np.asarray(labels, dtype=str), return_counts=True)
    if len(values) < 2:
        raise FrogTerrainError(f'need at least 2 classes to classify, got '
                               f'{", ".join(repr(str(v)) for v in values) or "none"}')
    small = [f'{str(v)!r} ({c})' for v, c in zip(values, counts, strict=True)
             if c < min_per_class]
    if small:
        raise FrogTerrainError(
            f'every class needs at least {min_per_class} samples; too few: {", ".join(small)}')
    return {str(v): int(c) for v, c in zip(values, counts, strict=True)}


def stratified_folds(labels: Sequence[str], n_folds: int, seed: int = 0) -> IntArray:
    """Return a fold number (0..n_folds-1) per row, each class spread evenly over the folds."""
    if n_folds < 2:
        raise FrogTerrainError(f'cross-validation needs at least 2 folds, got {n_folds}')
    y = np.asarray(labels, dtype=str)
    counts = check_classes(y)
    smallest = min(counts.values())
    if smallest < n_folds:
        raise FrogTerrainError(
            f'{n_folds}-fold stratified cross-validation needs at least {n_folds} samples per '
            f'class; the smallest class has {smallest} (use --cv {max(smallest, 2)} or fewer)')
    rng = np.random.default_rng(seed)
    fold = np.empty(len(y), dtype=np.int64)
    offset = 0
    for cls in sorted(counts):
        rows = np.flatnonzero(y == cls)
        rng.shuffle(rows)
        # Continue the fold cycle across classes so that fold sizes stay balanced.
        fold[rows] = (np.arange(len(rows)) + offset) % n_folds
        offset += len(rows)
    return fold


def grouped_folds(labels: Sequence[str], groups: Sequence[int], n_folds: int,
                  seed: int = 0) -> IntArray:
    """Return a fold number per row such that all rows of one group share a fold.

    A group is one simulated robot (or walk): its rows are near twins of each other (same
    payload, centre of mass, FSR gains), so a fold that held some of them in training and others
    in test would measure recall of a robot, not of a substrate. Groups are dealt to the folds in
    a seeded random order, class by class (by their first row's label), so that every class is
    spread over the folds.
    """
    if n_folds < 2:
        raise FrogTerrainError(f'cross-validation needs at least 2 folds, got {n_folds}')
    y = np.asarray(labels, dtype=str)
    g = np.asarray(groups, dtype=np.int64)
    if g.shape != y.shape:
        raise FrogTerrainError(f'{len(g)} group ids for {len(y)} rows')
    check_classes(y)
    unique = np.unique(g)
    if len(unique) < n_folds:
        raise FrogTerrainError(f'{n_folds}-fold grouped cross-validation needs at least '
                               f'{n_folds} groups (robots), got {len(unique)}')
    rng = np.random.default_rng(seed)
    first_label = {int(u): str(y[np.flatnonzero(g == u)[0]]) for u in unique}
    fold_of: dict[int, int] = {}
    offset = 0
    for cls in sorted(set(first_label.values())):
        members = np.array([u for u in first_label if first_label[u] == cls], dtype=np.int64)
        rng.shuffle(members)
        for i, u in enumerate(members):
            fold_of[int(u)] = (i + offset) % n_folds
        offset += len(members)
    return np.array([fold_of[int(u)] for u in g], dtype=np.int64)


def _tally(classes: tuple[str, ...], truth: Sequence[str], predicted: Sequence[str]) -> IntArray:
    """Return the confusion counts of predictions (row true, column predicted)."""
    index = {c: i for i, c in enumerate(classes)}
    matrix = np.zeros((len(classes), len(classes)), dtype=np.int64)
    for t, p in zip(truth, predicted, strict=True):
        matrix[index[t], index[p]] += 1
    return matrix


def _summary(classes: tuple[str, ...], ks: tuple[int, ...], confusion: IntArray, folds: int,
             n: int) -> Evaluation:
    """Build an Evaluation from confusion counts per k."""
    c = confusion.astype(np.float64)
    support = c.sum(axis=2)
    recall = np.diagonal(c, axis1=1, axis2=2) / np.maximum(support, 1.0)
    present = support[0] > 0
    mean_recall = recall[:, present].mean(axis=1)
    accuracy = np.trace(c, axis1=1, axis2=2) / np.maximum(c.sum(axis=(1, 2)), 1.0)
    return Evaluation(classes, ks, mean_recall, accuracy, confusion, folds, n)


def score_predictions(classes: Sequence[str], truth: Sequence[str], predicted: Sequence[str],
                      k: int) -> Evaluation:
    """Return the Evaluation of given predictions (one k, no folds), e.g. of a saved model."""
    classes = tuple(classes)
    unknown = sorted(set(truth) - set(classes))
    if unknown:
        raise FrogTerrainError(f'true labels {unknown} are not classes of the model {classes}')
    return _summary(classes, (int(k),), _tally(classes, truth, predicted)[None], 0, len(truth))


def cross_validate(names: Sequence[str], features: npt.ArrayLike, labels: Sequence[str],
                   config: KnnConfig | None = None, ks: Sequence[int] = K_RANGE,
                   n_folds: int = 5, seed: int = 0,
                   groups: Sequence[int] | None = None) -> Evaluation:
    """Return stratified n-fold cross-validated results for every k.

    Standardisation is fitted on each training fold only, so no test row leaks into the model.
    With ``groups`` (one id per row, e.g. the simulated robot), folds are grouped: every row of
    a group is tested by a model that saw none of that group (``grouped_folds``).
    """
    config = config or KnnConfig()
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(labels, dtype=str)
    ks = tuple(int(k) for k in ks)
    fold = (stratified_folds(y, n_folds, seed) if groups is None
            else grouped_folds(y, groups, n_folds, seed))
    classes = tuple(sorted(set(y.tolist())))
    confusion = np.zeros((len(ks), len(classes), len(classes)), dtype=np.int64)
    k_max = max(ks)
    for f in range(n_folds):
        train = fold != f
        test = ~train
        model = WeightedKnn(names, x[train], y[train].tolist(), config)
        if k_max > model.n_samples:
            raise FrogTerrainError(f'k = {k_max} exceeds the {model.n_samples} training rows '
                                   'of a fold')
        _, idx = model.neighbours(x[test], k_max)
        for i, k in enumerate(ks):
            pred = model.vote(idx, k)
            confusion[i] += _tally(classes, y[test].tolist(), pred.labels)
    return _summary(classes, ks, confusion, n_folds, len(y))


def group_folds(groups: Sequence[str]) -> tuple[IntArray, tuple[str, ...]]:
    """Return a fold number per row, one fold per group (sorted names), and the group names."""
    names = tuple(sorted({str(g) for g in groups}))
    if len(names) < 2:
        raise FrogTerrainError(f'leave-one-group-out needs at least 2 groups, got '
                               f'{list(names)}')
    index = {g: i for i, g in enumerate(names)}
    return np.array([index[str(g)] for g in groups], dtype=np.int64), names


def unseen_classes(labels: Sequence[str], groups: Sequence[str]) -> dict[str, str]:
    """Return the classes found in a single group, with that group.

    Held out, such a group's rows have no training row of their class: they are all wrong.
    """
    owners: dict[str, set[str]] = {}
    for label, group in zip(labels, groups, strict=True):
        owners.setdefault(str(label), set()).add(str(group))
    return {c: next(iter(g)) for c, g in sorted(owners.items()) if len(g) == 1}


def cross_validate_groups(names: Sequence[str], features: npt.ArrayLike,
                          labels: Sequence[str], groups: Sequence[str],
                          config: KnnConfig | None = None,
                          ks: Sequence[int] = K_RANGE) -> Evaluation:
    """Return leave-one-group-out results for every k (``folds`` = the number of groups).

    Each group (bag or walk) is held out in turn and classified by a model fitted on the
    others (standardisation included). A k larger than a training set raises.
    """
    config = config or KnnConfig()
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(labels, dtype=str)
    if len(groups) != len(y):
        raise FrogTerrainError(f'{len(groups)} groups for {len(y)} rows')
    check_classes(y, min_per_class=1)
    fold, group_names = group_folds(groups)
    ks = tuple(int(k) for k in ks)
    classes = tuple(sorted(set(y.tolist())))
    confusion = np.zeros((len(ks), len(classes), len(classes)), dtype=np.int64)
    k_max = max(ks)
    for f, group in enumerate(group_names):
        train = fold != f
        test = ~train
        model = WeightedKnn(names, x[train], y[train].tolist(), config)
        if k_max > model.n_samples:
            raise FrogTerrainError(f'k = {k_max} exceeds the {model.n_samples} training rows '
                                   f'left when group {group!r} is held out')
        _, idx = model.neighbours(x[test], k_max)
        for i, k in enumerate(ks):
            confusion[i] += _tally(classes, y[test].tolist(), model.vote(idx, k).labels)
    return _summary(classes, ks, confusion, len(group_names), len(y))


def train_equals_test(names: Sequence[str], features: npt.ArrayLike, labels: Sequence[str],
                      config: KnnConfig | None = None, ks: Sequence[int] = K_RANGE,
                      include_self: bool = True) -> Evaluation:
    """Return the results of training and testing on the same rows, as the paper did.

    ``include_self`` True: each query votes with its own copy among its k neighbours (at
    distance 0, the largest rank weight), which makes k = 2 (and k = 1) right by construction.
    False: the query's own row is left out of its neighbours (leave-one-out over the same
    rows); its near twins (rows of the same robot) still vote.
    """
    config = config or KnnConfig()
    y = np.asarray(labels, dtype=str)
    ks = tuple(int(k) for k in ks)
    model = WeightedKnn(names, features, y.tolist(), config)
    classes = model.classes
    extra = 0 if include_self else 1
    if max(ks) + extra > model.n_samples:
        raise FrogTerrainError(f'k = {max(ks)} needs more than the {model.n_samples} rows')
    _, idx = model.neighbours(features, max(ks) + extra)
    if not include_self:
        # Drop each row's own index (it is first, or tied at distance 0 with a duplicate).
        own = idx == np.arange(len(y))[:, None]
        keep = ~own
        keep[own.sum(axis=1) == 0, -1] = False  # own row not returned: drop the farthest
        idx = idx[keep].reshape(len(y), max(ks))
    confusion = np.zeros((len(ks), len(classes), len(classes)), dtype=np.int64)
    for i, k in enumerate(ks):
        confusion[i] = _tally(classes, y.tolist(), model.vote(idx, k).labels)
    return _summary(classes, ks, confusion, 0, len(y))


def held_out_votes(names: Sequence[str], features: npt.ArrayLike, labels: Sequence[str],
                   groups: Sequence[int], config: KnnConfig | None = None, k: int = 3,
                   n_folds: int = 5, seed: int = 0) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return, per row, its grouped cross-validated vote share, correctness and nearest distance.

    The inputs of ``knn.fit_calibration``: (n,) share of the predicted class, (n,) 1.0 when the
    prediction was right, (n,) eq. (19) distance to the nearest training row of the fold model.
    """
    config = config or KnnConfig()
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(labels, dtype=str)
    fold = grouped_folds(y, groups, n_folds, seed)
    share = np.empty(len(y))
    correct = np.empty(len(y))
    nearest = np.empty(len(y))
    for f in range(n_folds):
        test = fold == f
        model = WeightedKnn(names, x[~test], y[~test].tolist(), config)
        dist, idx = model.neighbours(x[test], k)
        pred = model.vote(idx, k)
        share[test] = pred.confidence
        correct[test] = np.asarray(pred.labels) == y[test]
        nearest[test] = dist[:, 0]
    return share, correct, nearest


__all__ = ['Evaluation', 'K_RANGE', 'check_classes', 'cross_validate', 'cross_validate_groups',
           'group_folds', 'grouped_folds', 'held_out_votes', 'score_predictions',
           'stratified_folds', 'train_equals_test', 'unseen_classes']
