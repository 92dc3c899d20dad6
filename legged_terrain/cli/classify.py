"""``legged-terrain classify``: train, apply and evaluate the substrate classifier; build tables.

- ``fit FEATURES.csv --model MODEL [--k K] [--params-file P]``: train on a labelled table, write
  the model file (recording the description and feature layout of ``P``'s feature extractor,
  or what the table's columns show);
- ``predict FEATURES.csv --model MODEL``: print one label per row ('unknown' for a row with a
  missing or non-finite feature, counted on stderr);
- ``evaluate FEATURES.csv [--cv FOLDS|group] [--format text|json]``: cross-validated mean
  per-class accuracy for k = 2..10 (stratified folds, or leave-one-group-out over the table's
  ``group`` column) and the confusion matrix at the best k; with ``--model MODEL`` the saved
  model's accuracy on the table instead;
- ``collect BAG... --out FEATURES.csv (--label LABEL | --label-topic TOPIC) [--params-file P]``:
  per-step feature rows from bags (the feature_extractor's core with ``P``'s parameters, message
  time), labelled from a flag or from the ground-truth topic, with a ``group`` column (the bag).

``predict`` and ``evaluate --model`` refuse a model trained for another layout than the
table's (and, with ``--params-file``, than the parameters'), in one line naming what differs.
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
from frog_terrain.knn import DEFAULT_GROUP_WEIGHTS, KnnConfig, WeightedKnn, feature_group
from legged_terrain.cli.checks import load_robot, one_line, refuse_overwrite, same_path


def _weights(pairs: list[str] | None, names: tuple[str, ...] | None = None) -> dict[str, float]:
    """Parse ``GROUP=WEIGHT`` options over the paper's defaults.

    With the table's feature ``names``, a group that none of them is in is refused: a
    misspelt group would leave its features at their default weight without a word.
    """
    weights = dict(DEFAULT_GROUP_WEIGHTS)
    groups = sorted({feature_group(n) for n in names}) if names is not None else None
    for pair in pairs or []:
        group, sep, value = pair.partition('=')
        if not sep or not group:
            raise FrogTerrainError(f'--weight expects GROUP=WEIGHT, got {pair!r}')
        if groups is not None and group not in groups:
            raise FrogTerrainError(f'--weight {pair}: no feature of the table is in group '
                                   f'{group!r} (its groups: {", ".join(groups)})')
        try:
            weights[group] = float(value)
        except ValueError:
            raise FrogTerrainError(f'--weight {pair!r}: {value!r} is not a number') from None
    return weights


def _config(args: argparse.Namespace, names: tuple[str, ...], k: int = 3) -> KnnConfig:
    """Build the kNN settings from the common options, for a table of feature ``names``."""
    return KnnConfig(k=k, m=args.m, group_weights=_weights(args.weight, names))


def _usable(table: FeatureCsv) -> list[str]:
    """Return the labels of a table's kept rows; raise when no row is usable."""
    labels = list(table.labels or ())
    if not labels:
        raise FrogTerrainError(f'no usable row: {table.dropped} rows dropped for missing or '
                               'non-finite features, none left')
    return labels


def _params_layout(args: argparse.Namespace, names: tuple[str, ...]) -> Any:
    """Return the layout of ``--params-file`` limited to a table's columns, or None.

    ``classify collect`` leaves out of the layout what its bags lack (feet, commands,
    efforts): the same is left out here, as the table's columns show.
    """
    if getattr(args, 'params_file', None) is None:
        return None
    from dataclasses import replace

    from frog_terrain.features import config_from_parameters, layout_from_names
    from legged_terrain.offline.collect import extractor_parameters
    layout = config_from_parameters(extractor_parameters(args.params_file, args.node)).layout
    shown = layout_from_names(names)
    keep = [i for i, leg in enumerate(layout.legs) if leg in shown.legs]
    if not keep:
        raise FrogTerrainError(f'the table has none of the legs {", ".join(layout.legs)} of '
                               f'{args.params_file}')
    return replace(layout, legs=tuple(layout.legs[i] for i in keep),
                   joints=tuple(layout.joints[i] for i in keep),
                   force_scale=tuple(layout.scale[i] for i in keep),
                   commands=layout.commands and shown.commands,
                   currents=layout.currents and shown.currents)


