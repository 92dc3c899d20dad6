"""Read the derived topics of a processed bag into the report's tables; no rclpy.

Everything is on message time: a step belongs to the ground whose ground-truth message
(latched; a ground applies from its header stamp on) is in force at the step's touchdown stamp;
an estimate is compared with the ground in force at its header stamp. The bag's log time is used
only for a message whose header stamp is zero. Source topics (``joint_states``,
``<leg>/foot_wrench``, ...) are never decoded.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

import numpy as np

from legged_terrain.bag.bagio import BagError, BagReader

_MSG = 'legged_terrain_msgs/msg/'
IMPEDANCE_TYPE = _MSG + 'ImpedanceEstimate'
CONTACT_TYPE = _MSG + 'ContactState'
FEATURES_TYPE = _MSG + 'StepFeatures'
ESTIMATE_TYPE = _MSG + 'TerrainEstimate'
GAIT_TYPE = _MSG + 'GaitParameters'
GROUND_TRUTH_TYPE = _MSG + 'TerrainGroundTruth'
DERIVED_TYPES = (IMPEDANCE_TYPE, CONTACT_TYPE, FEATURES_TYPE, ESTIMATE_TYPE, GAIT_TYPE,
                 GROUND_TRUTH_TYPE)
"""The types the report decodes; topics of any other type are listed, never decoded."""

STATUS_IDENTIFYING = 0
STATUS_FINAL = 1
STATUS_REJECTED = 2
STATUS_TRUNCATED = 3
STATUS_UNRELIABLE = 4
MODE_SAFE_DEFAULT = 1
UNKNOWN_LABEL = 'unknown'
NO_GROUND = 'no ground truth'


@dataclass(frozen=True)
class GroundSegment:
    """One ground-truth message: the ground in force from ``start_ns`` (message time) on."""

    start_ns: int
    label: str
    stiffness_n_per_m: float
    damping_n_s_per_m: float


@dataclass(frozen=True)
class StepEstimate:
    """The FINAL impedance estimate of one contact of one leg, with its ground."""

    leg: str
    step_index: int
    touchdown_ns: int
    stiffness_n_per_m: float
    damping_n_s_per_m: float
    ground: str
    theoretical_stiffness_n_per_m: float
    theoretical_damping_n_s_per_m: float


@dataclass(frozen=True)
class ImpedanceTrace:
    """The IDENTIFYING estimates of one contact: stamps (ns), k (N/m) and b (N*s/m)."""

    leg: str
    step_index: int
    stamps_ns: tuple[int, ...]
    stiffness_n_per_m: tuple[float, ...]
    damping_n_s_per_m: tuple[float, ...]


@dataclass(frozen=True)
class TerrainPoint:
    """One ``terrain/estimate`` message: stamp (ns), label, status, and the true ground."""

    stamp_ns: int
    label: str
    status: int
    truth: str


@dataclass(frozen=True)
class GaitPoint:
    """One ``gait/parameters`` message (angles in rad, rates in m/s, heights in m)."""

    stamp_ns: int
    mode: int
    reason: str
    substrate: str
    softness_index: float
    touchdown_angle_rad: float
    hip_initial_angle_rad: float
    knee_initial_angle_rad: float
    lift_rate_m_per_s: float
    drop_rate_m_per_s: float
    lift_height_m: float
    target_total_stiffness_n_per_m: float
    leg_stiffness_n_per_m: dict[str, float]
    ground_stiffness_n_per_m: dict[str, float]


@dataclass(frozen=True)
class TopicSummary:
    """One topic of the bag as the report lists it."""

    name: str
    msgtype: str
    count: int
    decoded: bool
    note: str = ''


@dataclass
class ReportData:
    """Everything the report reads from a bag (message times in ns)."""

    bag_path: str
    storage: str
    message_count: int
    topics: list[TopicSummary] = field(default_factory=list)
    legs: list[str] = field(default_factory=list)
    impedance_topics: dict[str, str] = field(default_factory=dict)
    contact_topics: dict[str, str] = field(default_factory=dict)
    ground_truth: list[GroundSegment] = field(default_factory=list)
    steps: list[StepEstimate] = field(default_factory=list)
    rejected: dict[str, list[str]] = field(default_factory=dict)
    identifying_counts: dict[str, int] = field(default_factory=dict)
    traces: list[ImpedanceTrace] = field(default_factory=list)
    contacts: dict[str, int] = field(default_factory=dict)
    features: dict[str, int] = field(default_factory=dict)
    feature_names: int = 0
    estimates: list[TerrainPoint] = field(default_factory=list)
    gait: list[GaitPoint] = field(default_factory=list)
    decode_errors: dict[str, int] = field(default_factory=dict)
    estimate_repeats: int = 0
    """terrain/estimate messages repeating an already counted (leg, step, stamp)."""
    has_ground_truth_topic: bool = False
    has_estimate_topic: bool = False
    has_gait_topic: bool = False
    has_features_topic: bool = False
    t0_ns: int = 0
    end_ns: int = 0
    """Latest message time of the derived topics, ns."""

    def seconds(self, stamp_ns: int) -> float:
        """Return ``stamp_ns`` as seconds since the report's time origin ``t0_ns``."""
        return (stamp_ns - self.t0_ns) / 1e9




