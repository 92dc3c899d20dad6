"""Labelled per-step feature rows from rosbag2 bags (``legged-terrain classify collect``).

Reads the source contract's topics (``joint_states``, ``joint_commands``, ``<leg>/foot_wrench``,
optionally ``<leg>/contact``) with ``legged_terrain.bag.bagio`` (rosbags, no rclpy), joins them by
header stamp (``join.SampleJoiner``) and runs the feature_extractor node's core
(``features.StepWindowExtractor``) on message time, so a bag gives exactly the rows the node
publishes with the same parameters (``--params-file``: the feature extractor's section of a ROS
parameters file). Each row is labelled with ``--label`` or with the label of the ground-truth
message (``legged_terrain_msgs/TerrainGroundTruth``) in effect at the window's touchdown, and
carries its ``group``: the bag it comes from.

What the bags do not hold is left out of the layout, and said so (``CollectResult.omitted``):
without ``joint_commands`` no position error features, without efforts in ``joint_states`` no
current features, without ``joint_states`` neither, and a foot whose ``foot_wrench`` is missing
is no leg of the table (the layout holds the feet every bag has; at least one).
"""

from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
import os
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import (
    EXTRACTOR_PARAMETERS,
    NS_PER_S,
    ExtractorConfig,
    FeatureLayout,
    StepWindowExtractor,
    config_from_parameters,
)
from frog_terrain.join import SampleJoiner
from hade_impedance.contact import PHASE_COLLIDING, PHASE_SWING, ContactConfig, LegContacts
from legged_terrain.ros.sensors import FORCE_PARAMETERS, force_readings
from legged_terrain.ros.time import StampError, checked_ns

EXTRACTOR_NODE = 'feature_extractor'
"""Parameters file sections that end with this name are the feature extractor's."""
NODE_ONLY_PARAMETERS = ('clock_jump_back_s', 'clock_jump_forward_s', 'use_sim_time')
"""The feature extractor node's parameters that are not its core's (collect ignores them)."""

TOPIC_TYPES = {'state': 'sensor_msgs/msg/JointState', 'command': 'sensor_msgs/msg/JointState',
               'wrench': 'geometry_msgs/msg/WrenchStamped',
               'contact': 'legged_terrain_msgs/msg/ContactState',
               'truth': 'legged_terrain_msgs/msg/TerrainGroundTruth'}
"""The type each kind of topic read must have."""


def _check_types(path: str | os.PathLike[str], bag_topics: Mapping[str, Any],
                 kinds: Mapping[str, str]) -> None:
    """Raise FrogTerrainError when a topic of the bag read as ``kinds[topic]`` has another type.

    A topic of another type does not decode into the fields read (a JointState's ``effort``).
    """
    for name, kind in kinds.items():
        if name in bag_topics and bag_topics[name].msgtype != TOPIC_TYPES[kind]:
            raise FrogTerrainError(f'{path}: topic {name} is {bag_topics[name].msgtype}, '
                                   f'expected {TOPIC_TYPES[kind]}')


@dataclass(frozen=True)
class CollectResult:
    """Rows collected from bags.

    Attributes:
        names: feature names (the layout's); features: (n, d) values; labels, legs and
        groups (the bag of each row): (n,) each; drops: counts by reason; layout: the layout
        of the rows; omitted: what the bags lacked, one sentence each.
    """

    names: tuple[str, ...]
    features: npt.NDArray[np.float64]
    labels: tuple[str, ...]
    legs: tuple[str, ...]
    drops: Counter
    groups: tuple[str, ...] = ()
    layout: FeatureLayout | None = None
    omitted: tuple[str, ...] = ()


def _stamp_ns(stamp: Any) -> int:
    """Return a rosbags builtin_interfaces/Time as integer nanoseconds.

    Raises:
        StampError: a ``nanosec`` of 10^9 or more (the nodes' drop 'invalid_stamp').
    """
    return checked_ns(int(stamp.sec), int(stamp.nanosec))


