"""legged_terrain_msgs/StepFeatures <-> the feature extractor core (``frog_terrain.features``)."""

from dataclasses import dataclass

from legged_terrain_msgs.msg import StepFeatures
import numpy as np
import numpy.typing as npt

from frog_terrain.features import StepResult
from legged_terrain.ros.time import ns_to_stamp, stamp_to_ns


@dataclass(frozen=True)
class StepFeatureVector:
    """A named feature vector as received on step_features.

    Attributes:
        stamp_ns: message time at which the window closed, ns.
        leg, step_index: the moving leg and its contact index.
        window_start_ns, window_end_ns: stamps of the window's first and last samples, ns.
        names: feature names; values: (len(names),) values.
        force_sample_count, joint_sample_count: samples in the window.
    """

    stamp_ns: int
    leg: str
    step_index: int
    window_start_ns: int
    window_end_ns: int
    names: tuple[str, ...]
    values: npt.NDArray[np.float64]
    force_sample_count: int
    joint_sample_count: int


def step_features_to_msg(result: StepResult, names: tuple[str, ...]) -> StepFeatures:
    """Return the StepFeatures message of a published window (``result.values`` not None)."""
    if result.values is None:
        raise ValueError(f'window of {result.leg} step {result.step_index} was dropped '
                         f'({result.drop_reason}); it has no features to publish')
    msg = StepFeatures()
    msg.header.stamp = ns_to_stamp(result.closed_ns)
    msg.header.frame_id = ''
    msg.leg = result.leg
    msg.step_index = int(result.step_index) & 0xFFFFFFFF
    msg.window_start = ns_to_stamp(result.start_ns)
    msg.window_end = ns_to_stamp(result.end_ns)
    msg.names = list(names)
    msg.values = [float(v) for v in result.values]
    msg.force_sample_count = int(result.sample_count)
    msg.joint_sample_count = int(result.sample_count)
    return msg


def step_features_from_msg(msg: StepFeatures) -> StepFeatureVector:
    """Return the core view of a StepFeatures message (values as float64, NaN kept)."""
    return StepFeatureVector(
        stamp_ns=stamp_to_ns(msg.header.stamp), leg=str(msg.leg), step_index=int(msg.step_index),
        window_start_ns=stamp_to_ns(msg.window_start), window_end_ns=stamp_to_ns(msg.window_end),
        names=tuple(str(n) for n in msg.names),
        values=np.asarray(msg.values, dtype=np.float64),
        force_sample_count=int(msg.force_sample_count),
        joint_sample_count=int(msg.joint_sample_count))


__all__ = ['StepFeatureVector', 'step_features_from_msg', 'step_features_to_msg']
