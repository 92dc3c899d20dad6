"""The HADE impedance estimator's stamp join, planned over whole columns (offline batch).

Per sample the estimator node checks its clock and the stamp order, reads the displacement d
of each leg from the joint positions (``DisplacementModel.evaluate``) and joins foot force and
d by exact stamp (``hade_impedance.join.StampJoin``), which releases complete samples in stamp
order to the identification (``ImpedanceEstimatorNode.identify``). For streams that are clean
the outcome of all that is known from the columns at once:

- every message of its input topics read into columns; per topic, stamps >= 0 and strictly
  increasing in delivery order; no restarted source (``MessageClock.observe_batch``);
- every leg's displacement joints in the joint names, their positions finite;
- each leg's foot-wrench stamps equal the joint-state stamps, and no part waits for its
  partner longer than the join window (nothing expires);

then d is computed for all rows (the same float operations as ``evaluate``), and the sample of
stamp s is released at the first delivery at which it and every older sample are complete. So
:class:`EstimatorPlan` hands each delivery's released samples to ``identify`` at that delivery,
as the join would: the same estimates, published at the same moments. Anything else returns
no plan and the node takes its messages one by one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import sys
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from hade_impedance.nodes.impedance_estimator import ImpedanceEstimatorNode
    from legged_terrain.offline.columns import TopicColumns

Int64Array = npt.NDArray[np.int64]


@dataclass(frozen=True)
class LegSchedule:
    """What the join of one leg releases at each of its deliveries.

    Attributes:
        leg: the leg's name.
        released: samples released at each delivery of the leg's two topics, in delivery order.
        stamps_ns: the joined samples' stamps (ns), in stamp order; ``force_n`` their foot
            forces (N) and ``d_m`` their displacements (m), the same length.
    """

    leg: str
    released: list[int]
    stamps_ns: list[int]
    force_n: list[float]
    d_m: list[float]


class EstimatorPlan:
    """Hand the estimator's joined samples to it at the deliveries the join releases them.

    Attributes:
        handlers: topic -> the handler that replaces the node's own on that topic (it takes
            the same values and ignores them: the plan knows them).
    """

    def __init__(self, node: ImpedanceEstimatorNode, schedules: list[LegSchedule],
                 joints_topic: str, wrench_topics: dict[str, str], last: dict[str, int],
                 clock_ns: int) -> None:
        self.node = node
        self._last = last
        self._clock_ns = clock_ns
        identify = node.identify
        legs = [s.leg for s in schedules]
        # Per leg, how many samples each delivery releases, handed on in turn. The samples are
        # made when released: millions of tuples made at once would keep the collector busy.
        counts = {s.leg: iter(s.released) for s in schedules}
        taken = dict.fromkeys(legs, 0)
        columns = {s.leg: (s.stamps_ns, s.force_n, s.d_m) for s in schedules}

        def deliver(leg: str) -> None:
            count = next(counts[leg])
            if count:
                first = taken[leg]
                taken[leg] = first + count
                stamps, force, d = columns[leg]
                identify(leg, [(stamps[i], force[i], d[i]) for i in range(first, first + count)])

        self.handlers: dict[str, Callable[..., None]] = {
            joints_topic: lambda *values: [deliver(leg) for leg in legs]}
        self.handlers.update({topic: (lambda *values, leg=leg: deliver(leg))
                              for leg, topic in wrench_topics.items()})

    def finish(self) -> None:
        """Leave the node's clock and joins as the messages one by one would have."""
        self.node.clock.now_ns = self._clock_ns
        for leg, join in self.node.joins.items():
            join.last_force_ns = self._last[f'force:{leg}']
            join.last_disp_ns = self._last['joints']
            join.newest_ns = max(join.last_force_ns, join.last_disp_ns)
            join.released_ns = join.newest_ns