def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _message_ns(message: Any, log_ns: int) -> int:
    stamp = _stamp_ns(message.header.stamp)
    return stamp if stamp != 0 else int(log_ns)


def _leg_of(topic: str, suffix: str) -> str:
    parts = [p for p in topic.strip('/').split('/') if p]
    if len(parts) >= 2 and parts[-1] == suffix:
        return parts[-2]
    return '/'.join(parts[:-1]) or topic.strip('/')


class GroundTruthTimeline:
    """The grounds in force over message time, from the latched ground-truth messages."""

    def __init__(self, segments: Iterable[GroundSegment]) -> None:
        self.segments = sorted(segments, key=lambda s: s.start_ns)
        self._starts = [s.start_ns for s in self.segments]

    def at(self, stamp_ns: int) -> GroundSegment | None:
        """Return the ground in force at ``stamp_ns`` (the latest one stamped at or before)."""
        index = bisect.bisect_right(self._starts, stamp_ns) - 1
        return self.segments[index] if index >= 0 else None

    def label_at(self, stamp_ns: int) -> str:
        """Return the ground label at ``stamp_ns``, ``NO_GROUND`` before the first message."""
        segment = self.at(stamp_ns)
        return segment.label if segment is not None else NO_GROUND


def read_report_data(bag_path: str | Path) -> ReportData:
    """Read the derived topics of the bag at ``bag_path``; ``BagError`` when it is unusable."""
    with BagReader(bag_path) as reader:
        info = reader.info()
        if info.message_count == 0:
            raise BagError(f'{bag_path}: the bag holds no messages, there is nothing to report')
        data = ReportData(bag_path=str(bag_path), storage=info.storage,
                          message_count=info.message_count)
        wanted: dict[str, str] = {}
        for topic in info.topics:
            note = ''
            used = topic.msgtype in DERIVED_TYPES
            if used and not topic.decodable:
                note = f'not decoded: {topic.reason}'
                used = False
            elif not used:
                note = 'not used by the report'
            data.topics.append(TopicSummary(topic.name, topic.msgtype, topic.count, used, note))
            if used:
                wanted[topic.name] = topic.msgtype
        _read_messages(reader, wanted, data)
        data.decode_errors = dict(reader.decode_errors)
    return data


