"""``legged-terrain classify``: train, apply and evaluate the substrate classifier; build tables.

- ``fit FEATURES.csv --model MODEL [--k K]``: train on a labelled table, write the model file;
- ``predict FEATURES.csv --model MODEL``: print one label per row ('unknown' for a row with a
  missing or non-finite feature, counted on stderr);
- ``evaluate FEATURES.csv [--cv FOLDS] [--format text|json]``: stratified cross-validated mean
  per-class accuracy for k = 2..10 and the confusion matrix at the best k;
- ``collect BAG... --out FEATURES.csv (--label LABEL | --label-topic TOPIC)``: per-step feature
  rows from bags (the feature_extractor's core, message time), labelled from a flag or from the
  ground-truth topic.
"""

import argparse
from collections import Counter
from collections.abc import Callable
import json
import sys
from typing import Any

import numpy as np

from frog_terrain.dataset import FeatureCsv
from frog_terrain.errors import FrogTerrainError
from frog_terrain.evaluation import K_RANGE, check_classes, cross_validate
from frog_terrain.knn import DEFAULT_GROUP_WEIGHTS, KnnConfig, WeightedKnn
from legged_terrain.cli.checks import load_robot, one_line, refuse_overwrite


def _weights(pairs: list[str] | None) -> dict[str, float]:
    """Parse ``GROUP=WEIGHT`` options over the paper's defaults."""
    weights = dict(DEFAULT_GROUP_WEIGHTS)
    for pair in pairs or []:
        group, sep, value = pair.partition('=')
        if not sep or not group:
            raise FrogTerrainError(f'--weight expects GROUP=WEIGHT, got {pair!r}')
        try:
            weights[group] = float(value)
        except ValueError:
            raise FrogTerrainError(f'--weight {pair!r}: {value!r} is not a number') from None
    return weights


def _config(args: argparse.Namespace, k: int = 3) -> KnnConfig:
    """Build the kNN settings from the common options."""
    return KnnConfig(k=k, m=args.m, group_weights=_weights(args.weight))


def _usable(table: FeatureCsv) -> list[str]:
    """Return the labels of a table's kept rows; raise when no row is usable."""
    labels = list(table.labels or ())
    if not labels:
        raise FrogTerrainError(f'no usable row: {table.dropped} rows dropped for missing or '
                               'non-finite features, none left')
    return labels


def _fit(args: argparse.Namespace) -> int:
    """Run ``classify fit``."""
    from frog_terrain.dataset import read_feature_csv
    from frog_terrain.model import save_model
    refuse_overwrite([('--model', args.model)], [args.features])
    table = read_feature_csv(args.features)
    if table.dropped:
        print(f'dropped {table.dropped} rows with missing or non-finite features (lines '
              f'{", ".join(map(str, table.dropped_lines[:10]))}'
              f'{"..." if table.dropped > 10 else ""})', file=sys.stderr)
    counts = check_classes(_usable(table))
    if args.k > len(table.labels or ()):
        raise FrogTerrainError(f'--k {args.k} exceeds the {len(table.labels or ())} rows')
    model = WeightedKnn(table.names, table.features, list(table.labels or ()),
                        _config(args, args.k))
    model_id = save_model(args.model, model)
    print(f'trained on {model.n_samples} rows, {len(table.names)} features, classes '
          f'{", ".join(f"{c} ({n})" for c, n in counts.items())}; k = {args.k}, m = {args.m}')
    print(f'wrote {args.model} (model id {model_id[:16]})')
    return 0


