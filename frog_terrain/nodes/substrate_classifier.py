"""substrate_classifier: multilevel weighted kNN on step_features -> terrain/estimate (latched)."""

import math
from pathlib import Path
import statistics

from legged_terrain_msgs.msg import ImpedanceEstimate, StepFeatures, TerrainEstimate
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

import frog_terrain
from frog_terrain.classifier_frame import frame_permutation
from frog_terrain.errors import FrogTerrainError, NonFiniteFeaturesError
from frog_terrain.model import align_features, check_layout, load_model_file
from frog_terrain.nodes._params import declare, declare_layout
from frog_terrain.nodes.features_msgs import StepFeatureVector, step_features_from_msg
from frog_terrain.nodes.terrain_msgs import (
    TerrainClassification,
    terrain_to_msg,
    unknown_classification,
)
from legged_terrain.ros import qos
from legged_terrain.ros.diagnostics import DropCounter
from legged_terrain.ros.node_main import run_node
from legged_terrain.ros.stamps import FUTURE_STAMP, RESTART, MessageClock, restart_text
from legged_terrain.ros.time import StampError, stamp_to_ns

DEFAULT_MODEL = Path(frog_terrain.__file__).resolve().parent / 'data' / 'frog_default_model.npz'
"""The shipped model (package data), trained on the simulator's five substrates."""


