"""Labelled per-step feature rows from rosbag2 bags (``legged-terrain classify collect``).

Reads the source contract's topics (``joint_states``, ``joint_commands``, ``<leg>/foot_wrench``,
optionally ``<leg>/contact``) with ``legged_terrain.bag.bagio`` (rosbags, no rclpy), joins them by
header stamp (``join.SampleJoiner``) and runs the feature_extractor node's core
(``features.StepWindowExtractor``) on message time, so a bag gives exactly the rows the node
publishes. Each row is labelled with ``--label`` or with the label of the ground-truth message
(``legged_terrain_msgs/TerrainGroundTruth``) in effect at the window's touchdown.
"""

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
import os
from typing import Any

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import ExtractorConfig, StepWindowExtractor
from frog_terrain.join import SampleJoiner


@dataclass(frozen=True)
class CollectResult:
    """Rows collected from bags: names, (n, d) features, labels, moving legs, drop counts."""

    names: tuple[str, ...]
    features: npt.NDArray[np.float64]
    labels: tuple[str, ...]
    legs: tuple[str, ...]
    drops: Counter


def _stamp_ns(stamp: Any) -> int:
    """Return a rosbags builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def collect_bags(paths: Sequence[str | os.PathLike[str]], label: str | None = None,
                 label_topic: str | None = None, window_s: float = 2.2,
                 touchdown_source: str = 'force', namespace: str = '',
                 config: ExtractorConfig | None = None,
                 progress: Callable[[str], None] | None = None) -> CollectResult:
    """Return the labelled feature rows of every step window in the bags (each bag separately)."""
    from legged_terrain.bag.bagio import BagError, BagReader
    if (label is None) == (label_topic is None):
        raise FrogTerrainError('give exactly one of label or label_topic')
    if label is not None and not label.strip():
        raise FrogTerrainError('label must not be empty')
    base = config or ExtractorConfig()
    config = ExtractorConfig(legs=base.legs, joints=base.joints, window_s=window_s,
                             sample_rate_hz=base.sample_rate_hz,
                             min_sample_fraction=base.min_sample_fraction,
                             touchdown_source=touchdown_source, features=base.features,
                             touchdown=base.touchdown)
    prefix = '/' + namespace.strip('/') if namespace.strip('/') else ''
    gt_topic = None
    if label_topic is not None:
        gt_topic = label_topic if label_topic.startswith('/') else f'{prefix}/{label_topic}'
    topics = {f'{prefix}/joint_states': ('state', None),
              f'{prefix}/joint_commands': ('command', None)}
    for leg in config.legs:
        topics[f'{prefix}/{leg}/foot_wrench'] = ('wrench', leg)
        if touchdown_source == 'contact':
            topics[f'{prefix}/{leg}/contact'] = ('contact', leg)
    rows: list[npt.NDArray[np.float64]] = []
    labels: list[str] = []
    legs: list[str] = []
    drops: Counter = Counter()
    for path in paths:
        joiner = SampleJoiner(config.legs, config.joint_names)
        extractor = StepWindowExtractor(config)
        truth: list[tuple[int, str]] = []
        wanted = set(topics) | ({gt_topic} if gt_topic else set())
        try:
            with BagReader(path) as reader:
                present = set(reader.topics)
                missing = [t for t, (kind, _) in topics.items()
                           if t not in present and kind != 'contact']
                if missing:
                    raise FrogTerrainError(f'{path}: bag lacks the topics {missing}')
                if gt_topic and gt_topic not in present:
                    raise FrogTerrainError(f'{path}: bag has no label topic {gt_topic}')
                if progress:
                    progress(f'reading {path}')
                for message in reader.messages(wanted & present, decode=True):
                    msg = message.decoded
                    if message.topic == gt_topic:
                        truth.append((_stamp_ns(msg.header.stamp), str(msg.label)))
                        continue
                    kind, leg = topics[message.topic]
                    stamp = _stamp_ns(msg.header.stamp)
                    if kind == 'state':
                        samples = joiner.add_joint_state(stamp, list(msg.name),
                                                         list(msg.position), list(msg.effort))
                    elif kind == 'command':
                        samples = joiner.add_joint_command(stamp, list(msg.name),
                                                           list(msg.position))
                    elif kind == 'wrench':
                        samples = joiner.add_force(leg, stamp, float(msg.wrench.force.z))
                    else:
                        if int(msg.phase) == 2:  # PHASE_COLLIDING: the touchdown
                            reason = extractor.add_touchdown(
                                leg, int(msg.step_index), _stamp_ns(msg.touchdown_stamp))
                            if reason and reason != 'duplicate_touchdown':
                                drops[reason] += 1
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
        except BagError as error:
            raise FrogTerrainError(str(error)) from None
        drops.update(joiner.drops)
    x = np.array(rows, dtype=np.float64).reshape(len(rows), len(config.names))
    return CollectResult(config.names, x, tuple(labels), tuple(legs), drops)


__all__ = ['CollectResult', 'collect_bags']
