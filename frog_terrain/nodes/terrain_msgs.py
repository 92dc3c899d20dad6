"""legged_terrain_msgs/TerrainEstimate <-> the classifier's core (``frog_terrain.knn``)."""

from collections.abc import Sequence
from dataclasses import dataclass
import math

from legged_terrain_msgs.msg import TerrainEstimate

from legged_terrain.ros.time import ns_to_stamp, stamp_to_ns


@dataclass(frozen=True)
class TerrainClassification:
    """What the substrate classifier says about the ground, before it becomes a message.

    Attributes:
        stamp_ns: message time of the evidence (end of the classified window), ns.
        label: class name or 'unknown'.
        status: one of TerrainEstimate.STATUS_* (OK, UNKNOWN, LOW_CONFIDENCE, STALE).
        confidence: share of the rank-weighted votes won by label, [0, 1]; 0 when unknown.
        class_names, class_scores: every class and its vote share.
        leg, step_index: the step that produced it.
        stiffness_n_per_m, damping_n_s_per_m: latest combined impedance (NaN when unknown).
        model_id: the model file's content hash.
    """

    stamp_ns: int
    label: str
    status: int
    confidence: float
    class_names: tuple[str, ...]
    class_scores: tuple[float, ...]
    leg: str = ''
    step_index: int = 0
    stiffness_n_per_m: float = math.nan
    damping_n_s_per_m: float = math.nan
    model_id: str = ''


def unknown_classification(stamp_ns: int, class_names: Sequence[str], model_id: str = '',
                           leg: str = '', step_index: int = 0) -> TerrainClassification:
    """Return the 'unknown' estimate (no evidence, or input that could not be classified)."""
    return TerrainClassification(stamp_ns, TerrainEstimate.LABEL_UNKNOWN,
                                 TerrainEstimate.STATUS_UNKNOWN, 0.0, tuple(class_names),
                                 tuple(0.0 for _ in class_names), leg, step_index,
                                 model_id=model_id)


def terrain_to_msg(c: TerrainClassification) -> TerrainEstimate:
    """Return the TerrainEstimate message of a classification."""
    msg = TerrainEstimate()
    msg.header.stamp = ns_to_stamp(max(int(c.stamp_ns), 0))
    msg.header.frame_id = ''
    msg.label = c.label
    msg.status = int(c.status)
    msg.confidence = float(c.confidence)
    msg.class_names = list(c.class_names)
    msg.class_scores = [float(s) for s in c.class_scores]
    msg.leg = c.leg
    msg.step_index = int(c.step_index) & 0xFFFFFFFF
    msg.stiffness_n_per_m = float(c.stiffness_n_per_m)
    msg.damping_n_s_per_m = float(c.damping_n_s_per_m)
    msg.model_id = c.model_id
    return msg


def terrain_from_msg(msg: TerrainEstimate) -> TerrainClassification:
    """Return the core view of a TerrainEstimate message."""
    return TerrainClassification(
        stamp_to_ns(msg.header.stamp), str(msg.label), int(msg.status), float(msg.confidence),
        tuple(str(n) for n in msg.class_names), tuple(float(s) for s in msg.class_scores),
        str(msg.leg), int(msg.step_index), float(msg.stiffness_n_per_m),
        float(msg.damping_n_s_per_m), str(msg.model_id))


__all__ = ['TerrainClassification', 'terrain_from_msg', 'terrain_to_msg',
           'unknown_classification']