def extractor_parameters(path: str | os.PathLike[str],
                         node: str | None = None) -> dict[str, Any]:
    """Return the feature extractor's parameters in a ROS parameters file (YAML).

    The sections merged, in this order: ``/**``, then the one named ``node`` (with or
    without a leading '/'), or else the only section whose name ends with
    ``feature_extractor``. Only the extractor's parameters are kept (others, such as
    ``use_sim_time``, are not the core's).

    Raises:
        FrogTerrainError: unreadable file, not a parameters file, or no or several extractor
            sections (naming them).
    """
    import yaml

    from legged_terrain.description import read_yaml
    path = Path(path)
    try:
        document = read_yaml(path.read_text(encoding='utf-8'))  # as rcl reads it: 1e-3 a number
    except OSError as error:
        raise FrogTerrainError(f'cannot read parameters file {str(path)!r}: '
                               f'{error.strerror}') from None
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise FrogTerrainError(f'{path}: not a YAML parameters file: '
                               f'{str(error).splitlines()[0]}') from None
    if not isinstance(document, dict):
        raise FrogTerrainError(f'{path}: not a ROS parameters file (expected node names '
                               'mapping to ros__parameters)')

    def section(name: str) -> dict[str, Any]:
        body = document.get(name)
        params = body.get('ros__parameters') if isinstance(body, dict) else None
        if not isinstance(params, dict):
            raise FrogTerrainError(f'{path}: section {name!r} has no ros__parameters mapping')
        return params

    values: dict[str, Any] = dict(section('/**')) if '/**' in document else {}
    if node is not None:
        names = [n for n in document if str(n).strip('/') == node.strip('/')]
        if not names:
            raise FrogTerrainError(f'{path}: no section for node {node!r} (sections: '
                                   f'{", ".join(map(str, document))})')
    else:
        names = [n for n in document if str(n).strip('/').endswith(EXTRACTOR_NODE)]
        if len(names) > 1:
            raise FrogTerrainError(f'{path}: several feature extractor sections '
                                   f'({", ".join(map(str, names))}); give --node NAME')
    known = {*EXTRACTOR_PARAMETERS, *FORCE_PARAMETERS[:2], *NODE_ONLY_PARAMETERS}
    for name in names:
        own = section(name)
        # The node's own section: a name it does not declare would be ignored by ROS unsaid.
        unknown = sorted(str(k) for k in own if k not in known)
        if unknown:
            raise FrogTerrainError(f'{path}: section {name!r}: {", ".join(unknown)} '
                                   f'{"is" if len(unknown) == 1 else "are"} no parameter of '
                                   'the feature extractor')
        values.update(own)
    return {k: v for k, v in values.items() if k in EXTRACTOR_PARAMETERS
            or k in FORCE_PARAMETERS[:2]}


def _adapt(config: ExtractorConfig, paths: Sequence[str | os.PathLike[str]], prefix: str,
           progress: Callable[[str], None] | None) -> tuple[ExtractorConfig, tuple[str, ...]]:
    """Return the config limited to what every bag holds, and what was left out."""
    from legged_terrain.bag.bagio import BagError, BagReader
    layout = config.feature_layout
    legs = list(layout.legs)
    commands, currents, states = layout.commands, layout.currents, True
    for path in paths:
        try:
            with BagReader(path) as reader:
                present = set(reader.topics)
                _check_types(path, reader.topics, {
                    f'{prefix}/joint_states': 'state', f'{prefix}/joint_commands': 'command',
                    **{f'{prefix}/{leg}/foot_wrench': 'wrench' for leg in legs}})
                legs = [leg for leg in legs if f'{prefix}/{leg}/foot_wrench' in present]
                commands = commands and f'{prefix}/joint_commands' in present
                states = states and f'{prefix}/joint_states' in present
                if currents and states:
                    first = next(reader.messages([f'{prefix}/joint_states'], decode=True), None)
                    currents = first is not None and len(first.decoded.effort) > 0
        except BagError as error:
            raise FrogTerrainError(str(error)) from None
        if not legs:
            raise FrogTerrainError(
                f'{path}: bag has none of the feet {", ".join(layout.legs)} (topics '
                f'<leg>/foot_wrench under {prefix or "/"}): nothing to collect')
    omitted = []
    missing_legs = [leg for leg in layout.legs if leg not in legs]
    if missing_legs:
        omitted.append(f'feet {", ".join(missing_legs)}: no {prefix}/<leg>/foot_wrench in '
                       'every bag')
    if layout.commands and not (commands and states):
        omitted.append('position error features: no joint_commands (or joint_states) in '
                       'every bag')
    if layout.currents and not (currents and states):
        omitted.append('current features: no joint_states efforts in every bag')
    keep = [layout.legs.index(leg) for leg in legs]
    adapted = replace(layout, legs=tuple(legs),
                      joints=tuple(layout.joints[i] for i in keep),
                      force_scale=tuple(layout.scale[i] for i in keep),
                      commands=layout.commands and commands and states,
                      currents=layout.currents and currents and states)
    if omitted and progress:
        for line in omitted:
            progress(f'left out {line}')
    return replace(config, layout=adapted), tuple(omitted)