def _checked_model(args: argparse.Namespace, names: tuple[str, ...]) -> Any:
    """Load ``--model`` and refuse it unless trained for the table's (and params') layout."""
    from frog_terrain.features import layout_from_names
    from frog_terrain.model import check_layout, load_model_file
    loaded = load_model_file(args.model)
    try:
        shown = layout_from_names(names)
    except FrogTerrainError:
        shown = None  # not step features: align_features compares the names
    if shown is not None:
        check_layout(loaded, shown, names_only=True, what='the table')
    layout = _params_layout(args, names)
    if layout is not None:
        check_layout(loaded, layout, what=str(args.params_file))
    if loaded.leg_frame:
        raise FrogTerrainError(f"{args.model}: the model classifies in the moving leg's frame "
                               f'({", ".join(loaded.leg_frame)}; frog_terrain.live_training), '
                               'which a table does not give: use it with the '
                               'substrate_classifier node')
    return loaded.model


def _fit(args: argparse.Namespace) -> int:
    """Run ``classify fit``."""
    from frog_terrain.dataset import read_feature_csv
    from frog_terrain.model import align_features, save_model
    refuse_overwrite([('--model', args.model)], [args.features])
    table = read_feature_csv(args.features)
    layout = _params_layout(args, table.names)
    names, features = table.names, table.features
    if layout is not None:
        try:
            features = align_features(layout.names, names, features)
        except FrogTerrainError as error:
            raise FrogTerrainError(f'the table was not collected with the layout of '
                                   f'{args.params_file}: {error}') from None
        names = layout.names
    if table.dropped:
        print(f'dropped {table.dropped} rows with missing or non-finite features (lines '
              f'{", ".join(map(str, table.dropped_lines[:10]))}'
              f'{"..." if table.dropped > 10 else ""})', file=sys.stderr)
    counts = check_classes(_usable(table))
    if args.k > len(table.labels or ()):
        raise FrogTerrainError(f'--k {args.k} exceeds the {len(table.labels or ())} rows')
    _check_spread(names, features)
    model = WeightedKnn(names, features, list(table.labels or ()),
                       _config(args, names, args.k))
    model_id = save_model(args.model, model, layout)
    print(f'trained on {model.n_samples} rows, {len(table.names)} features, classes '
          f'{", ".join(f"{c} ({n})" for c, n in counts.items())}; k = {args.k}, m = {args.m}')
    print(f'wrote {args.model} (model id {model_id[:16]})')
    return 0


def _check_spread(names: list[str], features: Any) -> None:
    """Refuse a table none of whose features varies; name on stderr those that do not.

    A constant feature tells no class from another: with all of them constant every query is
    at distance 0 from every row, and the model would answer one class for everything.
    """
    constant = [name for name, column in zip(names, np.asarray(features).T, strict=True)
                if not np.ptp(column) > 0.0]
    if len(constant) == len(names):
        raise FrogTerrainError(f'every feature of the table ({len(names)}) is constant over its '
                               'rows: nothing tells the classes apart')
    if constant:
        print(f'{len(constant)} of {len(names)} features are constant over the table and do not '
              f'count: {", ".join(constant[:10])}{"..." if len(constant) > 10 else ""}',
              file=sys.stderr)


