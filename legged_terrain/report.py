"""Report of a processed bag: plots and a markdown summary; pure Python, no rclpy.

``write_report(bag_path, out_dir)`` reads the derived topics of a rosbag2 bag (written by
``legged-terrain process`` or by the recorder) with ``legged_terrain.bagio`` and writes into
``out_dir``:

- ``stiffness_damping_over_time.png``: k and b of every FINAL estimate per leg against the
  touchdown time, coloured by the ground in force (IDENTIFYING estimates as faint traces);
- ``distributions_per_ground.png``: per ground, the scaled Gaussian bells of k and b (HADE
  paper, eq. 20 and Figs. 10-11) and the histograms they are scaled to;
- ``confusion_matrix.png``: ``terrain/estimate`` labels against the ground truth (FROG-I paper,
  Tab. 3), only when both are in the bag;
- ``gait_parameters_over_time.png``: the ``gait/parameters`` set-points, SAFE_DEFAULT shaded;
- ``summary.md``: the bag's contents, the tables (per ground: mean, std, count of k and b, the
  theoretical values and the errors; the confusion counts, row percentages and recalls; the gait
  per substrate) and the plots embedded.

Everything runs on message time: a step belongs to the ground whose ground-truth message
(latched; a ground applies from its header stamp on) is in force at the step's touchdown stamp;
an estimate is compared with the ground in force at its header stamp. The bag's log time is used
only for a message whose header stamp is zero. Source topics (``joint_states``,
``<leg>/foot_wrench``, ...) are never decoded. A missing topic makes its section say what is
missing; a bag that cannot be read, or holds no message, raises ``bagio.BagError``.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
import numpy as np
import numpy.typing as npt

from legged_terrain.bagio import BagError, BagReader

FloatArray = npt.NDArray[np.float64]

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
MODE_SAFE_DEFAULT = 1
UNKNOWN_LABEL = 'unknown'
NO_GROUND = 'no ground truth'
"""Ground of a step or estimate when no ground-truth message is in force at its stamp."""

OVER_TIME_PNG = 'stiffness_damping_over_time.png'
DISTRIBUTIONS_PNG = 'distributions_per_ground.png'
CONFUSION_PNG = 'confusion_matrix.png'
GAIT_PNG = 'gait_parameters_over_time.png'
SUMMARY_MD = 'summary.md'
PLOT_FILES = (OVER_TIME_PNG, DISTRIBUTIONS_PNG, CONFUSION_PNG, GAIT_PNG)

_DPI = 110
_LEG_MARKERS = ('o', 's', '^', 'v', 'D', 'P', 'X', '*', 'h', '<', '>')
_NO_GROUND_COLOUR = '0.45'
MAX_TRACES = 150
"""Contacts above which the IDENTIFYING traces are not drawn (they would hide the points)."""


# --------------------------------------------------------------------------- data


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


@dataclass(frozen=True)
class GroundStatistics:
    """k and b over the FINAL steps of one ground (NaN where undefined).

    ``*_error_of_mean_pct`` is (mean - theoretical) / theoretical * 100 (signed);
    ``*_mean_abs_error_pct`` is the mean over the steps of |value - theoretical| / theoretical *
    100, the HADE paper's "mean of the estimation error" (Table 2). Standard deviations are
    sample standard deviations (n - 1), NaN for a single step.
    """

    ground: str
    count: int
    stiffness_mean: float
    stiffness_std: float
    stiffness_theoretical: float
    stiffness_error_of_mean_pct: float
    stiffness_mean_abs_error_pct: float
    damping_mean: float
    damping_std: float
    damping_theoretical: float
    damping_error_of_mean_pct: float
    damping_mean_abs_error_pct: float


@dataclass(frozen=True)
class Confusion:
    """Confusion of the classifier: rows = true grounds, columns = estimated labels.

    ``counts`` has shape (len(truth), len(predicted)); ``recall`` is per true ground the share
    of its estimates that named it (an 'unknown' estimate counts as a miss); ``mean_recall`` is
    their mean, the FROG-I paper's average correct rate.
    """

    truth: tuple[str, ...]
    predicted: tuple[str, ...]
    counts: npt.NDArray[np.int64]
    recall: FloatArray
    mean_recall: float
    unlabelled: int
    """Estimates stamped before the first ground-truth message, left out of the matrix."""

    @property
    def row_percent(self) -> FloatArray:
        """Return the counts as percentages of their row (each true ground sums to 100)."""
        c = self.counts.astype(np.float64)
        return 100.0 * c / np.maximum(c.sum(axis=1, keepdims=True), 1.0)

    @property
    def total(self) -> int:
        """Return the number of estimates in the matrix."""
        return int(self.counts.sum())


# --------------------------------------------------------------------------- reading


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


# --------------------------------------------------------------------------- statistics


def _ordered_grounds(data: ReportData) -> list[str]:
    """Return the grounds of the steps and estimates in the order they first come in time."""
    order: list[str] = []
    for segment in data.ground_truth:
        if segment.label not in order:
            order.append(segment.label)
    used = {s.ground for s in data.steps} | {e.truth for e in data.estimates}
    order = [g for g in order if g in used]
    if NO_GROUND in used:
        order.insert(0, NO_GROUND)
    return order


def _mean_std(values: FloatArray) -> tuple[float, float]:
    if values.size == 0:
        return math.nan, math.nan
    std = float(np.std(values, ddof=1)) if values.size > 1 else math.nan
    return float(np.mean(values)), std


def _errors(values: FloatArray, theoretical: FloatArray, mean: float) -> tuple[float, float]:
    ok = np.isfinite(theoretical) & (theoretical != 0.0)
    if not np.any(ok):
        return math.nan, math.nan
    reference = float(np.mean(theoretical[ok]))
    of_mean = (mean - reference) / reference * 100.0
    abs_error = float(np.mean(np.abs(values[ok] - theoretical[ok]) / np.abs(theoretical[ok])))
    return of_mean, abs_error * 100.0


def ground_statistics(steps: Sequence[StepEstimate],
                      grounds: Sequence[str] | None = None) -> list[GroundStatistics]:
    """Return the statistics of k and b per ground, in the order of ``grounds``.

    Steps whose k (or b) is not finite are left out of that quantity. The theoretical value of a
    ground is the one of its ground-truth message(s), ignored when NaN.
    """
    if grounds is None:
        grounds = list(dict.fromkeys(s.ground for s in steps))
    result = []
    for ground in grounds:
        chosen = [s for s in steps if s.ground == ground]
        if not chosen:
            continue
        k = np.array([s.stiffness_n_per_m for s in chosen], dtype=np.float64)
        k_th = np.array([s.theoretical_stiffness_n_per_m for s in chosen], dtype=np.float64)
        b = np.array([s.damping_n_s_per_m for s in chosen], dtype=np.float64)
        b_th = np.array([s.theoretical_damping_n_s_per_m for s in chosen], dtype=np.float64)
        k_ok, b_ok = np.isfinite(k), np.isfinite(b)
        k_mean, k_std = _mean_std(k[k_ok])
        b_mean, b_std = _mean_std(b[b_ok])
        k_err = _errors(k[k_ok], k_th[k_ok], k_mean)
        b_err = _errors(b[b_ok], b_th[b_ok], b_mean)
        k_ref = k_th[np.isfinite(k_th)]
        b_ref = b_th[np.isfinite(b_th)]
        result.append(GroundStatistics(
            ground=ground, count=int(np.count_nonzero(k_ok)), stiffness_mean=k_mean,
            stiffness_std=k_std,
            stiffness_theoretical=float(np.mean(k_ref)) if k_ref.size else math.nan,
            stiffness_error_of_mean_pct=k_err[0], stiffness_mean_abs_error_pct=k_err[1],
            damping_mean=b_mean, damping_std=b_std,
            damping_theoretical=float(np.mean(b_ref)) if b_ref.size else math.nan,
            damping_error_of_mean_pct=b_err[0], damping_mean_abs_error_pct=b_err[1]))
    return result


def confusion_matrix(estimates: Sequence[TerrainPoint],
                     truth_order: Sequence[str] | None = None) -> Confusion:
    """Tally estimated labels against the true grounds at the estimates' stamps.

    Rows are the true grounds (in ``truth_order``, then by first appearance); columns are the
    true grounds, then any other label estimated, then 'unknown' when it occurs. Estimates
    without a ground in force are counted in ``unlabelled`` only.
    """
    labelled = [e for e in estimates if e.truth != NO_GROUND]
    truth: list[str] = [g for g in (truth_order or ()) if any(e.truth == g for e in labelled)]
    for e in labelled:
        if e.truth not in truth:
            truth.append(e.truth)
    others = sorted({e.label for e in labelled} - set(truth) - {UNKNOWN_LABEL})
    predicted = truth + others
    if any(e.label == UNKNOWN_LABEL for e in labelled) and UNKNOWN_LABEL not in predicted:
        predicted.append(UNKNOWN_LABEL)
    counts = np.zeros((len(truth), len(predicted)), dtype=np.int64)
    for e in labelled:
        counts[truth.index(e.truth), predicted.index(e.label)] += 1
    rows = counts.sum(axis=1)
    diagonal = np.array([counts[i, predicted.index(t)] for i, t in enumerate(truth)],
                        dtype=np.float64)
    recall = diagonal / np.maximum(rows, 1)
    mean_recall = float(np.mean(recall)) if len(truth) else math.nan
    return Confusion(tuple(truth), tuple(predicted), counts, recall, mean_recall,
                     unlabelled=len(estimates) - len(labelled))


def scaled_gaussian_bell(values: npt.ArrayLike, edges: npt.ArrayLike,
                         x: npt.ArrayLike) -> FloatArray:
    """Return the scaled Gaussian bell of ``values`` at ``x`` (HADE paper, eq. 20).

    f is the Gaussian of the values' mean and standard deviation, n the histogram of the values
    over the bins ``edges``. The bell is f scaled so that its sum over the bin centres equals
    the sum of n: G = f * sum(n) / sum(f), which draws it over the histogram in the same unit
    (steps per bin). Zeros when fewer than two values or no spread.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    xs = np.asarray(x, dtype=np.float64)
    e = np.asarray(edges, dtype=np.float64)
    if v.size < 2 or float(np.std(v)) == 0.0:
        return np.zeros_like(xs)
    mean, std = float(np.mean(v)), float(np.std(v, ddof=1))
    counts, _ = np.histogram(v, e)
    centres = 0.5 * (e[1:] + e[:-1])

    def gaussian(points: FloatArray) -> FloatArray:
        return np.exp(-0.5 * ((points - mean) / std) ** 2) / (std * math.sqrt(2.0 * math.pi))

    at_centres = gaussian(centres)
    if float(at_centres.sum()) <= 0.0:
        return np.zeros_like(xs)
    return gaussian(xs) * float(counts.sum()) / float(at_centres.sum())