def _group_names(paths: Sequence[str | os.PathLike[str]]) -> list[str]:
    """Return one group name per bag: its name, or its path when two bags share a name."""
    names = [Path(p).name.removesuffix('.mcap').removesuffix('.db3') or str(p) for p in paths]
    return [n if names.count(n) == 1 else str(p) for n, p in zip(names, paths, strict=True)]


def _hand_contact(extractor: StepWindowExtractor, leg: str, phase: int, step_index: int,
                  t_ns: int, touchdown_ns: int, drops: Counter) -> None:
    """Give the extractor one phase change of a leg: a lift-off, or a touchdown (its window)."""
    if phase == PHASE_SWING:
        extractor.add_liftoff(leg, t_ns)
    elif phase == PHASE_COLLIDING:
        reason = extractor.add_touchdown(leg, step_index, touchdown_ns)
        if reason and reason != 'duplicate_touchdown':
            drops[reason] += 1


def _contact_events(detect: LegContacts, extractor: StepWindowExtractor, leg: str,
                    stamp_ns: int, force_n: float, drops: Counter) -> None:
    """Step ``leg``'s contact detector; hand its touchdowns and lift-offs to the extractor."""
    _, events = detect.step(leg, stamp_ns / NS_PER_S, force_n)
    for event in events:
        # A lift-off has no touchdown time (NaN); only a touchdown's is read.
        touchdown_ns = (int(round(event.touchdown_t * NS_PER_S))
                        if event.phase == PHASE_COLLIDING else 0)
        _hand_contact(extractor, leg, event.phase, event.step_index,
                      int(round(event.t * NS_PER_S)), touchdown_ns, drops)


