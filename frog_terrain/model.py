"""The classifier's model file: a versioned .npz (no pickle) with a JSON header, checked on load.

Layout (``numpy.savez`` with ``allow_pickle=False`` on load):

- ``header``: UTF-8 JSON as uint8 bytes: ``format`` ('legged_terrain.frog_knn'), ``version`` (1),
  ``feature_names``, ``groups`` (group of each feature), ``group_weights``, ``default_weight``,
  ``m``, ``k``, ``classes``, ``n_samples``, ``layout`` (the robot description's name and the
  feature layout the model was trained for, ``FeatureLayout.to_dict``, with ``from_names``
  true when only the feature names told it), ``content_sha256`` (hash of the arrays below and
  of the defining header fields, the layout included); optionally ``calibration``
  (``shares``, ``accuracy``, ``max_distance``: see ``knn.Calibration``; hashed with the rest
  when present);
- ``features`` (n, d) float64 training rows; ``labels`` (n,) int64 class indices;
- ``mean``, ``std`` (d,) float64 standardisation.

A file without ``layout`` (written before layouts existed, like the shipped
``frog_default_model.npz``) loads as FROG-I's layout when its features are FROG-I's, else as
the layout its feature names show. :func:`check_layout` refuses a model trained for another
layout in one line naming what differs.

Every way a file can be unusable (missing, truncated, not a zip, another format or version,
inconsistent shapes, hash mismatch, non-finite values) raises ``FrogTerrainError`` saying which.
"""

from collections.abc import Sequence
from dataclasses import dataclass
import hashlib
import json
import os
from pathlib import Path
import zipfile

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import (
    FROG_LAYOUT,
    FeatureLayout,
    layout_differences,
    layout_from_names,
)
from frog_terrain.knn import Calibration, KnnConfig, WeightedKnn, feature_group

FORMAT_NAME = 'legged_terrain.frog_knn'
FORMAT_VERSION = 1
_ARRAYS = ('features', 'labels', 'mean', 'std')


def _content_hash(arrays: dict[str, npt.NDArray[np.generic]], header: dict) -> str:
    """Return the SHA-256 of the arrays and of the header fields that define the model."""
    digest = hashlib.sha256()
    for key in _ARRAYS:
        a = np.ascontiguousarray(arrays[key])
        digest.update(key.encode())
        digest.update(str(a.dtype).encode())
        digest.update(str(a.shape).encode())
        digest.update(a.tobytes())
    defining = {k: header[k] for k in ('feature_names', 'group_weights', 'default_weight', 'm',
                                       'k', 'classes')}
    if 'layout' in header:  # files from before layouts keep their hash
        defining['layout'] = header['layout']
    if 'calibration' in header:  # optional: models without one keep their hash
        defining['calibration'] = header['calibration']
    if 'leg_frame' in header:  # optional: fixed-frame models keep their hash
        defining['leg_frame'] = header['leg_frame']
    digest.update(json.dumps(defining, sort_keys=True).encode())
    return digest.hexdigest()


@dataclass(frozen=True)
class ModelFile:
    """A loaded model file.

    Attributes:
        model: the classifier.
        model_id: its content hash.
        layout: the robot description and feature layout it was trained for (None for a
            table of other columns than step features).
        layout_from_names: True when the layout is only what the feature names show (legs,
            joints, groups; force units and scale unknown): compared by names only.
        leg_frame: the gait order of the legs when the model classifies vectors in the moving
            leg's frame (``frog_terrain.classifier_frame``), () for the fixed frame.
    """

    model: WeightedKnn
    model_id: str
    layout: FeatureLayout | None
    layout_from_names: bool
    leg_frame: tuple[str, ...] = ()


