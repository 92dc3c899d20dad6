"""GaitParameters <-> the gait core, and the core's view of the gait adapter's inputs.

``TerrainEstimate`` and ``ImpedanceEstimate`` are read here field by field into the core's
``TerrainObservation`` and ``ImpedanceObservation``: only the fields the gait adapter uses (the
full message <-> core mappings are in ``conversions/terrain.py`` and ``conversions/impedance.py``).
"""

import math

from builtin_interfaces.msg import Time
from legged_terrain_msgs.msg import GaitParameters, ImpedanceEstimate, TerrainEstimate
import numpy as np

from legged_terrain.gait.adaptation import (
    GaitMode,
    GaitOutput,
    GaitProfile,
    ImpedanceObservation,
    TerrainObservation,
)
from legged_terrain.ros.time import s_to_stamp, stamp_to_ns, stamp_to_s


def _time_or_nan(stamp: Time) -> float:
    """Return a stamp in float seconds, NaN for the zero stamp ("not set")."""
    return math.nan if stamp_to_ns(stamp) == 0 else stamp_to_s(stamp)


def terrain_observation_from_msg(message: TerrainEstimate) -> TerrainObservation:
    """Return what the gait adapter reads from a ``TerrainEstimate``."""
    return TerrainObservation(
        stamp_s=stamp_to_s(message.header.stamp),
        label=str(message.label),
        status=int(message.status),
        confidence=float(message.confidence),
        class_names=tuple(str(name) for name in message.class_names),
        class_scores=tuple(message.class_scores),
        stiffness_n_per_m=float(message.stiffness_n_per_m),
        leg=str(message.leg),
        step_index=int(message.step_index),
    )


def impedance_observation_from_msg(message: ImpedanceEstimate) -> ImpedanceObservation:
    """Return what the gait adapter reads from an ``ImpedanceEstimate``."""
    return ImpedanceObservation(
        stamp_s=stamp_to_s(message.header.stamp),
        leg=str(message.leg),
        status=int(message.status),
        stiffness_n_per_m=float(message.stiffness_n_per_m),
        stiffness_std_n_per_m=float(message.stiffness_std_n_per_m),
        converged=bool(message.converged),
        touchdown_stamp_s=_time_or_nan(message.touchdown_stamp),
        step_index=int(message.step_index),
        reason=str(message.reason),
    )


def gait_to_msg(output: GaitOutput, frame_id: str = '',
                with_profile: bool = True) -> GaitParameters:
    """Return the ``GaitParameters`` message of a core output (stamp from ``output.stamp_s``).

    ``inf`` ground stiffness (effectively rigid) is kept as ``inf``; NaN means unknown. Without
    ``with_profile`` (a robot whose planner owns the gait: ``gait_profile: none``) the gait
    profile fields (touchdown and initial angles, lift and drop rates, lift height) are NaN:
    not driven; the leg stiffness set-points and the terrain fields are filled as always.
    """
    message = GaitParameters()
    message.header.stamp = s_to_stamp(max(0.0, output.stamp_s))
    message.header.frame_id = frame_id
    message.mode = int(output.mode)
    message.reason = output.reason
    message.substrate = output.substrate
    message.softness_index = float(output.softness_index)
    profile = output.profile
    fields = ('touchdown_angle_rad', 'hip_initial_angle_rad', 'knee_initial_angle_rad',
              'lift_rate_m_per_s', 'drop_rate_m_per_s', 'lift_height_m')
    for name in fields:
        setattr(message, name, float(getattr(profile, name)) if with_profile else math.nan)
    message.target_total_stiffness_n_per_m = float(output.target_total_stiffness_n_per_m)
    message.legs = list(output.legs)
    message.leg_stiffness_n_per_m = [float(v) for v in output.leg_stiffness_n_per_m]
    message.ground_stiffness_n_per_m = [float(v) for v in output.ground_stiffness_n_per_m]
    return message


def gait_from_msg(message: GaitParameters) -> GaitOutput:
    """Return the core output carried by a ``GaitParameters`` message (``notes`` from reason).

    Raises ValueError when the per-leg arrays do not match ``legs`` or the mode is not known.
    """
    legs = tuple(str(leg) for leg in message.legs)
    leg_k = np.asarray(message.leg_stiffness_n_per_m, dtype=np.float64).reshape(-1)
    ground_k = np.asarray(message.ground_stiffness_n_per_m, dtype=np.float64).reshape(-1)
    if leg_k.shape != (len(legs),) or ground_k.shape != (len(legs),):
        raise ValueError(f'GaitParameters has {len(legs)} legs but {leg_k.size} leg and '
                         f'{ground_k.size} ground stiffnesses; expected one of each per leg')
    try:
        mode = GaitMode(int(message.mode))
    except ValueError:
        raise ValueError(f'GaitParameters mode {message.mode} not known') from None
    return GaitOutput(
        stamp_s=stamp_to_s(message.header.stamp),
        mode=mode,
        reason=str(message.reason),
        substrate=str(message.substrate),
        softness_index=float(message.softness_index),
        profile=GaitProfile(
            touchdown_angle_rad=float(message.touchdown_angle_rad),
            hip_initial_angle_rad=float(message.hip_initial_angle_rad),
            knee_initial_angle_rad=float(message.knee_initial_angle_rad),
            lift_rate_m_per_s=float(message.lift_rate_m_per_s),
            drop_rate_m_per_s=float(message.drop_rate_m_per_s),
            lift_height_m=float(message.lift_height_m),
        ),
        target_total_stiffness_n_per_m=float(message.target_total_stiffness_n_per_m),
        legs=legs,
        leg_stiffness_n_per_m=leg_k,
        ground_stiffness_n_per_m=ground_k,
        notes=tuple(part for part in str(message.reason).split('; ') if part),
    )


__all__ = ['gait_from_msg', 'gait_to_msg', 'impedance_observation_from_msg',
           'terrain_observation_from_msg']