def collect_bags(paths: Sequence[str | os.PathLike[str]], label: str | None = None,
                 label_topic: str | None = None, window_s: float | None = None,
                 touchdown_source: str | None = None, namespace: str = '',
                 config: ExtractorConfig | None = None,
                 progress: Callable[[str], None] | None = None,
                 parameters: Mapping[str, Any] | None = None,
                 contact: ContactConfig | None = None) -> CollectResult:
    """Return the labelled feature rows of every step window in the bags (each bag separately).

    Args:
        paths: bags (directories or storage files); each is one ``group``.
        label: the label of every row (exactly one of label and label_topic).
        label_topic: the ground-truth topic whose label is in effect at each touchdown.
        window_s: overrides the config's window_s, s (None: keep it).
        touchdown_source: overrides the config's ('force' or 'contact'; None: keep it).
        namespace: topic namespace of the bags.
        config: the extractor's settings (default: from ``parameters``, else FROG-I's).
        progress: called with one line per step of the work.
        parameters: feature extractor parameter values (as in a parameters file).
        contact: with the touchdown source 'contact', the contact detector's settings for a
            bag without ``<leg>/contact`` topics (a raw recording): the touchdowns and lift-offs
            then come from each foot's force through the same detectors the contact_detector
            node runs (``LegContacts``). None: such a bag is refused.
    """
    from legged_terrain.bag.bagio import BagError, BagReader
    if (label is None) == (label_topic is None):
        raise FrogTerrainError('give exactly one of label or label_topic')
    if label is not None and not label.strip():
        raise FrogTerrainError('label must not be empty')
    values = dict(parameters or {})
    # The force's axis and sign, read as the feature extractor node reads them (its layout's
    # force_scale is the core's).
    axis_sign = {k: values.pop(k) for k in FORCE_PARAMETERS[:2] if k in values}
    if config is None:
        config = config_from_parameters(values)
    try:
        readings = force_readings(axis_sign, config.feature_layout.legs)
    except ValueError as error:
        raise FrogTerrainError(str(error)) from None
    overrides = {k: v for k, v in (('window_s', window_s),
                                    ('touchdown_source', touchdown_source)) if v is not None}
    if overrides:
        config = replace(config, **overrides)
    prefix = '/' + namespace.strip('/') if namespace.strip('/') else ''
    for path in paths:
        if not Path(path).exists():
            raise FrogTerrainError(f'{path}: no such bag')
    config, omitted = _adapt(config, paths, prefix, progress)
    layout = config.feature_layout
    source = config.touchdown_source
    gt_topic = None
    if label_topic is not None:
        gt_topic = label_topic if label_topic.startswith('/') else f'{prefix}/{label_topic}'
    needs_states = bool(set(layout.groups) & {'error', 'current'})
    topics: dict[str, tuple[str, str | None]] = {}
    if needs_states:
        topics[f'{prefix}/joint_states'] = ('state', None)
    if 'error' in layout.groups:
        topics[f'{prefix}/joint_commands'] = ('command', None)
    for leg in layout.legs:
        topics[f'{prefix}/{leg}/foot_wrench'] = ('wrench', leg)
        if source == 'contact':
            topics[f'{prefix}/{leg}/contact'] = ('contact', leg)
    rows: list[npt.NDArray[np.float64]] = []
    labels: list[str] = []
    legs: list[str] = []
    groups: list[str] = []
    drops: Counter = Counter()
    for path, group in zip(paths, _group_names(paths), strict=True):
        joiner = SampleJoiner(layout.legs, layout.joint_names, commands='error' in layout.groups,
                              efforts='current' in layout.groups, states=needs_states)
        extractor = StepWindowExtractor(config)
        truth: list[tuple[int, str]] = []
        wanted = set(topics) | ({gt_topic} if gt_topic else set())
        try:
            with BagReader(path) as reader:
                present = set(reader.topics)
                detect = None
                if source == 'contact' and not any(
                        t in present for t, (kind, _) in topics.items() if kind == 'contact'):
                    if contact is None:
                        raise FrogTerrainError(f'{path}: touchdown source contact, but the bag '
                                               'has no <leg>/contact topic')
                    detect = LegContacts(layout.legs, contact)   # as the graph would

                if gt_topic and gt_topic not in present:
                    raise FrogTerrainError(f'{path}: bag has no label topic {gt_topic}')
                _check_types(path, reader.topics, {
                    **{t: kind for t, (kind, _) in topics.items()},
                    **({gt_topic: 'truth'} if gt_topic else {})})
                if progress:
                    progress(f'reading {path}')
                for message in reader.messages(wanted & present, decode=True):
                    msg = message.decoded
                    kind, leg = topics.get(message.topic, ('truth', ''))
                    try:
                        stamp = _stamp_ns(msg.header.stamp)
                        touchdown = _stamp_ns(msg.touchdown_stamp) if kind == 'contact' else 0
                    except StampError as error:
                        drops[error.reason] += 1
                        continue
                    if message.topic == gt_topic:
                        truth.append((stamp, str(msg.label)))
                        continue
                    if kind == 'state':
                        samples = joiner.add_joint_state(stamp, list(msg.name),
                                                         list(msg.position), list(msg.effort))
                    elif kind == 'command':
                        samples = joiner.add_joint_command(stamp, list(msg.name),
                                                           list(msg.position))
                    elif kind == 'wrench':
                        f = msg.wrench.force
                        force_n = readings[leg].normal_n(float(f.x), float(f.y), float(f.z))
                        if detect is not None:
                            _contact_events(detect, extractor, leg, stamp, force_n, drops)
                        samples = joiner.add_force(leg, stamp, force_n)
                    else:   # a <leg>/contact message of the bag
                        _hand_contact(extractor, leg, int(msg.phase), int(msg.step_index),
                                      stamp, touchdown, drops)
                        continue
                    for s in samples:
                        try:
                            results = extractor.add_sample(s.stamp_ns, s.force_n,
                                                           s.position_rad, s.command_rad,
                                                           s.current_a)
                        except FrogTerrainError:
                            drops['invalid_sample'] += 1
                            continue
                        for r in results:
                            if r.values is None:
                                drops[r.drop_reason] += 1
                                continue
                            row_label = label
                            if gt_topic:
                                known = [lab for t, lab in truth if t <= r.touchdown_ns]
                                row_label = known[-1] if known else (
                                    truth[0][1] if truth else None)
                            if row_label is None:
                                drops['no_label'] += 1
                                continue
                            rows.append(r.values)
                            labels.append(row_label)
                            legs.append(r.leg)
                            groups.append(group)
        except BagError as error:
            raise FrogTerrainError(str(error)) from None
        drops.update(joiner.drops)
    x = np.array(rows, dtype=np.float64).reshape(len(rows), len(config.names))
    return CollectResult(config.names, x, tuple(labels), tuple(legs), drops, tuple(groups),
                         layout, omitted)


__all__ = ['CollectResult', 'EXTRACTOR_NODE', 'collect_bags', 'extractor_parameters']