def _predict(args: argparse.Namespace) -> int:
    """Run ``classify predict``."""
    from frog_terrain.dataset import read_feature_csv
    from frog_terrain.model import align_features, load_model
    model, _ = load_model(args.model)
    table = read_feature_csv(args.features, require_label=False, keep_nonfinite=True)
    x = align_features(model.names, table.names, table.features)
    if args.k is not None and args.k > model.n_samples:
        raise FrogTerrainError(f"--k {args.k} exceeds the model's {model.n_samples} "
                               'training rows')
    # Missing, non-finite, or so large (near 1e308) that the distances overflow: 'unknown'.
    ok = model.usable(x) if len(x) else np.zeros(0, dtype=bool)
    labels = np.full(len(x), 'unknown', dtype=object)
    if ok.any():
        labels[ok] = model.predict(x[ok], args.k).labels
    out = sys.stdout
    for label in labels:
        out.write(f'{label}\n')
    if (~ok).any():
        print(f'{int((~ok).sum())} rows had missing, non-finite or out-of-range features: '
              'labelled unknown', file=sys.stderr)
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    """Run ``classify evaluate``."""
    from frog_terrain.dataset import read_feature_csv
    table = read_feature_csv(args.features)
    labels = _usable(table)
    if table.dropped:
        print(f'dropped {table.dropped} rows with missing or non-finite features',
              file=sys.stderr)
    counts = check_classes(labels)
    # k = 2..10; a k larger than the smallest training fold cannot be evaluated: skip it.
    smallest_train = len(labels) - int(np.ceil(len(labels) / args.cv))
    ks = tuple(k for k in K_RANGE if k <= smallest_train)
    skipped = [k for k in K_RANGE if k not in ks]
    if not ks:
        raise FrogTerrainError(f'too few rows ({len(labels)}) for k = 2 with {args.cv} folds')
    if skipped:
        print(f'k = {", ".join(map(str, skipped))} skipped: the training folds hold only '
              f'{smallest_train} rows', file=sys.stderr)
    ev = cross_validate(table.names, table.features, labels, _config(args), ks, args.cv,
                        args.seed)
    best = ev.best_index
    matrix = ev.confusion[best]
    if args.format == 'json':
        result = {
            'accuracy_by_k': {str(k): float(a) for k, a in zip(ev.ks, ev.mean_recall,
                                                                  strict=True)},
            'best_k': ev.best_k, 'best_accuracy': float(ev.mean_recall[best]),
            'overall_accuracy_by_k': {str(k): float(a) for k, a in zip(ev.ks, ev.accuracy,
                                                                          strict=True)},
            'accuracy': "mean per-class recall (the paper's average correct rate)",
            'classes': list(ev.classes), 'class_counts': counts,
            'confusion_matrix': matrix.tolist(),
            'confusion_matrix_rows': 'true class; columns: predicted class',
            'skipped_k': skipped,
            'folds': args.cv, 'seed': args.seed, 'n_samples': ev.n_samples,
            'n_features': len(table.names), 'dropped_rows': table.dropped,
            'm': args.m, 'group_weights': _weights(args.weight),
        }
        print(json.dumps(result, indent=2))
        return 0
    print(f'{ev.n_samples} rows, {len(table.names)} features, {len(ev.classes)} classes; '
          f'stratified {args.cv}-fold cross-validation (seed {args.seed})')
    print('mean per-class accuracy (overall accuracy) by k:')
    for k, a, o in zip(ev.ks, ev.mean_recall, ev.accuracy, strict=True):
        mark = '  <- best' if k == ev.best_k else ''
        print(f'  k = {k:2d}: {100 * a:6.2f} % ({100 * o:6.2f} %){mark}')
    print(f'confusion matrix at k = {ev.best_k} (rows: true, columns: predicted, % of row):')
    width = max(6, *(len(c) for c in ev.classes))
    print(' ' * (width + 2) + ''.join(f'{c:>{width + 2}}' for c in ev.classes))
    shares = ev.recall_matrix(ev.best_k)
    for c, row in zip(ev.classes, shares, strict=True):
        print(f'  {c:<{width}}' + ''.join(f'{100 * v:>{width + 2}.1f}' for v in row))
    return 0


def _collect(args: argparse.Namespace) -> int:
    """Run ``classify collect``."""
    from frog_terrain.dataset import write_feature_csv
    from legged_terrain.offline.collect import collect_bags
    if (args.label is None) == (args.label_topic is None):
        raise FrogTerrainError('give exactly one of --label LABEL or --label-topic TOPIC')
    refuse_overwrite([('--out', args.out)], args.bags)
    config = None if args.robot is None else _extractor_config(
        load_robot(args.robot, 'legged-terrain classify collect'))
    result = collect_bags(args.bags, label=args.label, label_topic=args.label_topic,
                          window_s=args.window_s, touchdown_source=args.touchdown_source,
                          namespace=args.namespace, config=config,
                          progress=lambda m: print(m, file=sys.stderr))
    if not result.labels:
        raise FrogTerrainError('no labelled step window found in the bags '
                               f'(drops: {dict(result.drops) or "none"})')
    write_feature_csv(args.out, result.names, result.features, result.labels)
    per_class = Counter(result.labels)
    print(f'wrote {len(result.labels)} rows to {args.out} '
          f'({", ".join(f"{c}: {n}" for c, n in sorted(per_class.items()))})')
    if result.drops:
        print(f'dropped: {dict(result.drops)}', file=sys.stderr)
    return 0