def save_model(path: str | os.PathLike[str], model: WeightedKnn,
               layout: FeatureLayout | None = None, leg_frame: Sequence[str] = ()) -> str:
    """Write ``model`` to ``path`` (written to a temporary file, then renamed); return its id.

    ``layout``: the description and feature layout it was trained for (default: what the
    feature names show, recorded as such); its feature names must be the model's.
    """
    if layout is not None and layout.names != model.names:
        raise FrogTerrainError(
            f'the layout gives {len(layout.names)} features, the model has '
            f'{len(model.names)}: the table was not collected with this layout')
    # Without a layout: FROG-I's for FROG-I's features (as files from before layouts load),
    # else what the names show, recorded as such.
    from_names = layout is None and model.names != FROG_LAYOUT.names
    if layout is None:
        layout = _layout_of_names(model.names)
    arrays = {'features': model.features.astype(np.float64),
              'labels': model.label_index.astype(np.int64),
              'mean': model.mean.astype(np.float64), 'std': model.std.astype(np.float64)}
    cfg = model.config
    header = {
        'format': FORMAT_NAME, 'version': FORMAT_VERSION,
        'feature_names': list(model.names),
        'groups': [feature_group(n) for n in model.names],
        'group_weights': {str(k): float(v) for k, v in cfg.group_weights.items()},
        'default_weight': float(cfg.default_weight), 'm': float(cfg.m), 'k': int(cfg.k),
        'classes': list(model.classes), 'n_samples': model.n_samples,
        'layout': None if layout is None else {**layout.to_dict(), 'from_names': from_names},
    }
    if leg_frame:
        header['leg_frame'] = [str(leg) for leg in leg_frame]
    if model.calibration is not None:
        cal = model.calibration
        header['calibration'] = {'shares': list(cal.shares), 'accuracy': list(cal.accuracy),
                                 'max_distance': float(cal.max_distance)}
    header['content_sha256'] = _content_hash(arrays, header)
    blob = np.frombuffer(json.dumps(header, sort_keys=True).encode('utf-8'), dtype=np.uint8)
    path = Path(path)
    tmp = path.with_name(path.name + '.tmp')
    if path.is_dir():
        raise FrogTerrainError(f'model path {str(path)!r} is a directory, expected a file name')
    try:
        with open(tmp, 'wb') as stream:
            np.savez_compressed(stream, header=blob, **arrays)
        os.replace(tmp, path)
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise FrogTerrainError(f'cannot write model {str(path)!r}: {error.strerror}') from None
    return header['content_sha256']


def _layout_of_names(names: Sequence[str]) -> FeatureLayout | None:
    """Return FROG-I's layout for its feature names, else the layout the names show.

    None when the names are not step features (a table of other columns).
    """
    if tuple(names) == FROG_LAYOUT.names:
        return FROG_LAYOUT
    try:
        return layout_from_names(names)
    except FrogTerrainError:
        return None


def load_model(path: str | os.PathLike[str]) -> tuple[WeightedKnn, str]:
    """Load and check a model file; return the classifier and its id (content hash)."""
    loaded = load_model_file(path)
    return loaded.model, loaded.model_id