class SubstrateClassifierNode(Node):
    """Classify the ground substrate of every step and publish the terrain estimate.

    Subscribes ``step_features`` (legged_terrain_msgs/StepFeatures, qos.EVENTS) and, for the
    stiffness/damping fields, ``<leg>/impedance`` (legged_terrain_msgs/ImpedanceEstimate,
    qos.EVENTS; FINAL estimates only). Publishes ``terrain/estimate``
    (legged_terrain_msgs/TerrainEstimate, qos.LATCHED: a late subscriber gets the latest at
    once): 'unknown' (STATUS_UNKNOWN) at start and for a step that cannot be classified (feature
    names differ from the model's, non-finite values, or, with a calibrated model, a window
    that matches no class: farther from every training row than the model's ``max_distance``);
    otherwise the label with its confidence (a calibrated model: the held-out accuracy at its
    vote share; else the rank-weighted vote share) (STATUS_OK, or STATUS_LOW_CONFIDENCE under
    ``min_confidence``);
    STATUS_STALE once no step arrived for ``stale_after_s`` of node time (ROS time: simulated
    time under use_sim_time). ``/diagnostics`` counts drops by reason.

    Parameters (read-only): ``model_path`` (string; '' = the shipped model
    ``frog_terrain/data/frog_default_model.npz``), ``k`` (int, 0 = the model's k),
    ``min_confidence`` (0..1, default 0.5), ``stale_after_s`` (s, 0 = never, default 10),
    and the layout parameters of the feature extractor (``description``, ``legs``, ``joints``
    or ``joint_names`` with ``joints_per_leg``, ``force_scale``, ``force_units``,
    ``use_commands``, ``use_efforts``; FROG-I's by default; ``legs`` also name the impedance
    topics), ``clock_jump_back_s`` (s, 1): a step or an impedance stamped this far behind the
    newest one is a restarted source, and the legs' impedance of before is forgotten (counted
    as the event ``source_restart``). The node refuses to start (ValueError in one line saying
    why) without a usable model, or with a model trained for another layout (naming what
    differs).

    ``clock_jump_forward_s`` (s, 60): a stamp this far ahead of the newest one is a glitch,
    dropped as ``future_stamp``, unless a later one within ``clock_jump_back_s`` confirms it
    (then a restart; ``legged_terrain.ros.stamps.MessageClock``).
    """

    def __init__(self, **kwargs) -> None:
        """Load the model (or refuse to start), then subscribe and publish 'unknown'."""
        super().__init__('substrate_classifier', **kwargs)
        ro = {'read_only': True}
        declare(self, 'model_path', '', ParameterDescriptor(
            description="classifier model file (.npz); '' = the shipped default model", **ro))
        declare(self, 'k', 0, ParameterDescriptor(
            description="neighbours; 0 = the model's k", **ro,
            integer_range=[IntegerRange(from_value=0, to_value=1000, step=1)]))
        declare(self, 'min_confidence', 0.5, ParameterDescriptor(
            description='vote share under which the status is LOW_CONFIDENCE', **ro,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1.0)]))
        declare(self, 'stale_after_s', 10.0, ParameterDescriptor(
            description='node time without a step after which the estimate is STALE, s '
                        '(0 = never)', **ro,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=3600.0)]))
        declare(self, 'clock_jump_back_s', 1.0, ParameterDescriptor(
            description='stamps this far behind the newest one are a restarted source: the '
                        "legs' impedance is forgotten, s", **ro,
            floating_point_range=[FloatingPointRange(from_value=1e-3, to_value=1e6)]))
        declare(self, 'clock_jump_forward_s', 60.0, ParameterDescriptor(
            description='a stamp this far ahead of the newest one is dropped (future_stamp) '
                        'unless the next one confirms it, s', **ro,
            floating_point_range=[FloatingPointRange(from_value=1e-3, to_value=1e9)]))
        self.clock = MessageClock(float(self.get_parameter('clock_jump_back_s').value),
                                  float(self.get_parameter('clock_jump_forward_s').value))
        # The layout of the robot (the same parameters as the feature extractor's): a model
        # trained for another one is refused. Its legs' <leg>/impedance give k and b.
        layout = declare_layout(self)
        path = str(self.get_parameter('model_path').value) or str(DEFAULT_MODEL)
        k = int(self.get_parameter('k').value)
        self.min_confidence = float(self.get_parameter('min_confidence').value)
        self.stale_after_s = float(self.get_parameter('stale_after_s').value)
        legs = list(layout.legs)
        if not 0.0 <= self.min_confidence <= 1.0:
            raise FrogTerrainError(f'min_confidence must be in [0, 1], got {self.min_confidence}')
        if not math.isfinite(self.stale_after_s) or self.stale_after_s < 0.0:
            raise FrogTerrainError(f'stale_after_s must be >= 0, got {self.stale_after_s}')
        try:
            loaded = load_model_file(path)
            check_layout(loaded, layout, what="the node's layout parameters")
        except FrogTerrainError as error:
            raise FrogTerrainError(f'substrate_classifier cannot start without a usable model: '
                                   f'{error}') from None
        self.model, self.model_id, self.layout = loaded.model, loaded.model_id, loaded.layout
        self.leg_frame = loaded.leg_frame
        self._frames = {leg: frame_permutation(self.model.names, self.leg_frame, leg)
                        for leg in self.leg_frame}
        self.k = k or self.model.config.k
        if k < 0 or self.k > self.model.n_samples:
            raise FrogTerrainError(f'k = {k} is invalid for a model of {self.model.n_samples} '
                                   'samples')
        self._impedance: dict[str, tuple[float, float]] = {}
        self._last: TerrainClassification | None = None
        self._last_evidence_ns: int | None = None
        self.classified = 0
        self.drops = DropCounter(self, health=self._health)
        self._pub = self.create_publisher(TerrainEstimate, 'terrain/estimate', qos.LATCHED)
        self._subs = [self.create_subscription(StepFeatures, 'step_features', self._on_features,
                                               qos.EVENTS)]
        for leg in legs:
            self._subs.append(self.create_subscription(
                ImpedanceEstimate, f'{leg}/impedance',
                lambda msg, leg=leg: self._on_impedance(leg, msg), qos.EVENTS))
        self._publish(unknown_classification(0, self.model.classes, self.model_id))
        if self.stale_after_s > 0.0:
            self._timer = self.create_timer(min(1.0, self.stale_after_s / 2.0), self._on_timer)
        self.get_logger().info(
            f'model {path} ({self.model_id[:12]}): {self.model.n_samples} samples, classes '
            f'{", ".join(self.model.classes)}, {len(self.model.names)} features, k = {self.k}')

    def _impedance_fields(self) -> tuple[float, float]:
        """Return the median stiffness and damping of the legs' latest FINAL estimates."""
        if not self._impedance:
            return math.nan, math.nan
        values = self._impedance.values()
        return (statistics.median(v[0] for v in values),
                statistics.median(v[1] for v in values))

    def _observe(self, stamp_ns: int, topic: str) -> bool:
        """Return whether a message stamped ``stamp_ns`` goes on (False: a far-ahead glitch).

        Forget the legs' impedance when ``stamp_ns`` shows a restarted source.
        """
        verdict = self.clock.observe(stamp_ns)
        if verdict == FUTURE_STAMP:
            self.drops.drop(FUTURE_STAMP)
            return False
        if verdict == RESTART:
            self._impedance.clear()
            self.drops.event('source_restart', restart_text(self.clock, topic))
        return True

    def _on_impedance(self, leg: str, msg: ImpedanceEstimate) -> None:
        """Keep the latest FINAL impedance of a leg."""
        try:
            stamp_ns = stamp_to_ns(msg.header.stamp)
        except StampError as error:
            self.drops.drop(error.reason)
            return
        if stamp_ns < 0:
            self.drops.drop('negative_stamp')
            return
        if not self._observe(stamp_ns, f'{leg}/impedance'):
            return
        if msg.status != ImpedanceEstimate.STATUS_FINAL:
            return
        if not (math.isfinite(msg.stiffness_n_per_m) and math.isfinite(msg.damping_n_s_per_m)):
            self.drops.drop('impedance_non_finite')
            return
        self._impedance[leg] = (float(msg.stiffness_n_per_m), float(msg.damping_n_s_per_m))

    def _on_features(self, msg: StepFeatures) -> None:
        """Classify one step and publish the estimate."""
        try:
            v = step_features_from_msg(msg)
        except StampError as error:
            self.drops.drop(error.reason)
            return
        self.classify(v)

    def classify(self, v: StepFeatureVector) -> None:
        """Classify one step and publish the estimate ('unknown' when it cannot be)."""
        if v.stamp_ns >= 0 and not self._observe(v.stamp_ns, 'step_features'):
            return
        stiffness, damping = self._impedance_fields()
        try:
            x = align_features(self.model.names, v.names, v.values)
        except FrogTerrainError:
            self.drops.drop('feature_names_mismatch')
            self._publish_unknown(v.stamp_ns, v.leg, v.step_index)
            return
        if self.leg_frame:
            if v.leg not in self.leg_frame:
                self.drops.drop('unknown_moving_leg')
                self._publish_unknown(v.stamp_ns, v.leg, v.step_index)
                return
            # The model classifies in the moving leg's frame (frog_terrain.classifier_frame).
            x = x[..., self._frames[v.leg]]
        try:
            pred = self.model.predict(x, self.k)
        except NonFiniteFeaturesError:
            self.drops.drop('non_finite_features')
            self._publish_unknown(v.stamp_ns, v.leg, v.step_index)
            return
        if pred.known is not None and not bool(pred.known[0]):
            # Farther from every training row than held-out windows ever were: no class
            # matches, so 'unknown' rather than a confident wrong label.
            self.drops.drop('no_class_matches')
            self._publish_unknown(v.stamp_ns, v.leg, v.step_index)
            return
        confidence = float(pred.confidence[0])
        status = (TerrainEstimate.STATUS_OK if confidence >= self.min_confidence
                  else TerrainEstimate.STATUS_LOW_CONFIDENCE)
        self.classified += 1
        self._publish(TerrainClassification(
            v.stamp_ns, pred.labels[0], status, confidence, pred.classes,
            tuple(pred.scores[0].tolist()), v.leg, v.step_index, stiffness, damping,
            self.model_id))
        # After the publish: the staleness clock needs no precision, the planner's hop does.
        self._last_evidence_ns = self.get_clock().now().nanoseconds

    def _publish_unknown(self, stamp_ns: int, leg: str, step_index: int) -> None:
        """Publish 'unknown' for input that could not be classified."""
        c = unknown_classification(stamp_ns, self.model.classes, self.model_id, leg, step_index)
        stiffness, damping = self._impedance_fields()
        self._publish(TerrainClassification(
            c.stamp_ns, c.label, c.status, c.confidence, c.class_names, c.class_scores, leg,
            step_index, stiffness, damping, self.model_id))

    def _publish(self, c: TerrainClassification) -> None:
        """Publish an estimate and remember it."""
        self._last = c
        self._pub.publish(terrain_to_msg(c))

    def _on_timer(self) -> None:
        """Mark the estimate STALE once no step arrived for stale_after_s of node time."""
        last = self._last
        if last is None or self._last_evidence_ns is None:
            return
        if last.status in (TerrainEstimate.STATUS_STALE, TerrainEstimate.STATUS_UNKNOWN):
            return
        age_s = (self.get_clock().now().nanoseconds - self._last_evidence_ns) * 1e-9
        if age_s > self.stale_after_s:
            self._publish(TerrainClassification(
                last.stamp_ns, last.label, TerrainEstimate.STATUS_STALE, last.confidence,
                last.class_names, last.class_scores, last.leg, last.step_index,
                last.stiffness_n_per_m, last.damping_n_s_per_m, last.model_id))

    def _health(self) -> dict[str, object]:
        """Return the values reported on /diagnostics."""
        last = self._last
        return {'model_id': self.model_id[:16], 'classified_steps': self.classified,
                'label': last.label if last else '', 'status': last.status if last else -1}


def main(args=None):
    """Run the substrate_classifier node."""
    return run_node(SubstrateClassifierNode, args)


__all__ = ['DEFAULT_MODEL', 'SubstrateClassifierNode', 'main']