def _predict(args: argparse.Namespace) -> int:
    """Run ``classify predict``."""
    from frog_terrain.dataset import read_feature_csv
    from frog_terrain.model import align_features
    table = read_feature_csv(args.features, require_label=False, keep_nonfinite=True)
    model = _checked_model(args, table.names)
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
    if args.model is not None:
        return _evaluate_model(args, table, labels)
    by_group = args.cv == 'group'
    if by_group:
        from frog_terrain.evaluation import unseen_classes
        if table.groups is None:
            raise FrogTerrainError(f'--cv group needs a group column in {args.features} '
                                   '(classify collect writes one: the bag of each row)')
        counts = check_classes(labels, min_per_class=1)
        group_rows = Counter(table.groups)
        if len(group_rows) < 2:
            raise FrogTerrainError(f'--cv group needs at least 2 groups, the table has '
                                   f'{sorted(group_rows)}')
        smallest_train = len(labels) - max(group_rows.values())
        folds_text = f'leave-one-group-out over {len(group_rows)} groups'
        for cls, group in unseen_classes(labels, table.groups).items():
            print(f'class {cls!r} comes only from group {group!r}: held out, its rows have no '
                  'training row of their class', file=sys.stderr)
    else:
        counts = check_classes(labels)
        smallest_train = len(labels) - int(np.ceil(len(labels) / args.cv))
        folds_text = f'stratified {args.cv}-fold cross-validation (seed {args.seed})'
    # k = 2..10; a k larger than the smallest training fold cannot be evaluated: skip it.
    ks = tuple(k for k in K_RANGE if k <= smallest_train)
    skipped = [k for k in K_RANGE if k not in ks]
    if not ks:
        raise FrogTerrainError(f'too few rows ({len(labels)}) for k = 2 with '
                               f'{folds_text}')
    if skipped:
        print(f'k = {", ".join(map(str, skipped))} skipped: the training folds hold only '
              f'{smallest_train} rows', file=sys.stderr)
    if by_group:
        from frog_terrain.evaluation import cross_validate_groups
        ev = cross_validate_groups(table.names, table.features, labels, table.groups or (),
                                   _config(args, table.names), ks)
    else:
        ev = cross_validate(table.names, table.features, labels, _config(args, table.names), ks,
                            args.cv, args.seed)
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
            'folds': ev.folds, 'cv': args.cv, 'seed': args.seed, 'n_samples': ev.n_samples,
            'n_features': len(table.names), 'dropped_rows': table.dropped,
            'm': args.m, 'group_weights': _weights(args.weight),
        }
        print(json.dumps(result, indent=2))
        return 0
    print(f'{ev.n_samples} rows, {len(table.names)} features, {len(ev.classes)} classes; '
          f'{folds_text}')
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


def _evaluate_model(args: argparse.Namespace, table: FeatureCsv, labels: list[str]) -> int:
    """Run ``classify evaluate --model``: the saved model's accuracy on a labelled table."""
    from frog_terrain.evaluation import score_predictions
    from frog_terrain.model import align_features
    model = _checked_model(args, table.names)
    x = align_features(model.names, table.names, table.features)
    ev = score_predictions(model.classes, labels, model.predict(x).labels, model.config.k)
    recall = np.diag(ev.recall_matrix(model.config.k))
    if args.format == 'json':
        print(json.dumps({'model': str(args.model), 'k': model.config.k,
                          'accuracy': float(ev.mean_recall[0]),
                          'overall_accuracy': float(ev.accuracy[0]),
                          'classes': list(ev.classes),
                          'recall_by_class': dict(zip(ev.classes, map(float, recall),
                                                      strict=True)),
                          'confusion_matrix': ev.confusion[0].tolist(),
                          'n_samples': ev.n_samples}, indent=2))
        return 0
    print(f'model {args.model} (k = {model.config.k}) on {ev.n_samples} rows: '
          f'{100 * ev.mean_recall[0]:.2f} % mean per-class accuracy '
          f'({100 * ev.accuracy[0]:.2f} % overall)')
    for c, r in zip(ev.classes, recall, strict=True):
        print(f'  {c}: {100 * r:.1f} %')
    return 0


