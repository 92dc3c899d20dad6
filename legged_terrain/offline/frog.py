"""The FROG-I feature extractor's sample join, planned over whole columns (offline batch).

Per message the feature extractor node checks its clock and joins ``joint_states``,
``joint_commands`` and every leg's foot force by exact stamp (``frog_terrain.join.SampleJoiner``),
which emits a stamp's sample once its last part arrives, to the extractor
(``FeatureExtractorNode.extract``). For clean streams the outcome is known from the columns:

- every message of its input topics read into columns; per topic, stamps >= 0 and strictly
  increasing in delivery order; no restarted source (``MessageClock.observe_batch``);
- both joint streams name every joint of the sample and carry one value per name;
- all topics carry the same stamps, and the stamps complete in stamp order with few pending at
  any time (so the joiner drops nothing: no late message, no incomplete sample);

then the sample of a stamp is emitted at the delivery of its last part, with the values the
joiner would gather. :class:`ExtractorPlan` hands it to ``extract`` at that delivery. Anything
else returns no plan and the node takes its messages one by one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from legged_terrain.offline.hade import delivered_stamps, is_loaded_instance

if TYPE_CHECKING:
    from frog_terrain.nodes.feature_extractor import FeatureExtractorNode
    from legged_terrain.offline.columns import TopicColumns

Int64Array = npt.NDArray[np.int64]
MAX_PENDING = 64
"""The most stamps pending at once in a planned join (the joiner holds up to 400)."""


class ExtractorPlan:
    """Hand the extractor its joined samples at the deliveries that complete them.

    Attributes:
        handlers: topic -> the handler that replaces the node's own on that topic (it takes
            the same values and ignores them: the plan knows them).
    """

    def __init__(self, node: FeatureExtractorNode, topics: dict[str, str],
                 completes: dict[str, list[int]], sample: tuple[Any, ...], clock_ns: int) -> None:
        """Plan ``completes``: per topic, per delivery, the sample it completes (-1: none).

        ``sample``: stamps (ns, list), forces (stamps, legs), positions, commands, currents
        (stamps, joints), the joined values in stamp order.
        """
        from frog_terrain.join import JoinedSample

        self.node = node
        self._next = dict.fromkeys(topics.values(), 0)
        self._clock_ns = clock_ns
        self._topics = topics
        extract = node.extract
        stamps, force, position, command, current = sample

        def deliver(topic: str) -> None:
            k = self._next[topic]
            self._next[topic] = k + 1
            i = completes[topic][k]
            if i >= 0:  # (with none the node's extract only reports the joiner's drops: none)
                extract([JoinedSample(stamps[i], force[i], position[i], command[i],
                                      current[i])])

        self.handlers: dict[str, Callable[..., None]] = {
            topic: (lambda *values, topic=topic: deliver(topic)) for topic in topics.values()}

    def finish(self) -> None:
        """Leave the node's clock and counts as the messages one by one would have."""
        self.node.clock.now_ns = self._clock_ns
        for name, topic in self._topics.items():
            self.node.received[name] += self._next[topic]


def plan_extractor(node: Any, columns: dict[str, TopicColumns],
                   delivery: dict[str, Int64Array]) -> ExtractorPlan | None:
    """Return the plan of ``node``'s join over ``columns``, or None when it does not apply.

    Args:
        node: a node; a plan is made only for a FeatureExtractorNode.
        columns: topic -> its columns (every row in file order).
        delivery: topic -> the delivery position of each row (the bag's order over all topics).
    """
    if not is_loaded_instance(node, 'frog_terrain.nodes.feature_extractor',
                              'FeatureExtractorNode'):
        return None
    legs, joint_names = node.joiner.legs, node.joiner.joint_names
    names = {'joint_states': 'joint_states', 'joint_commands': 'joint_commands'}
    names.update({f'{leg}/foot_wrench': f'{leg}/foot_wrench' for leg in legs})
    topics = {name: node.resolve_topic_name(name) for name in names}
    if set(topics) != set(node.received):
        return None
    delivered = delivered_stamps(node.clock, columns, delivery, list(topics.values()))
    if delivered is None:
        return None
    order, stamps, clock_ns = delivered
    reference = stamps[topics['joint_states']]
    if any(not np.array_equal(s, reference) for s in stamps.values()):
        return None
    values = {}
    for name in ('joint_states', 'joint_commands'):
        layout = columns[topics[name]].layout
        if (layout is None or not set(joint_names) <= set(layout.names)
                or layout.positions != len(layout.names)
                or (name == 'joint_states' and len(layout.offsets) != 2 * layout.positions)):
            return None
        rows = columns[topics[name]].values[order[topics[name]]]
        picked = [layout.names.index(j) for j in joint_names]
        values[name] = rows[:, picked]
        if name == 'joint_states':
            values['current'] = rows[:, [layout.positions + i for i in picked]]
    force = np.stack([node.force_readings[leg].normal_n_array(
        columns[topics[f'{leg}/foot_wrench']].values[order[topics[f'{leg}/foot_wrench']]])
        for leg in legs], axis=1) if legs else None
    # Completed at the delivery of its last part; in stamp order, few pending at once.
    at = np.stack([delivery[t][order[t]] for t in topics.values()], axis=1)
    complete, first = at.max(axis=1), at.min(axis=1)
    if len(complete) > 1 and (np.diff(complete) <= 0).any():
        return None
    pending = (np.searchsorted(np.sort(first), first, side='left')
               - np.searchsorted(complete, first, side='left'))
    if len(pending) and pending.max() >= MAX_PENDING:
        return None
    if force is None:
        return None
    topic_list = list(topics.values())
    completes = {t: np.full(len(reference), -1, dtype=np.int64) for t in topic_list}
    # The topic whose message completes each stamp, at that message's place in its topic
    # (the k-th delivery of every topic carries the k-th stamp).
    last = at.argmax(axis=1)
    for column, topic in enumerate(topic_list):
        done = np.flatnonzero(last == column)
        completes[topic][done] = done
    sample = (reference.tolist(), force, values['joint_states'], values['joint_commands'],
              values['current'])
    return ExtractorPlan(node, topics, {t: c.tolist() for t, c in completes.items()}, sample,
                         clock_ns)


__all__ = ['MAX_PENDING', 'ExtractorPlan', 'plan_extractor']