def _extractor_config(spec: Any) -> Any:
    """Return the feature extractor's ExtractorConfig for a robot's graph (its description)."""
    from frog_terrain.features import ExtractorConfig, FeatureConfig, FsrCalibration
    description = spec.description
    fsr = description.legs[0].force.fsr
    features = FeatureConfig() if fsr is None else FeatureConfig(
        force_threshold_v=fsr.threshold_v, fsr=FsrCalibration(fsr.supply_v, fsr.half_force_n))
    return ExtractorConfig(legs=description.leg_names, joints=description.feature_joints(),
                           sample_rate_hz=description.joint_states_hz, features=features)


def _guard(func: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Turn FrogTerrainError, a bag error, CliError or OSError into one line and status 1."""
    def run(args: argparse.Namespace) -> int:
        try:
            return func(args)
        except (ValueError, OSError) as error:  # FrogTerrainError, BagError, CliError
            print(f'error: {one_line(error)}', file=sys.stderr)
            return 1
    return run


def _positive_int(text: str) -> int:
    """Parse an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be >= 1, got {value}')
    return value


def _folds(text: str) -> int:
    """Parse a number of folds >= 2."""
    value = _positive_int(text)
    if value < 2:
        raise argparse.ArgumentTypeError(f'cross-validation needs >= 2 folds, got {value}')
    return value


def _exponent(text: str) -> float:
    """Parse a Minkowski exponent >= 1."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not np.isfinite(value) or value < 1.0:
        raise argparse.ArgumentTypeError(f'm must be >= 1, got {value}')
    return value


def _common(parser: argparse.ArgumentParser) -> None:
    """Add the distance options shared by fit and evaluate."""
    parser.add_argument('--m', type=_exponent, default=2.0,
                        help='Minkowski exponent of eq. (19) (default 2)')
    parser.add_argument('--weight', action='append', metavar='GROUP=W',
                        help='eq. (19) weight of a feature group (defaults force=0.6, error=0.4, '
                             'current=0.4, any other group 1); repeatable')


def register(subparsers: Any) -> None:
    """Add ``classify`` with fit, predict, evaluate and collect."""
    parser = subparsers.add_parser(
        'classify', help='substrate classifier (FROG-I): fit, predict, evaluate, collect',
        description='Multilevel weighted kNN substrate classification (FROG-I paper, eq. 19).')
    sub = parser.add_subparsers(title='actions', metavar='ACTION')
    fit = sub.add_parser('fit', help='train a model on a labelled feature CSV')
    fit.add_argument('features', help='CSV: a label column and <group>_<name> feature columns')
    fit.add_argument('--model', required=True, help='model file to write (.npz)')
    fit.add_argument('--k', type=_positive_int, default=3, help='neighbours (default 3)')
    _common(fit)
    fit.set_defaults(func=_guard(_fit))
    predict = sub.add_parser('predict', help='print one label per row of a feature CSV')
    predict.add_argument('features', help="CSV with the model's feature columns")
    predict.add_argument('--model', required=True, help='model file (.npz)')
    predict.add_argument('--k', type=_positive_int, default=None,
                         help="neighbours (default: the model's k)")
    predict.set_defaults(func=_guard(_predict))
    evaluate = sub.add_parser('evaluate', help='stratified cross-validated accuracy, k = 2..10')
    evaluate.add_argument('features', help='labelled feature CSV')
    evaluate.add_argument('--cv', type=_folds, default=5, help='folds (default 5)')
    evaluate.add_argument('--format', choices=('text', 'json'), default='text')
    evaluate.add_argument('--seed', type=int, default=0, help='fold assignment seed')
    _common(evaluate)
    evaluate.set_defaults(func=_guard(_evaluate))
    collect = sub.add_parser('collect', help='per-step labelled feature rows from bags')
    collect.add_argument('bags', nargs='+', help='bag directories or .mcap/.db3 files')
    collect.add_argument('--out', required=True, help='CSV to write')
    collect.add_argument('--label', default=None, help='label of every row')
    collect.add_argument('--label-topic', default=None,
                         help='TerrainGroundTruth topic giving the label (e.g. '
                              '/ground_truth/terrain)')
    collect.add_argument('--window-s', type=float, default=2.2,
                         help='window after touchdown, s (default 2.2)')
    collect.add_argument('--touchdown-source', choices=('force', 'contact'), default='force',
                         help='touchdowns from the foot force (default) or <leg>/contact')
    collect.add_argument('--namespace', default='', help='topic namespace of the bag')
    collect.add_argument('--robot', metavar='NAME|PATH.yaml', default=None,
                         help='robot of the bags: its legs, joints and rates (a shipped robot '
                              "or a robot description file; default FROG-I's)")
    collect.set_defaults(func=_guard(_collect))
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


__all__ = ['register']