def _collect(args: argparse.Namespace) -> int:
    """Run ``classify collect``."""
    from frog_terrain.dataset import write_feature_csv
    from legged_terrain.offline.collect import collect_bags
    if (args.label is None) == (args.label_topic is None):
        raise FrogTerrainError('give exactly one of --label LABEL or --label-topic TOPIC')
    from legged_terrain.offline.collect import extractor_parameters
    refuse_overwrite([('--out', args.out)], args.bags)
    for i, bag in enumerate(args.bags):   # the same walk twice: each of its steps counted twice
        twice = [b for b in args.bags[:i] if same_path(bag, b) or same_path(b, bag)]
        if twice:
            raise FrogTerrainError(f'bag {bag} is given twice (also as {twice[0]}): its rows '
                                   'would count twice')
    parameters: dict[str, Any] = {}
    node = args.node
    contact = None
    if args.robot is not None:  # the description's, under the parameters file's section
        from hade_impedance.contact import ContactConfig
        from legged_terrain.description import feature_parameters
        spec = load_robot(args.robot, 'legged-terrain classify collect')
        parameters = feature_parameters(spec.description)
        node = node or f'{spec.robot}_feature_extractor'
        # A raw bag has no <leg>/contact: its contacts as the description's detector finds them.
        contact = ContactConfig(**spec.description.contact)
    if args.params_file is not None:
        parameters.update(extractor_parameters(args.params_file, node))
    result = collect_bags(args.bags, label=args.label, label_topic=args.label_topic,
                          window_s=args.window_s, touchdown_source=args.touchdown_source,
                          namespace=args.namespace, progress=lambda m: print(m, file=sys.stderr),
                          parameters=parameters, contact=contact)
    if not result.labels:
        raise FrogTerrainError('no labelled step window found in the bags '
                               f'(drops: {dict(result.drops) or "none"})')
    write_feature_csv(args.out, result.names, result.features, result.labels, result.groups)
    per_class = Counter(result.labels)
    print(f'wrote {len(result.labels)} rows to {args.out} '
          f'({", ".join(f"{c}: {n}" for c, n in sorted(per_class.items()))})')
    if result.drops:
        print(f'dropped: {dict(result.drops)}', file=sys.stderr)
    return 0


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


def _folds(text: str) -> int | str:
    """Parse a number of folds >= 2, or 'group' (leave one group out)."""
    if text == 'group':
        return text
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


def _params(parser: argparse.ArgumentParser, what: str) -> None:
    """Add ``--params-file`` and ``--node`` (the feature extractor's section)."""
    parser.add_argument('--params-file', default=None,
                        help=f'ROS parameters file: {what}')
    parser.add_argument('--node', default=None,
                        help='its section to read (default: the one ending with '
                             'feature_extractor, and /**)')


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
    _params(fit, 'the feature layout to record in the model (default: what the columns show)')
    _common(fit)
    fit.set_defaults(func=_guard(_fit))
    predict = sub.add_parser('predict', help='print one label per row of a feature CSV')
    predict.add_argument('features', help="CSV with the model's feature columns")
    predict.add_argument('--model', required=True, help='model file (.npz)')
    predict.add_argument('--k', type=_positive_int, default=None,
                         help="neighbours (default: the model's k)")
    _params(predict, "refuse a model trained for another layout than this file's")
    predict.set_defaults(func=_guard(_predict))
    evaluate = sub.add_parser('evaluate', help='stratified cross-validated accuracy, k = 2..10')
    evaluate.add_argument('features', help='labelled feature CSV')
    evaluate.add_argument('--cv', type=_folds, default=5,
                          help="folds (default 5), or 'group': leave one group (bag) out")
    evaluate.add_argument('--model', default=None,
                          help='score this saved model on the table instead of '
                               'cross-validating')
    _params(evaluate, 'with --model: refuse a model trained for another layout')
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
    collect.add_argument('--window-s', type=float, default=None,
                         help="window after touchdown, s (default: the parameters', 2.2)")
    collect.add_argument('--touchdown-source', choices=('force', 'contact'), default=None,
                         help="touchdowns from the foot force or <leg>/contact (default: the "
                              "parameters', force)")
    _params(collect, "the feature extractor's parameters (layout, window, thresholds)")
    collect.add_argument('--namespace', default='', help='topic namespace of the bag')
    collect.add_argument('--robot', metavar='NAME|PATH.yaml', default=None,
                         help='robot of the bags: the feature layout, rate and window of its '
                              'description (a shipped robot or a description file), under '
                              "--params-file's section <robot>_feature_extractor")
    collect.set_defaults(func=_guard(_collect))
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


__all__ = ['register']