def plan_estimator(node: Any, columns: dict[str, TopicColumns],
                   delivery: dict[str, Int64Array]) -> EstimatorPlan | None:
    """Return the plan of ``node``'s join over ``columns``, or None when it does not apply.

    Args:
        node: a node; a plan is made only for an ImpedanceEstimatorNode.
        columns: topic -> its columns (every row in file order).
        delivery: topic -> the delivery position of each row (the bag's order over all topics).
    """
    if (not is_loaded_instance(node, 'hade_impedance.nodes.impedance_estimator',
                               'ImpedanceEstimatorNode')
            or node.penetration_source != 'joints'):  # foot positions: message by message
        return None
    joints_topic = node.resolve_topic_name('joint_states')
    wrench_topics = {leg: node.resolve_topic_name(f'{leg}/foot_wrench') for leg in node.legs}
    topics = [joints_topic, *wrench_topics.values()]
    delivered = delivered_stamps(node.clock, columns, delivery, topics)
    if delivered is None:
        return None
    order, stamps, clock_ns = delivered
    joint_columns = columns[joints_topic]
    layout = joint_columns.layout
    if layout is None or layout.positions != len(layout.names):
        return None
    positions = joint_columns.values[order[joints_topic], :layout.positions]
    schedules = []
    for leg, topic in wrench_topics.items():
        model = node.models[leg]
        if not set(model.joints) <= set(layout.names) or node.joins[leg].newest_ns >= 0:
            return None
        taken = positions[:, [layout.names.index(j) for j in model.joints]]
        if not np.isfinite(taken).all() or not np.array_equal(stamps[topic],
                                                              stamps[joints_topic]):
            return None
        if hasattr(model, 'gains'):  # a linear map (DisplacementModel)
            # d as evaluate adds it: offset + (0 + g0 q0 + g1 q1 + ...), left to right.
            total = np.zeros(len(taken))
            for i, gain in enumerate(model.gains):
                total = total + gain * taken[:, i]
            d = model.offset_m + total
        else:  # leg kinematics (PlanarLegModel): the model's own evaluate, row by row
            d = np.array([model.evaluate(row.tolist()) for row in taken])
        force = node.force_readings[leg].normal_n_array(columns[topic].values[order[topic]])
        released = join_releases(delivery[topic][order[topic]], delivery[joints_topic][
            order[joints_topic]], stamps[topic], node.joins[leg].window_ns)
        if released is None:
            return None
        schedules.append(LegSchedule(leg, released.tolist(), stamps[topic].tolist(),
                                     force.tolist(), d.tolist()))
    last = {'joints': int(stamps[joints_topic][-1]) if len(stamps[joints_topic]) else -1}
    last.update({f'force:{leg}': int(stamps[t][-1]) if len(stamps[t]) else -1
                 for leg, t in wrench_topics.items()})
    return EstimatorPlan(node, schedules, joints_topic, wrench_topics, last, clock_ns)


def is_loaded_instance(node: Any, module_name: str, class_name: str) -> bool:
    """Return whether ``node`` is a ``class_name`` of ``module_name``, without importing it.

    A node of that class exists only if its module was imported: other graphs import nothing.
    """
    module = sys.modules.get(module_name)
    return module is not None and isinstance(node, getattr(module, class_name))


def delivered_stamps(clock: Any, columns: dict[str, TopicColumns], delivery: dict[str, Int64Array],
                     topics: list[str]) -> tuple[dict[str, Int64Array], dict[str, Int64Array],
                                                 int] | None:
    """Return each topic's rows and stamps in delivery order, and the clock after them all.

    None unless every topic is in ``columns`` with every row decoded, every stamp is >= 0 and
    follows its topic's previous one, and the node's fresh ``clock`` (a MessageClock) sees no
    restarted source in them.
    """
    if any(t not in columns or not columns[t].decoded.all() for t in topics):
        return None
    order = {t: np.argsort(delivery[t], kind='stable') for t in topics}
    stamps = {t: columns[t].stamp_ns[order[t]] for t in topics}
    if any(len(s) and (s[0] < 0 or (np.diff(s) <= 0).any()) for s in stamps.values()):
        return None
    position = np.concatenate([delivery[t][order[t]] for t in topics])
    if clock.now_ns is not None:
        return None
    clock_ns = clock.observe_batch(
        np.concatenate([stamps[t] for t in topics])[np.argsort(position, kind='stable')])
    return None if clock_ns is None else (order, stamps, clock_ns)


def join_releases(force_at: Int64Array, joints_at: Int64Array, stamps: Int64Array,
              window_ns: int) -> Int64Array | None:
    """Return how many samples the join releases at each delivery of its two topics.

    ``force_at``/``joints_at``: delivery positions of the parts of each stamp (stamp order,
    equal stamps). None when a part would wait past the window (the join would drop it).
    """
    n = len(stamps)
    # The join's deliveries in order: each stamp twice (its force, its joint state).
    at = np.concatenate([force_at, joints_at])
    events = np.argsort(at, kind='stable')
    event_stamp = np.concatenate([stamps, stamps])[events]
    newest = np.maximum.accumulate(event_stamp) if n else event_stamp
    # The index (among the join's deliveries) of each stamp's second part.
    index_of = np.empty(2 * n, dtype=np.int64)
    index_of[events] = np.arange(2 * n)
    second = np.maximum(index_of[:n], index_of[n:])
    # Waiting from its first part to its second: expired if the newest stamp seen before the
    # second part is more than the window ahead of it.
    if n and (stamps < newest[np.maximum(second - 1, 0)] - window_ns).any():
        return None
    # Released once it and every older stamp are complete (oldest partial after it).
    release = np.maximum.accumulate(second) if n else second
    return np.bincount(release, minlength=2 * n)


__all__ = ['EstimatorPlan', 'LegSchedule', 'delivered_stamps', 'is_loaded_instance',
           'join_releases', 'plan_estimator']