def _read_messages(reader: BagReader, wanted: dict[str, str], data: ReportData) -> None:
    for name, msgtype in wanted.items():
        if msgtype == IMPEDANCE_TYPE:
            data.impedance_topics[_leg_of(name, 'impedance')] = name
        elif msgtype == CONTACT_TYPE:
            data.contact_topics[_leg_of(name, 'contact')] = name
        elif msgtype == GROUND_TRUTH_TYPE:
            data.has_ground_truth_topic = True
        elif msgtype == ESTIMATE_TYPE:
            data.has_estimate_topic = True
        elif msgtype == GAIT_TYPE:
            data.has_gait_topic = True
        elif msgtype == FEATURES_TYPE:
            data.has_features_topic = True
    data.legs = sorted(set(data.impedance_topics) | set(data.contact_topics))
    leg_of_topic = {t: leg for leg, t in data.impedance_topics.items()}
    leg_of_topic.update({t: leg for leg, t in data.contact_topics.items()})

    finals: list[tuple[str, Any, int]] = []
    estimates: list[tuple[int, str, int]] = []
    traces: dict[tuple[str, int, int], list[tuple[int, float, float]]] = {}
    estimate_keys: set[tuple[str, int, int]] = set()
    contact_steps: dict[str, set[int]] = {}
    stamps: list[int] = []
    for message in reader.messages(topics=list(wanted), decode=True):
        msg = message.decoded
        msgtype = wanted[message.topic]
        stamp = _message_ns(msg, message.timestamp_ns)
        stamps.append(stamp)
        if msgtype == IMPEDANCE_TYPE:
            leg = msg.leg or leg_of_topic[message.topic]
            if msg.status == STATUS_FINAL:
                finals.append((leg, msg, stamp))
            elif msg.status == STATUS_REJECTED:
                data.rejected.setdefault(leg, []).append(msg.reason or 'no reason given')
            elif msg.status in (STATUS_TRUNCATED, STATUS_UNRELIABLE):
                # Not the ground's impedance: listed with the rejected ones, status first.
                name = 'truncated' if msg.status == STATUS_TRUNCATED else 'unreliable'
                data.rejected.setdefault(leg, []).append(
                    f'{name}: {msg.reason or "no reason given"}')
            else:
                data.identifying_counts[leg] = data.identifying_counts.get(leg, 0) + 1
                touchdown = _stamp_ns(msg.touchdown_stamp)
                traces.setdefault((leg, int(msg.step_index), touchdown), []).append(
                    (stamp, float(msg.stiffness_n_per_m), float(msg.damping_n_s_per_m)))
        elif msgtype == CONTACT_TYPE:
            leg = msg.leg or leg_of_topic[message.topic]
            if int(msg.step_index) > 0:
                contact_steps.setdefault(leg, set()).add(int(msg.step_index))
        elif msgtype == GROUND_TRUTH_TYPE:
            data.ground_truth.append(GroundSegment(
                stamp, str(msg.label), float(msg.stiffness_n_per_m),
                float(msg.damping_n_s_per_m)))
        elif msgtype == ESTIMATE_TYPE:
            # One decision per classified step: a republication of the same evidence (e.g.
            # on turning STALE) carries the same leg, step and stamp and is not counted again.
            key = (str(msg.leg), int(msg.step_index), stamp)
            if key in estimate_keys:
                data.estimate_repeats += 1
                continue
            estimate_keys.add(key)
            estimates.append((stamp, str(msg.label) or UNKNOWN_LABEL, int(msg.status)))
        elif msgtype == GAIT_TYPE:
            data.gait.append(_gait_point(msg, stamp))
        elif msgtype == FEATURES_TYPE:
            data.features[msg.leg] = data.features.get(msg.leg, 0) + 1
            data.feature_names = max(data.feature_names, len(msg.names))
    data.t0_ns = min(stamps) if stamps else 0
    data.end_ns = max(stamps) if stamps else 0
    data.contacts = {leg: len(steps) for leg, steps in contact_steps.items()}
    timeline = GroundTruthTimeline(data.ground_truth)
    data.ground_truth = timeline.segments
    seen: set[tuple[str, int, int]] = set()
    for leg, msg, stamp in finals:
        touchdown = _stamp_ns(msg.touchdown_stamp) or stamp
        key = (leg, int(msg.step_index), touchdown)
        if key in seen:  # the same contact recorded twice (e.g. a latched republication)
            continue
        seen.add(key)
        segment = timeline.at(touchdown)
        data.steps.append(StepEstimate(
            leg=leg, step_index=int(msg.step_index), touchdown_ns=touchdown,
            stiffness_n_per_m=float(msg.stiffness_n_per_m),
            damping_n_s_per_m=float(msg.damping_n_s_per_m),
            ground=segment.label if segment else NO_GROUND,
            theoretical_stiffness_n_per_m=segment.stiffness_n_per_m if segment else math.nan,
            theoretical_damping_n_s_per_m=segment.damping_n_s_per_m if segment else math.nan))
    data.steps.sort(key=lambda s: (s.touchdown_ns, s.leg))
    data.estimates = [TerrainPoint(stamp, label, status, timeline.label_at(stamp))
                      for stamp, label, status in sorted(estimates)]
    data.gait.sort(key=lambda g: g.stamp_ns)
    data.traces = [
        ImpedanceTrace(leg, index, tuple(p[0] for p in points), tuple(p[1] for p in points),
                       tuple(p[2] for p in points))
        for (leg, index, _), points in sorted(traces.items())]


def _gait_point(msg: Any, stamp: int) -> GaitPoint:
    legs = [str(leg) for leg in msg.legs]
    setpoints = np.asarray(msg.leg_stiffness_n_per_m, dtype=np.float64)
    grounds = np.asarray(msg.ground_stiffness_n_per_m, dtype=np.float64)
    return GaitPoint(
        stamp_ns=stamp, mode=int(msg.mode), reason=str(msg.reason),
        substrate=str(msg.substrate), softness_index=float(msg.softness_index),
        touchdown_angle_rad=float(msg.touchdown_angle_rad),
        hip_initial_angle_rad=float(msg.hip_initial_angle_rad),
        knee_initial_angle_rad=float(msg.knee_initial_angle_rad),
        lift_rate_m_per_s=float(msg.lift_rate_m_per_s),
        drop_rate_m_per_s=float(msg.drop_rate_m_per_s), lift_height_m=float(msg.lift_height_m),
        target_total_stiffness_n_per_m=float(msg.target_total_stiffness_n_per_m),
        leg_stiffness_n_per_m={leg: float(setpoints[i]) for i, leg in enumerate(legs)
                               if i < len(setpoints)},
        ground_stiffness_n_per_m={leg: float(grounds[i]) for i, leg in enumerate(legs)
                                  if i < len(grounds)})