def load_model_file(path: str | os.PathLike[str]) -> ModelFile:
    """Load and check a model file; return the classifier, its id and its layout."""
    path = Path(path)
    if not path.is_file():
        raise FrogTerrainError(f'model file {str(path)!r} does not exist (train one with '
                               '"legged-terrain classify fit FEATURES.csv --model MODEL")')
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in ('header',) + _ARRAYS if k not in data.files]
            if missing:
                raise FrogTerrainError(f'{path}: not a {FORMAT_NAME} model (missing '
                                       f'{", ".join(missing)})')
            blob = data['header']
            arrays = {k: data[k] for k in _ARRAYS}
    except FrogTerrainError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as error:
        # numpy takes a file that is neither .npz nor .npy for a pickle, and its message
        # advises loading it unsafely: never the advice for a model file.
        detail = ('neither an .npz nor an .npy file' if 'allow_pickle' in str(error)
                  else str(error))
        raise FrogTerrainError(f'{path}: not a readable model file (truncated or not a '
                               f'{FORMAT_NAME} .npz): {detail}') from None
    try:
        header = json.loads(blob.astype(np.uint8).tobytes().decode('utf-8'))
    except (ValueError, UnicodeDecodeError) as error:
        raise FrogTerrainError(f'{path}: model header is not valid JSON: {error}') from None
    if not isinstance(header, dict) or header.get('format') != FORMAT_NAME:
        raise FrogTerrainError(f'{path}: not a {FORMAT_NAME} model (format '
                               f'{header.get("format") if isinstance(header, dict) else None!r})')
    if header.get('version') != FORMAT_VERSION:
        raise FrogTerrainError(f'{path}: model format version {header.get("version")!r} is not '
                               f'supported (this software reads version {FORMAT_VERSION}); '
                               'retrain with "legged-terrain classify fit"')
    try:
        names = [str(n) for n in header['feature_names']]
        classes = [str(c) for c in header['classes']]
        config = KnnConfig(k=int(header['k']), m=float(header['m']),
                           group_weights={str(k): float(v)
                                          for k, v in header['group_weights'].items()},
                           default_weight=float(header['default_weight']))
        expected_hash = str(header['content_sha256'])
        raw = header.get('calibration')
        calibration = None if raw is None else Calibration(
            tuple(float(v) for v in raw['shares']), tuple(float(v) for v in raw['accuracy']),
            float(raw['max_distance']))
    except (KeyError, TypeError, AttributeError, ValueError, FrogTerrainError) as error:
        raise FrogTerrainError(f'{path}: model header is incomplete or invalid: {error}') from None
    x, labels, mean, std = (arrays[k] for k in _ARRAYS)
    d = len(names)
    if (x.ndim != 2 or x.shape[1] != d or labels.shape != (x.shape[0],) or mean.shape != (d,)
            or std.shape != (d,) or x.dtype != np.float64 or labels.dtype.kind not in 'iu'):
        raise FrogTerrainError(f'{path}: model arrays do not match its {d} feature names')
    if header.get('groups') != [feature_group(n) for n in names]:
        raise FrogTerrainError(f'{path}: model feature groups do not match its feature names')
    if len(labels) and (labels.min() < 0 or labels.max() >= len(classes)):
        raise FrogTerrainError(f'{path}: model labels refer to unknown classes')
    if _content_hash(arrays, header) != expected_hash:
        raise FrogTerrainError(f'{path}: model content does not match its hash (corrupted or '
                               'edited file)')
    if not (np.isfinite(x).all() and np.isfinite(mean).all() and np.isfinite(std).all()):
        raise FrogTerrainError(f'{path}: model holds non-finite values')
    if config.k > x.shape[0]:
        raise FrogTerrainError(f'{path}: model k = {config.k} exceeds its {x.shape[0]} samples')
    model = WeightedKnn(names, x, [classes[i] for i in labels], config, mean=mean, std=std,
                        calibration=calibration)
    if list(model.classes) != sorted(classes) or len(set(labels.tolist())) != len(classes):
        raise FrogTerrainError(f'{path}: model classes are inconsistent with its labels')
    frame = header.get('leg_frame', [])
    if not isinstance(frame, list) or not all(isinstance(leg, str) for leg in frame):
        raise FrogTerrainError(f'{path}: model leg_frame is not a list of leg names')
    frame = tuple(frame)
    if frame:
        from frog_terrain.classifier_frame import frame_permutation
        try:
            for leg in frame:
                frame_permutation(names, frame, leg)
        except FrogTerrainError as error:
            raise FrogTerrainError(f'{path}: model leg_frame does not fit its features: '
                                   f'{error}') from None
    if 'layout' in header and header['layout'] is None:
        return ModelFile(model, expected_hash, None, True, frame)
    record = header.get('layout')
    if record is None:
        return ModelFile(model, expected_hash, _layout_of_names(names),
                         tuple(names) != FROG_LAYOUT.names, frame)
    if not isinstance(record, dict):
        raise FrogTerrainError(f'{path}: model layout is not a record')
    try:
        layout = FeatureLayout.from_dict(record)
    except FrogTerrainError as error:
        raise FrogTerrainError(f'{path}: model layout is invalid: {error}') from None
    return ModelFile(model, expected_hash, layout, bool(record.get('from_names', False)),
                     frame)


def check_layout(loaded: ModelFile, layout: FeatureLayout, names_only: bool = False,
                 what: str = 'this robot') -> None:
    """Raise FrogTerrainError unless the model was trained for ``layout``.

    ``names_only``: ``layout`` comes from feature names (a table), so units and scales are not
    compared; neither are they for a model whose layout came from names.
    """
    trained = loaded.layout
    if trained is None:  # not step features: the feature names are checked on use
        return
    differences = layout_differences(trained, layout,
                                     names_only=names_only or loaded.layout_from_names)
    if differences:
        described = f' {trained.description!r}' if trained.description else ''
        raise FrogTerrainError(
            f'model {loaded.model_id[:12]} was trained for another layout{described} than '
            f'{what}: {"; ".join(differences)} (model vs {what})')


def align_features(model_names: Sequence[str], names: Sequence[str],
                   values: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Reorder ``values`` (n, len(names)) into the model's feature order, by name.

    Raises:
        FrogTerrainError: the names are not exactly the model's (length, missing or extra).
    """
    x = np.atleast_2d(np.asarray(values, dtype=np.float64))
    names = list(names)
    if x.shape[1] != len(names):
        raise FrogTerrainError(f'{x.shape[1]} values for {len(names)} feature names')
    if list(model_names) == names:
        return x
    given = set(names)
    missing = [n for n in model_names if n not in given]
    extra = sorted(given - set(model_names))
    if missing or extra or len(names) != len(model_names):
        raise FrogTerrainError(
            f"feature names differ from the model's ({len(names)} given, {len(model_names)} "
            f'expected; missing {missing[:5]}{"..." if len(missing) > 5 else ""}, extra '
            f'{extra[:5]}{"..." if len(extra) > 5 else ""})')
    index = {n: i for i, n in enumerate(names)}
    return x[:, [index[n] for n in model_names]]


__all__ = ['FORMAT_NAME', 'FORMAT_VERSION', 'ModelFile', 'align_features', 'check_layout',
           'load_model', 'load_model_file', 'save_model']