# --------------------------------------------------------------------------- plots


def _colours(grounds: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    palette = colormaps['tab10']
    colours: dict[str, Any] = {}
    index = 0
    for ground in grounds:
        if ground == NO_GROUND:
            colours[ground] = _NO_GROUND_COLOUR
        else:
            colours[ground] = palette(index % 10)
            index += 1
    return colours


def _colour_map(data: ReportData) -> dict[str, Any]:
    # One colour per ground for every plot: the grounds in time order, then unused ones.
    grounds = _ordered_grounds(data)
    grounds += [g.label for g in data.ground_truth if g.label not in grounds]
    return _colours(list(dict.fromkeys(grounds)))


def _save(figure: Figure, path: Path) -> Path:
    FigureCanvasAgg(figure)
    figure.savefig(path, dpi=_DPI)
    return path


def _shade_grounds(ax: Any, data: ReportData, colours: dict[str, Any], end_s: float) -> None:
    segments = data.ground_truth
    for i, segment in enumerate(segments):
        start = data.seconds(segment.start_ns)
        stop = data.seconds(segments[i + 1].start_ns) if i + 1 < len(segments) else end_s
        if stop > start and segment.label in colours:
            ax.axvspan(start, stop, color=colours[segment.label], alpha=0.08, lw=0)


def _limit_to_finals(ax: Any, values: Sequence[float]) -> None:
    # The provisional estimates of a contact start far from its final value; keep the axis on
    # the FINAL points (and the theoretical values) so that they stay readable.
    v = np.array([x for x in values if math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return
    low, high = float(np.min(v)), float(np.max(v))
    pad = 0.08 * (high - low) if high > low else max(abs(high) * 0.1, 1.0)
    ax.set_ylim(low - pad, high + pad)


def plot_over_time(data: ReportData, path: Path) -> Path:
    """Plot k and b of every FINAL step per leg against its touchdown time, by ground."""
    colours = _colour_map(data)
    shown = {s.ground for s in data.steps} | {g.label for g in data.ground_truth}
    grounds = [g for g in _ordered_grounds(data) if g in shown]
    legs = sorted({s.leg for s in data.steps} | set(data.legs))
    markers = {leg: _LEG_MARKERS[i % len(_LEG_MARKERS)] for i, leg in enumerate(legs)}
    figure = Figure(figsize=(11, 7.5), layout='constrained')
    ax_k, ax_b = figure.subplots(2, 1, sharex=True)
    times = [data.seconds(s.touchdown_ns) for s in data.steps]
    times += [data.seconds(t) for trace in data.traces for t in trace.stamps_ns]
    end_s = max(times) if times else 1.0
    for ax in (ax_k, ax_b):
        _shade_grounds(ax, data, colours, end_s)
    draw_traces = 0 < len(data.traces) <= MAX_TRACES
    if draw_traces:
        for ax, attribute in ((ax_k, 'stiffness_n_per_m'), (ax_b, 'damping_n_s_per_m')):
            lines = [np.column_stack(([data.seconds(s) for s in trace.stamps_ns],
                                      getattr(trace, attribute))) for trace in data.traces]
            ax.add_collection(LineCollection(lines, colors='0.6', linewidths=0.7, alpha=0.6,
                                             zorder=1))
    for ground in grounds:
        for leg in legs:
            chosen = [s for s in data.steps if s.ground == ground and s.leg == leg]
            if not chosen:
                continue
            t = [data.seconds(s.touchdown_ns) for s in chosen]
            style = {'color': colours[ground], 'marker': markers[leg], 's': 28,
                     'edgecolors': 'black', 'linewidths': 0.4, 'zorder': 3}
            ax_k.scatter(t, [s.stiffness_n_per_m for s in chosen], **style)
            ax_b.scatter(t, [s.damping_n_s_per_m for s in chosen], **style)
    for i, segment in enumerate(data.ground_truth):
        start = data.seconds(segment.start_ns)
        stop = (data.seconds(data.ground_truth[i + 1].start_ns)
                if i + 1 < len(data.ground_truth) else end_s)
        for ax, value in ((ax_k, segment.stiffness_n_per_m),
                          (ax_b, segment.damping_n_s_per_m)):
            if math.isfinite(value) and stop > start:
                ax.hlines(value, start, stop, colors=colours.get(segment.label, 'black'),
                          linestyles='--', lw=1.2, zorder=2)
    ax_k.set_ylabel('stiffness k (N/m)')
    ax_b.set_ylabel('damping b (N s/m)')
    ax_b.set_xlabel(f'touchdown time since the first message (s; t0 = {data.t0_ns / 1e9:.3f} s)')
    ax_k.set_title('Combined ground-robot stiffness k per step (FINAL estimates)')
    ax_b.set_title('Combined ground-robot damping b per step (FINAL estimates)')
    handles: list[Any] = [Patch(color=colours[g], label=g) for g in grounds]
    handles += [Line2D([], [], ls='', marker=markers[leg], color='white',
                       markeredgecolor='black', label=f'leg {leg}') for leg in legs]
    if any(math.isfinite(g.stiffness_n_per_m) or math.isfinite(g.damping_n_s_per_m)
           for g in data.ground_truth):
        handles.append(Line2D([], [], color='black', ls='--', label='theoretical'))
    if draw_traces:
        handles.append(Line2D([], [], color='0.6', lw=0.7, label='during contact (IDENTIFYING)'))
    elif data.traces:
        handles.append(Line2D([], [], ls='', label=f'{len(data.traces)} contacts: traces '
                              f'during contact not drawn (> {MAX_TRACES})'))
    _limit_to_finals(ax_k, [s.stiffness_n_per_m for s in data.steps]
                     + [g.stiffness_n_per_m for g in data.ground_truth])
    _limit_to_finals(ax_b, [s.damping_n_s_per_m for s in data.steps]
                     + [g.damping_n_s_per_m for g in data.ground_truth])
    ax_k.set_xlim(-0.02 * end_s, end_s * 1.02 if end_s > 0 else 1.0)
    for ax in (ax_k, ax_b):
        ax.grid(True, alpha=0.3)
    ax_k.legend(handles=handles, loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8,
                title='ground / leg', title_fontsize=8)
    return _save(figure, path)


def ground_bins(values: npt.ArrayLike, max_bins: int = 60) -> FloatArray:
    """Return histogram bin edges for one ground's values (unit of the values).

    numpy's 'auto' rule, narrowed to at most half a standard deviation per bin (up to
    ``max_bins``) so that the scaled bell of eq. (20), sampled at the bin centres, is not
    distorted by bins wider than the bell itself.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return np.array([0.0, 1.0])
    low, high = float(np.min(v)), float(np.max(v))
    if high <= low:
        pad = max(abs(low) * 0.02, 1e-6)
        return np.array([low - pad, low + pad])
    edges = np.histogram_bin_edges(v, bins='auto')
    std = float(np.std(v, ddof=1))
    if len(edges) > 1 and edges[1] - edges[0] > std / 2.0 and std > 0.0:
        count = min(max_bins, math.ceil((high - low) / (std / 2.0)))
        edges = np.linspace(low, high, max(count, 1) + 1)
    if len(edges) - 1 > max_bins:
        edges = np.linspace(low, high, max_bins + 1)
    return np.asarray(edges, dtype=np.float64)


def _use_log_axis(groups: Sequence[FloatArray]) -> bool:
    # Grounds a decade or more apart (e.g. damping of rigid ground vs sand, Tables 3-4 of the
    # HADE paper) are unreadable on one linear axis.
    means = [float(np.mean(v)) for v in groups if v.size]
    lows = [float(np.min(v)) for v in groups if v.size]
    return bool(means) and min(lows) > 0.0 and max(means) / min(means) >= 10.0


def plot_distributions(data: ReportData, path: Path) -> Path:
    """Plot per ground the scaled Gaussian bells (eq. 20) and the histograms of k and b.

    Each ground has its own bins (see ``ground_bins``) and its bell is scaled to its own
    histogram, so the y unit is steps per bin of that ground's histogram. The x axis turns
    logarithmic when the grounds' means are a decade or more apart.
    """
    grounds = [g for g in _ordered_grounds(data) if any(s.ground == g for s in data.steps)]
    colours = _colour_map(data)
    styles = ('-', '--', '-.', ':')
    figure = Figure(figsize=(12, 8), layout='constrained')
    axes = figure.subplots(2, 2, sharex='col')
    quantities = (('stiffness_n_per_m', 'theoretical_stiffness_n_per_m', 'stiffness k', 'N/m'),
                  ('damping_n_s_per_m', 'theoretical_damping_n_s_per_m', 'damping b',
                   'N s/m'))
    for column, (attribute, theory, name, unit) in enumerate(quantities):
        bell_ax, hist_ax = axes[0, column], axes[1, column]
        groups = []
        for ground in grounds:
            v = np.array([getattr(s, attribute) for s in data.steps if s.ground == ground],
                         dtype=np.float64)
            groups.append(v[np.isfinite(v)])
        log_axis = _use_log_axis(groups)
        has_theory = False
        for i, (ground, v) in enumerate(zip(grounds, groups, strict=True)):
            if v.size == 0:
                continue
            colour, style = colours[ground], styles[i % len(styles)]
            edges = ground_bins(v)
            mean = float(np.mean(v))
            spread = float(np.std(v, ddof=1)) if v.size > 1 else 0.0
            low, high = min(edges[0], mean - 4 * spread), max(edges[-1], mean + 4 * spread)
            if log_axis:
                low = max(low, edges[0] / 2.0)
                x = np.geomspace(low, high, 400)
            else:
                x = np.linspace(low, high, 400)
            bell = scaled_gaussian_bell(v, edges, x)
            label = f'{ground} (n={v.size})'
            if np.any(bell > 0):
                bell_ax.plot(x, bell, color=colour, ls=style, lw=2, label=label)
                hist_ax.plot(x, bell, color=colour, ls=style, lw=1)
            else:
                bell_ax.vlines(mean, 0, v.size, color=colour, ls=style, lw=2,
                               label=f'{label}, no spread')
            hist_ax.hist(v, bins=edges, color=colour, alpha=0.45, edgecolor=colour, label=label)
            reference = [getattr(s, theory) for s in data.steps
                         if s.ground == ground and math.isfinite(getattr(s, theory))]
            if reference:
                has_theory = True
                for ax in (bell_ax, hist_ax):
                    ax.axvline(float(np.mean(reference)), color=colour, ls=':', lw=1.5)
        bell_ax.set_title(f'Scaled Gaussian bells of {name} per ground (HADE eq. 20)')
        hist_ax.set_title(f'Histograms of {name} per ground')
        hist_ax.set_xlabel(f'{name} ({unit}){", log scale" if log_axis else ""}')
        for ax in (bell_ax, hist_ax):
            ax.set_ylabel('steps per bin')
            ax.grid(True, alpha=0.3)
            if log_axis:
                ax.set_xscale('log')
        handles, _ = bell_ax.get_legend_handles_labels()
        if has_theory:
            handles.append(Line2D([], [], color='black', ls=':', label='theoretical'))
        if handles:
            bell_ax.legend(handles=handles, fontsize=8)
            hist_ax.legend(fontsize=8)
    figure.suptitle('Distributions of the FINAL estimates per ground '
                    '(cf. Figs. 10-11 of Arevalo et al. 2015)')
    return _save(figure, path)


def plot_confusion(confusion: Confusion, path: Path) -> Path:
    """Plot the confusion matrix: row percentages as colours, counts and % as text."""
    rows, columns = len(confusion.truth), len(confusion.predicted)
    figure = Figure(figsize=(max(5.5, 1.3 * columns + 2.5), max(4.5, 0.9 * rows + 2.5)),
                    layout='constrained')
    ax = figure.subplots()
    percent = confusion.row_percent
    image = ax.imshow(percent, cmap='Blues', vmin=0.0, vmax=100.0, aspect='auto')
    for i in range(rows):
        for j in range(columns):
            colour = 'white' if percent[i, j] > 60.0 else 'black'
            ax.text(j, i, f'{confusion.counts[i, j]}\n{percent[i, j]:.1f} %', ha='center',
                    va='center', color=colour, fontsize=9)
    ax.set_xticks(range(columns), confusion.predicted, rotation=30, ha='right')
    ax.set_yticks(range(rows), [f'{t}\n(recall {100 * r:.1f} %)' for t, r in
                                zip(confusion.truth, confusion.recall, strict=True)])
    ax.set_xlabel('estimated label (terrain/estimate)')
    ax.set_ylabel('true ground (ground_truth/terrain)')
    ax.set_title(f'Classifier confusion matrix, {confusion.total} estimates\n'
                 f'mean recall {100 * confusion.mean_recall:.1f} %')
    colourbar = figure.colorbar(image, ax=ax)
    colourbar.set_label('share of the true ground (%)')
    return _save(figure, path)


def plot_gait(data: ReportData, path: Path) -> Path:
    """Plot the gait set-points over message time; SAFE_DEFAULT periods are shaded."""
    points = data.gait
    figure = Figure(figsize=(11, 12), layout='constrained')
    axes = figure.subplots(5, 1, sharex=True)
    t = [data.seconds(p.stamp_ns) for p in points]
    span = (t[-1] - t[0]) if len(t) > 1 else 1.0
    end = max(data.seconds(data.end_ns), t[-1] + 0.02 * span)
    # A latched set-point holds until the next one: draw steps that extend to the last time.
    times = t + [end]

    def series(values: Sequence[float]) -> list[float]:
        return list(values) + [values[-1]]

    safe = False
    for i, p in enumerate(points):
        if p.mode == MODE_SAFE_DEFAULT:
            safe = True
            for ax in axes:
                ax.axvspan(times[i], times[i + 1], color='tab:red', alpha=0.12, lw=0)
    step = {'where': 'post', 'lw': 1.8}
    degrees = 180.0 / math.pi
    angles = axes[0]
    angles.step(times, series([p.touchdown_angle_rad * degrees for p in points]),
                label='touchdown angle (shank to vertical)', **step)
    angles.step(times, series([p.hip_initial_angle_rad * degrees for p in points]),
                label='initial hip angle', **step)
    angles.step(times, series([p.knee_initial_angle_rad * degrees for p in points]),
                label='initial knee angle', **step)
    angles.set_ylabel('angle (deg)')
    angles.set_title('Swing angles')
    rates = axes[1]
    rates.step(times, series([p.lift_rate_m_per_s for p in points]), label='lift rate', **step)
    rates.step(times, series([p.drop_rate_m_per_s for p in points]), label='drop rate', **step)
    rates.set_ylabel('foot speed (m/s)')
    rates.set_title('Vertical foot speed while lifting and dropping')
    height = axes[2]
    height.step(times, series([p.lift_height_m * 1000.0 for p in points]), label='lift height',
                color='tab:green', **step)
    height.set_ylabel('lift height (mm)')
    height.set_title('Vertical lift distance of the foot')
    softness = axes[3]
    softness.step(times, series([p.softness_index for p in points]), label='softness index',
                  color='tab:purple', **step)
    softness.set_ylim(-0.05, 1.05)
    softness.set_ylabel('softness index (0 firm .. 1 soft)')
    softness.set_title('Ground on the FROG-I scale (ESBR = 0 .. PS4 = 1)')
    previous = ''
    for i, p in enumerate(points):
        if p.substrate != previous:
            softness.annotate(p.substrate or '?', (times[i], 1.0), fontsize=8, va='top',
                              xytext=(3, -2), textcoords='offset points')
            previous = p.substrate
    stiffness = axes[4]
    legs = sorted({leg for p in points for leg in p.leg_stiffness_n_per_m})
    for leg in legs:
        stiffness.step(times, series([p.leg_stiffness_n_per_m.get(leg, math.nan)
                                      for p in points]), label=f'leg {leg} set-point', **step)
    stiffness.step(times, series([p.target_total_stiffness_n_per_m for p in points]),
                   label='target total stiffness', color='black', ls='--', where='post', lw=1.2)
    stiffness.set_ylabel('stiffness (N/m)')
    stiffness.set_title('Leg stiffness set-points (springs in series: '
                        '1/K_total = 1/k_leg + 1/k_ground)')
    stiffness.set_xlabel(f'time since the first message (s; t0 = {data.t0_ns / 1e9:.3f} s)')
    for ax in axes:
        ax.grid(True, alpha=0.3)
        handles, _ = ax.get_legend_handles_labels()
        if safe:
            handles.append(Patch(color='tab:red', alpha=0.25, label='SAFE_DEFAULT mode'))
        ax.legend(handles=handles, loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8)
    figure.suptitle('Gait parameters over time (gait/parameters)')
    return _save(figure, path)


# --------------------------------------------------------------------------- summary


def _fmt(value: float, digits: int = 1) -> str:
    return f'{value:.{digits}f}' if math.isfinite(value) else 'n/a'


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ['| ' + ' | '.join(header) + ' |', '|' + ' --- |' * len(header)]
    lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
    return lines + ['']


def _missing(what: str, topics: str, hint: str = '') -> list[str]:
    text = f'_Not available: the bag has no {topics} topic, so there is no {what}._'
    return [text + (f' {hint}' if hint else ''), '']


def _contents_section(data: ReportData) -> list[str]:
    lines = ['## Bag contents', '',
             f'- bag: `{data.bag_path}` ({data.storage}), {data.message_count} messages',
             f'- legs: {", ".join(data.legs) if data.legs else "none found"}',
             (f'- time origin of the plots: t0 = {data.t0_ns / 1e9:.3f} s (message time, the '
              'earliest header stamp of the derived topics)' if data.end_ns else
              '- no derived topic in the bag: only its contents are listed'), '']
    rows = [(f'`{t.name}`', f'`{t.msgtype}`', str(t.count), 'yes' if t.decoded else 'no',
             t.note) for t in sorted(data.topics, key=lambda t: t.name)]
    lines += _table(('topic', 'type', 'messages', 'read', 'note'), rows)
    if data.decode_errors:
        bad = ', '.join(f'`{k}`: {v}' for k, v in sorted(data.decode_errors.items()))
        lines += [f'Messages that could not be decoded and were skipped: {bad}.', '']
    return lines


def _steps_section(data: ReportData, plot: str | None) -> list[str]:
    lines = ['## Stiffness and damping per step', '']
    if not data.impedance_topics:
        return lines + _missing('per-step impedance', '`/<leg>/impedance`',
                                'Run `legged-terrain process` on the bag first.')
    if plot:
        lines += [f'![k and b per step]({plot})', '',
                  'Each point is the FINAL estimate of one contact at its touchdown time, '
                  'coloured by the ground in force (background shading), one marker per leg; '
                  'dashed lines: theoretical values from the ground truth; grey traces: the '
                  'estimates during contact.', '']
    rows = []
    for leg in sorted(set(data.legs) | {s.leg for s in data.steps}):
        rows.append((leg, str(data.contacts.get(leg, 0)) if data.contact_topics else 'n/a',
                     str(sum(1 for s in data.steps if s.leg == leg)),
                     str(len(data.rejected.get(leg, []))),
                     str(data.identifying_counts.get(leg, 0)),
                     str(data.features.get(leg, 0)) if data.has_features_topic else 'n/a'))
    lines += _table(('leg', 'contacts', 'FINAL', 'REJECTED', 'IDENTIFYING messages',
                     'step_features'), rows)
    reasons: dict[str, int] = {}
    for items in data.rejected.values():
        for reason in items:
            reasons[reason] = reasons.get(reason, 0) + 1
    if reasons:
        lines += ['Rejection reasons: ' + '; '.join(
            f'{reason} ({count})' for reason, count in sorted(reasons.items())) + '.', '']
    if not data.steps:
        lines += ['_No FINAL impedance estimate in the bag._', '']
    return lines


def _grounds_section(data: ReportData, plot: str | None) -> list[str]:
    lines = ['## Per ground', '']
    if not data.steps:
        return lines + ['_Not available: no FINAL impedance estimate to group by ground._', '']
    if not data.has_ground_truth_topic:
        lines += ['_The bag has no `/ground_truth/terrain` topic: every step is in the group '
                  f'"{NO_GROUND}", and there is no theoretical value to compare with._', '']
    if plot:
        lines += [f'![distributions per ground]({plot})', '',
                  'Top: scaled Gaussian bells of the HADE paper (eq. 20), the Gaussian of each '
                  "ground's mean and standard deviation scaled to its histogram; bottom: the "
                  'histograms, each ground with its own bins; dotted: theoretical values.', '']
    stats = ground_statistics(data.steps, _ordered_grounds(data))
    lines += ['### Stiffness k (N/m)', '']
    lines += _table(
        ('ground', 'steps', 'mean k (N/m)', 'std k (N/m)', 'theoretical k (N/m)',
         'error of the mean (%)', 'mean abs error (%)'),
        [(s.ground, str(s.count), _fmt(s.stiffness_mean), _fmt(s.stiffness_std),
          _fmt(s.stiffness_theoretical), _fmt(s.stiffness_error_of_mean_pct, 2),
          _fmt(s.stiffness_mean_abs_error_pct, 2)) for s in stats])
    lines += ['### Damping b (N s/m)', '']
    lines += _table(
        ('ground', 'steps', 'mean b (N s/m)', 'std b (N s/m)', 'theoretical b (N s/m)',
         'error of the mean (%)', 'mean abs error (%)'),
        [(s.ground, str(s.count), _fmt(s.damping_mean, 3), _fmt(s.damping_std, 3),
          _fmt(s.damping_theoretical, 3), _fmt(s.damping_error_of_mean_pct, 2),
          _fmt(s.damping_mean_abs_error_pct, 2)) for s in stats])
    lines += ['Error of the mean = (mean - theoretical) / theoretical; mean abs error = mean over '
              'the steps of |k - theoretical| / theoretical (the HADE paper\'s Table 2 "mean '
              'error"). Std is the sample standard deviation (n - 1); n/a where undefined.', '']
    legs = sorted({s.leg for s in data.steps})
    if len(legs) > 1:
        rows = []
        for ground in _ordered_grounds(data):
            for leg in legs:
                chosen = [s for s in data.steps if s.ground == ground and s.leg == leg]
                if not chosen:
                    continue
                k = np.array([s.stiffness_n_per_m for s in chosen])
                b = np.array([s.damping_n_s_per_m for s in chosen])
                k_mean, k_std = _mean_std(k[np.isfinite(k)])
                b_mean, b_std = _mean_std(b[np.isfinite(b)])
                rows.append((ground, leg, str(len(chosen)), _fmt(k_mean), _fmt(k_std),
                             _fmt(b_mean, 3), _fmt(b_std, 3)))
        lines += ['### Per ground and leg', '']
        lines += _table(('ground', 'leg', 'steps', 'mean k (N/m)', 'std k (N/m)',
                         'mean b (N s/m)', 'std b (N s/m)'), rows)
    return lines


def _confusion_section(data: ReportData, confusion: Confusion | None,
                       plot: str | None) -> list[str]:
    lines = ['## Classifier: confusion matrix', '']
    if not data.has_estimate_topic:
        return lines + _missing('classifier evaluation', '`/terrain/estimate`')
    if not data.has_ground_truth_topic:
        lines += _missing('confusion matrix', '`/ground_truth/terrain`',
                          'The estimates cannot be compared with a true ground; their labels:')
        statuses = ('OK', 'UNKNOWN', 'LOW_CONFIDENCE', 'STALE')
        labels = list(dict.fromkeys(e.label for e in data.estimates))
        rows = [(label, str(sum(1 for e in data.estimates if e.label == label)),
                 *(str(sum(1 for e in data.estimates if e.label == label and e.status == i))
                   for i in range(len(statuses)))) for label in labels]
        return lines + _table(('estimated label', 'estimates', *statuses), rows)
    if confusion is None or confusion.total == 0:
        return lines + ['_No terrain estimate is stamped while a ground truth is in force._', '']
    if plot:
        lines += [f'![confusion matrix]({plot})', '']
    lines += [f"{confusion.total} estimates (one per classified step, 'unknown' included) "
              'against the ground in force at their header stamps; rows: true ground, '
              'columns: estimated label.', '']
    if data.estimate_repeats:
        lines += [f'{data.estimate_repeats} republication(s) of an already counted estimate '
                  '(same leg, step and stamp, e.g. on turning STALE) are not counted again.', '']
    if confusion.unlabelled:
        lines += [f'{confusion.unlabelled} estimate(s) stamped before the first ground-truth '
                  'message are left out.', '']
    header = ('true \\ estimated', *confusion.predicted, 'total')
    lines += ['### Counts', '']
    lines += _table(header, [
        (truth, *(str(int(c)) for c in confusion.counts[i]), str(int(confusion.counts[i].sum())))
        for i, truth in enumerate(confusion.truth)])
    lines += ['### Row-normalized (%)', '']
    lines += _table(header[:-1], [
        (truth, *(_fmt(float(p)) for p in confusion.row_percent[i]))
        for i, truth in enumerate(confusion.truth)])
    lines += ['### Recall per ground', '']
    lines += _table(('ground', 'estimates', 'correct', 'recall (%)'), [
        (truth, str(int(confusion.counts[i].sum())),
         str(int(confusion.counts[i, confusion.predicted.index(truth)])),
         _fmt(100.0 * float(confusion.recall[i]))) for i, truth in enumerate(confusion.truth)])
    correct = sum(int(confusion.counts[i, confusion.predicted.index(t)])
                  for i, t in enumerate(confusion.truth))
    lines += [f'**Mean recall: {_fmt(100.0 * confusion.mean_recall)} %** (the mean of the '
              "per-ground recalls, the FROG-I paper's average correct rate); share of correct "
              f'estimates: {_fmt(100.0 * correct / confusion.total)} %.', '']
    return lines


def _gait_section(data: ReportData, plot: str | None) -> list[str]:
    lines = ['## Gait parameters', '']
    if not data.has_gait_topic:
        return lines + _missing('gait parameter history', '`/gait/parameters`')
    if not data.gait:
        return lines + ['_The `/gait/parameters` topic holds no decodable message._', '']
    if plot:
        lines += [f'![gait parameters over time]({plot})', '']
    points = data.gait
    end = points[-1].stamp_ns
    safe_ns = sum(points[i + 1].stamp_ns - p.stamp_ns for i, p in enumerate(points[:-1])
                  if p.mode == MODE_SAFE_DEFAULT)
    safe_count = sum(1 for p in points if p.mode == MODE_SAFE_DEFAULT)
    duration = end - points[0].stamp_ns
    share = f' ({100.0 * safe_ns / duration:.1f} % of the time)' if duration > 0 else ''
    lines += [f'{len(points)} messages; {safe_count} in SAFE_DEFAULT mode{share}.', '']
    reasons: dict[str, int] = {}
    for p in points:
        if p.mode == MODE_SAFE_DEFAULT:
            reasons[p.reason or 'no reason given'] = reasons.get(p.reason or 'no reason given',
                                                                 0) + 1
    if reasons:
        lines += ['Safe-default reasons: ' + '; '.join(
            f'{r} ({c})' for r, c in sorted(reasons.items())) + '.', '']
    degrees = 180.0 / math.pi
    rows = []
    for substrate in dict.fromkeys(p.substrate for p in points):
        chosen = [p for p in points if p.substrate == substrate]

        def mean(values: Iterable[float]) -> float:
            v = np.array(list(values), dtype=np.float64)
            v = v[np.isfinite(v)]
            return float(np.mean(v)) if v.size else math.nan

        rows.append((substrate or '?', str(len(chosen)),
                     _fmt(mean(p.touchdown_angle_rad * degrees for p in chosen)),
                     _fmt(mean(p.hip_initial_angle_rad * degrees for p in chosen)),
                     _fmt(mean(p.knee_initial_angle_rad * degrees for p in chosen)),
                     _fmt(mean(p.lift_rate_m_per_s for p in chosen), 3),
                     _fmt(mean(p.drop_rate_m_per_s for p in chosen), 3),
                     _fmt(mean(p.lift_height_m * 1000.0 for p in chosen)),
                     _fmt(mean(v for p in chosen for v in p.leg_stiffness_n_per_m.values()))))
    lines += ['Mean set-points per substrate:', '']
    lines += _table(('substrate', 'messages', 'touchdown (deg)', 'hip (deg)', 'knee (deg)',
                     'lift rate (m/s)', 'drop rate (m/s)', 'lift height (mm)',
                     'leg stiffness (N/m)'), rows)
    return lines


# --------------------------------------------------------------------------- entry point


def write_report(bag_path: str | Path, out_dir: str | Path) -> Path:
    """Write the plots and ``summary.md`` of the bag at ``bag_path`` into ``out_dir``.

    Returns the path of ``summary.md``. Raises ``BagError`` when the bag cannot be read or holds
    no message. Plots whose data is missing are not written (an older one of the same name in
    ``out_dir`` is removed) and their section of the summary says what is missing.
    """
    data = read_report_data(bag_path)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BagError(f'cannot create the report folder {out}: {error}') from error
    for name in PLOT_FILES:
        (out / name).unlink(missing_ok=True)
    confusion = None
    if data.has_ground_truth_topic and data.estimates:
        confusion = confusion_matrix(data.estimates, _ordered_grounds(data))
    written: dict[str, str | None] = dict.fromkeys(PLOT_FILES)
    if data.steps:
        written[OVER_TIME_PNG] = plot_over_time(data, out / OVER_TIME_PNG).name
        written[DISTRIBUTIONS_PNG] = plot_distributions(data, out / DISTRIBUTIONS_PNG).name
    if confusion is not None and confusion.total:
        written[CONFUSION_PNG] = plot_confusion(confusion, out / CONFUSION_PNG).name
    if data.gait:
        written[GAIT_PNG] = plot_gait(data, out / GAIT_PNG).name
    lines = [f'# Report of `{Path(bag_path).name}`', '',
             'Written by `legged-terrain report`. All times are message times (header stamps).',
             '']
    lines += _contents_section(data)
    lines += _steps_section(data, written[OVER_TIME_PNG])
    lines += _grounds_section(data, written[DISTRIBUTIONS_PNG])
    lines += _confusion_section(data, confusion, written[CONFUSION_PNG])
    lines += _gait_section(data, written[GAIT_PNG])
    summary = out / SUMMARY_MD
    summary.write_text('\n'.join(lines).rstrip('\n') + '\n', encoding='utf-8')
    return summary


__all__ = [
    'CONFUSION_PNG', 'DERIVED_TYPES', 'DISTRIBUTIONS_PNG', 'GAIT_PNG', 'NO_GROUND',
    'OVER_TIME_PNG', 'PLOT_FILES', 'SUMMARY_MD', 'UNKNOWN_LABEL', 'Confusion', 'GaitPoint',
    'GroundSegment', 'GroundStatistics', 'GroundTruthTimeline', 'ImpedanceTrace', 'ReportData',
    'StepEstimate', 'TerrainPoint', 'TopicSummary', 'confusion_matrix', 'ground_bins',
    'ground_statistics', 'plot_confusion', 'plot_distributions', 'plot_gait', 'plot_over_time',
    'read_report_data', 'scaled_gaussian_bell', 'write_report',
]
