"""impedance_estimator: per-contact RLS identification of the ground-robot impedance."""

import math
import struct
import sys

from geometry_msgs.msg import PointStamped, WrenchStamped
from legged_terrain_msgs.msg import ImpedanceEstimate
from rclpy.node import Node
from sensor_msgs.msg import JointState

from hade_impedance import contact_model
from hade_impedance.displacement import HADE_GAINS, DisplacementModel, PlanarLegModel
from hade_impedance.errors import ConfigError
from hade_impedance.identification import Estimate, IdentificationConfig, LegIdentifier
from hade_impedance.join import StampJoin
from hade_impedance.nodes._params import (
    declare,
    declare_clock_jump,
    declare_contact,
    declare_legs,
)
from hade_impedance.nodes.impedance_msgs import estimate_to_msg
from legged_terrain.ros import qos
from legged_terrain.ros.cdr import JointStateReader
from legged_terrain.ros.diagnostics import DropCounter
from legged_terrain.ros.node_main import run_node
from legged_terrain.ros.sensors import (
    SampleError,
    declare_force_readings,
    foot_force_from_raw,
    select_joints,
)
from legged_terrain.ros.stamps import FUTURE_STAMP, RESTART, order_problem, restart_text
from legged_terrain.ros.subscriptions import create_sensor_subscription
from legged_terrain.ros.time import NS_PER_S, StampError, stamp_to_ns


class ImpedanceEstimatorNode(Node):
    """Identify k and b of each contact of each leg (HADE paper, Sec. 3-4).

    Subscribes ``joint_states`` (sensor_msgs/JointState) and ``<leg>/foot_wrench``
    (geometry_msgs/WrenchStamped; normal force ``force_sign * force_scale * force.<force_axis>``,
    N), both with qos.SENSOR. Publishes ``<leg>/impedance``
    (legged_terrain_msgs/ImpedanceEstimate, qos.EVENTS): IDENTIFYING at the identification rate
    during contact, one FINAL, UNRELIABLE (a judgement check failed: the reason says which) or
    REJECTED at lift-off, TRUNCATED for a contact cut by a restarted source or by the end of
    the data (:meth:`finish_data`); and ``/diagnostics``.

    The foot force and the displacement d (from the leg's displacement model over
    joint_states positions) are joined by exact header stamp (ns) and processed in stamp order,
    and the contact detector core runs here on the same samples (sample-exact gating: the
    estimator does not depend on when ``<leg>/contact`` messages arrive).

    Parameters (read-only): ``legs``; ``force_axis``, ``force_sign``, ``force_scale`` (as the
    contact detector's: one for all legs or one per leg); ``identification_rate_hz`` (> 0, 200),
    ``forgetting_factor`` ((0, 1], 0.996), ``model_form`` ('displacement', 'force',
    'velocity'), ``algorithm`` ('ud', 'covariance'), ``resample`` ('mean', 'decimate'),
    ``warm_start``, ``offset_regressor`` (false: the paper's forms), ``initial_variance``,
    ``convergence_band``, ``convergence_hold_s``,
    ``min_samples``, ``min_contact_s``, ``join_window_s``, ``publish_provisional``; per leg
    ``<leg>.displacement_joints`` and ``<leg>.displacement_gains`` (default
    ``<leg>_rail, <leg>_hip, <leg>_knee`` with gains -1, 0.5, 0.5), or instead of the gains
    ``<leg>.displacement_link_lengths_m`` (m, hip first; planar kinematics of 2 or 3 joints,
    ``hade_impedance.displacement.PlanarLegModel``; default [0.0] = the linear map) with
    ``<leg>.displacement_joint_signs`` (+1 or -1 per joint; default [0.0] = all +1); or
    ``penetration_source`` 'topic' (default 'joints'): no joint_states, but ``<leg>/foot_position``
    (geometry_msgs/PointStamped, m, qos.SENSOR), d = -force_sign * position.<force_axis>; the
    contact parameters; and
    ``clock_jump_back_s`` (s, default 1): input stamps this far behind the newest one are a
    restarted source (a bag replayed again): a contact being identified is ended TRUNCATED
    (its estimate so far, reason 'the source restarted during the contact'), every leg starts
    afresh, and /diagnostics says so.

    ``clock_jump_forward_s`` (s, 60): a stamp this far ahead of the newest one is a glitch,
    dropped as ``future_stamp``, unless a later one within ``clock_jump_back_s`` confirms it
    (then a restart; ``legged_terrain.ros.stamps.MessageClock``).
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('impedance_estimator', **kwargs)
        self._sensor_qos = qos.sensor_subscription(self)
        self.legs = declare_legs(self)
        self.force_readings = declare_force_readings(self, self.legs)
        contact = declare_contact(self)
        rate = declare(self, 'identification_rate_hz', 200.0,
                       'identification rate, Hz (the paper: 200)', (1e-3, 1e6))
        lam = declare(self, 'forgetting_factor', 0.996, 'RLS forgetting factor lambda, (0, 1]',
                      (0.0, 1.0))
        form = declare(self, 'model_form', contact_model.DEFAULT_FORM,
                       "regression form: 'displacement' (eqs. 5-7), 'force' (eq. 9), "
                       "'velocity' (eq. 11)", choices=contact_model.FORMS)
        algorithm = declare(self, 'algorithm', 'ud', "RLS form: 'ud' (Bierman) or 'covariance'",
                            choices=('ud', 'covariance'))
        resample = declare(self, 'resample', 'mean', "'mean' (bin average) or 'decimate'",
                           choices=('mean', 'decimate'))
        warm = declare(self, 'warm_start', False, "start each contact from the previous "
                       "contact's estimate instead of a reset")
        offset = declare(self, 'offset_regressor', False, 'add a constant regressor (an '
                         "offset) to the form; false: the paper's two-parameter forms")
        p0 = declare(self, 'initial_variance', 1e6, 'diagonal of the initial RLS covariance',
                     (1e-12, 1e15))
        band = declare(self, 'convergence_band', 0.05, 'relative half-width of the '
                       'convergence band around the stiffness', (1e-6, 0.999))
        hold = declare(self, 'convergence_hold_s', 0.05, 'time in band for provisional '
                       'convergence, s', (0.0, 10.0))
        min_samples = declare(self, 'min_samples', 5, 'fewest identification samples for a '
                              'FINAL estimate', (2, 1_000_000))
        min_contact = declare(self, 'min_contact_s', 0.02, 'shortest contact for a FINAL '
                              'estimate, s', (0.0, 100.0))
        window = declare(self, 'join_window_s', 0.1, 'how long a sample waits for its other '
                         'topic (message time), s', (1e-4, 10.0))
        self.publish_provisional = declare(self, 'publish_provisional', True,
                                           'publish IDENTIFYING estimates during contact')
        if not 0.0 < lam <= 1.0:
            raise ConfigError(f'forgetting_factor must be in (0, 1], got {lam}')
        config = IdentificationConfig(
            rate_hz=rate, forgetting_factor=lam, model_form=form, algorithm=algorithm,
            resample=resample, warm_start=warm, offset_regressor=offset, initial_variance=p0,
            convergence_band=band, convergence_hold_s=hold, min_samples=min_samples,
            min_contact_s=min_contact, emit_provisional=self.publish_provisional, contact=contact)
        self.penetration_source = declare(
            self, 'penetration_source', 'joints', "where the penetration comes from: 'joints' "
            "(a displacement model of joint_states) or 'topic' (<leg>/foot_position, "
            'geometry_msgs/PointStamped: d = -force_sign * position.<force_axis>, m)',
            choices=('joints', 'topic'))
        if self.penetration_source not in ('joints', 'topic'):
            raise ConfigError(f"penetration_source must be 'joints' or 'topic', got "
                              f'{self.penetration_source!r}')
        self.models: dict[str, DisplacementModel | PlanarLegModel] = {}
        for leg in (self.legs if self.penetration_source == 'joints' else ()):
            default = DisplacementModel.for_leg(leg)
            joints = declare(self, f'{leg}.displacement_joints', list(default.joints),
                             f'joints whose positions give the displacement of leg {leg}')
            gains = declare(self, f'{leg}.displacement_gains', list(HADE_GAINS),
                            f'm of displacement per unit of each joint of leg {leg}')
            links = declare(self, f'{leg}.displacement_link_lengths_m', [0.0],
                            f'link lengths of leg {leg}, m, hip first: planar kinematics of its '
                            f'2 or 3 displacement_joints instead of the gains ([0.0] = none)')
            signs = declare(self, f'{leg}.displacement_joint_signs', [0.0],
                            f'with link lengths: +1 or -1 per joint of leg {leg}, the direction '
                            'of its angle in the chain ([0.0] = all +1)')
            planar = list(links) != [0.0]
            used = ', '.join(f'{leg}.displacement_{name}' for name in (
                ('joints', 'link_lengths_m', 'joint_signs') if planar else ('joints', 'gains')))
            try:
                if planar:
                    self.models[leg] = PlanarLegModel(
                        joints=tuple(joints), link_lengths_m=tuple(float(x) for x in links),
                        joint_signs=() if list(signs) == [0.0]
                        else tuple(float(x) for x in signs))
                else:
                    self.models[leg] = DisplacementModel(joints=tuple(joints),
                                                         gains=tuple(float(g) for g in gains))
            except ValueError as error:   # the model's own check, in the parameters' names
                raise ConfigError(f'parameters {used}: {error}') from None
        self._config = config
        self._window_ns = int(window * NS_PER_S)
        self.clock = declare_clock_jump(self)
        self._reset()
        self.samples = {leg: 0 for leg in self.legs}
        self.drops = DropCounter(self, health=self._health)
        self._pubs = {leg: self.create_publisher(ImpedanceEstimate, f'{leg}/impedance',
                                                 qos.EVENTS) for leg in self.legs}
        # Both 2 kHz streams are taken raw (CDR bytes) and read with the CDR readers of
        # legged_terrain.ros.cdr: a message object per sample would cost more than the core.
        self._joint_states = JointStateReader()
        # Each callback also takes the samples queued behind its own (legged_terrain.ros.
        # subscriptions): one executor round per burst, not per sample, so that a busy machine
        # does not make the node fall behind and its queue overflow.
        wrenches = [create_sensor_subscription(
            self, WrenchStamped, f'{leg}/foot_wrench',
            lambda data, leg=leg: self._on_wrench(leg, data), self._sensor_qos)
            for leg in self.legs]
        # What each raw subscription does once its bytes are read (the offline processor
        # reads them once for every node): topic -> handler of the decoded values.
        self.sample_handlers = {
            sub.topic_name: lambda ns, fx, fy, fz, leg=leg, r=self.force_readings[leg]:
            self.handle_wrench(leg, ns, r.normal_n(fx, fy, fz))
            for sub, leg in zip(wrenches, self.legs, strict=True)}
        if self.penetration_source == 'joints':
            joints = create_sensor_subscription(self, JointState, 'joint_states',
                                                self._on_joints, self._sensor_qos)
            self.sample_handlers[joints.topic_name] = self.handle_joints
            self._subs = [joints, *wrenches]
        else:  # the foot positions (messages: no fast path, one per leg and sample)
            self._subs = [*wrenches, *(self.create_subscription(
                PointStamped, f'{leg}/foot_position',
                lambda msg, leg=leg: self.handle_position(leg, msg), self._sensor_qos)
                for leg in self.legs)]
        self.get_logger().info(
            f'identifying legs {self.legs} at {rate} Hz, lambda {lam}, form {form}')

    def _reset(self) -> None:
        self.identifiers = {leg: LegIdentifier(self._config, leg=leg) for leg in self.legs}
        self.joins = {leg: StampJoin(self._window_ns) for leg in self.legs}
        self._last_js_ns = -1

    def _check_restart(self, ns: int, topic: str) -> bool:
        """Return whether a sample stamped ``ns`` goes on (False: a far-ahead glitch, dropped).

        Start afresh when ``ns`` shows a restarted source; end open contacts TRUNCATED.
        """
        verdict = self.clock.observe(ns)
        if verdict == FUTURE_STAMP:
            self.drops.drop(FUTURE_STAMP)
            return False
        if verdict != RESTART:
            return True
        for leg, ident in self.identifiers.items():
            if ident.finish('the source restarted during the contact') is not None:
                self._publish_results(leg, ident)
        self._reset()
        self.drops.event('source_restart', restart_text(self.clock, topic))
        return True

    # -- callbacks ---------------------------------------------------------------------------
    def _on_joints(self, data: bytes) -> None:
        try:
            ns, names, position, _ = self._joint_states.read(data)
        except StampError as error:
            self.drops.drop(error.reason)
            return
        except (ValueError, struct.error, UnicodeDecodeError):
            self.drops.drop('malformed_message')
            return
        self.handle_joints(ns, names, position)

    def handle_joints(self, ns: int, names: list[str], position: tuple[float, ...],
                      effort: object = None) -> None:
        """Add the displacement of every leg from joint positions (rad) stamped ``ns``."""
        if not self._check_restart(ns, 'joint_states'):
            return
        problem = order_problem(ns, self._last_js_ns) or (
            'bad_array_length' if len(position) != len(names) else '')
        if problem:
            self.drops.drop(problem)
            return
        self._last_js_ns = ns
        for leg, model in self.models.items():
            try:
                d = model.evaluate(select_joints(names, position, model.joints))
            except SampleError as error:
                self.drops.drop(error.reason)
                continue
            self._add(leg, 'disp', ns, d)

    def handle_position(self, leg: str, msg: PointStamped) -> None:
        """Add the penetration d (m) of ``leg`` from its foot position (m, header stamp).

        d = -force_sign * position.<force_axis>: the ground pushes the foot along +force_sign *
        axis, so the foot sinks along the opposite direction; the core takes d - d(touchdown).
        """
        try:
            ns = stamp_to_ns(msg.header.stamp, 'header.stamp')
        except StampError as error:
            self.drops.drop(error.reason)
            return
        if not self._check_restart(ns, f'{leg}/foot_position'):
            return
        reading = self.force_readings[leg]
        p = msg.point
        d = -reading.sign * (float(p.x), float(p.y), float(p.z))[reading.index]
        if not math.isfinite(d):
            self.drops.drop('non_finite')
            return
        self._add(leg, 'disp', ns, d)

    def _on_wrench(self, leg: str, data: bytes) -> None:
        try:
            ns, force = foot_force_from_raw(data, self.force_readings[leg])
        except SampleError as error:
            self.drops.drop(error.reason)
            return
        self.handle_wrench(leg, ns, force)

    def handle_wrench(self, leg: str, ns: int, force: float) -> None:
        """Add a foot force of ``leg`` (N, finite) stamped ``ns``."""
        if not self._check_restart(ns, f'{leg}/foot_wrench'):
            return
        self._add(leg, 'force', ns, force)

    def _add(self, leg: str, kind: str, ns: int, value: float) -> None:
        join = self.joins[leg]
        reason = join.add(kind, ns, value)
        if reason is not None:
            self.drops.drop(reason)
            return
        for name, count in join.expire().items():
            self.drops.drop(name, count)
        released = join.release()
        if released:
            self.identify(leg, released)

    def identify(self, leg: str, samples: list[tuple[int, float, float]]) -> None:
        """Identify joined samples of ``leg`` (stamp ns, force N, d m), in stamp order.

        What the join releases (the offline processor's batch releases the same samples);
        the estimates they finish are published.
        """
        ident = self.identifiers[leg]
        pub = self._pubs[leg]
        for sample_ns, force, d in samples:
            ev = ident.push(sample_ns / NS_PER_S, force, d)
            self.samples[leg] += 1
            if ev < 0:
                self.drops.drop('non_finite' if ev == -1 else 'stamp_backwards')
            if ident.provisional:
                if self.publish_provisional:
                    for est in ident.provisional:
                        pub.publish(estimate_to_msg(est))
                ident.provisional.clear()
            if ident.results:
                self._publish_results(leg, ident)

    def _publish_results(self, leg: str, ident: LegIdentifier) -> None:
        for est in ident.results:
            self._pubs[leg].publish(estimate_to_msg(est))
            self._log_result(leg, est)
        ident.results.clear()

    def _log_result(self, leg: str, est: Estimate) -> None:
        self.get_logger().info(
            f'{leg} step {est.step}: {est.as_record()["status"]} k = '
            f'{est.stiffness:.1f} N/m, b = {est.damping:.2f} N s/m'
            + (f' ({est.reason})' if est.reason else ''))

    def finish_data(self, reason: str = 'data ended before lift-off') -> list[str]:
        """End of the data (a bag's end, a source gone for good): publish the open contacts.

        Parts still waiting for their other topic are dropped and counted; the complete samples
        are identified; each contact under way is ended TRUNCATED with ``reason`` (or REJECTED,
        UNRELIABLE: see LegIdentifier.finish) and published. Return one note per such contact.
        """
        notes = []
        for leg, ident in self.identifiers.items():
            join = self.joins[leg]
            for name, parts in (('unmatched_foot_wrench', join.force),
                                ('unmatched_joint_states', join.disp)):
                if parts:
                    self.drops.drop(name, len(parts))
                    parts.clear()
            for sample_ns, force, d in join.release():
                if ident.push(sample_ns / NS_PER_S, force, d) < 0:
                    self.drops.drop('non_finite')
                self.samples[leg] += 1
            if ident.provisional:
                if self.publish_provisional:
                    for est in ident.provisional:
                        self._pubs[leg].publish(estimate_to_msg(est))
                ident.provisional.clear()
            est = ident.finish(reason)
            if est is not None:
                notes.append(f'{leg}: the contact of step {est.step} was under way: '
                             f'{est.as_record()["status"]} ({est.reason})')
            self._publish_results(leg, ident)
        return notes

    def open_work(self) -> list[str]:
        """Describe the contacts under way (for the end of a bag: never identified)."""
        return [f'{leg}: the contact of step {ident.detector.step_index} was under way: not '
                'identified' for leg, ident in self.identifiers.items() if ident.in_contact]

    def _health(self) -> dict[str, object]:
        out: dict[str, object] = {}
        for leg, ident in self.identifiers.items():
            det = ident.detector
            out[f'{leg}.state'] = det.state
            out[f'{leg}.steps'] = det.step_index
            out[f'{leg}.samples'] = self.samples[leg]
            out[f'{leg}.rls_updates'] = ident.rls_counts.get('updated', 0)
            for key in ('unexcited', 'non_finite', 'pd_reset'):
                out[f'{leg}.rls_{key}'] = ident.rls_counts.get(key, 0)
            out[f'{leg}.waiting_join'] = len(self.joins[leg].force) + len(self.joins[leg].disp)
        return out


def main(args=None):
    """Run the impedance_estimator node."""
    return run_node(ImpedanceEstimatorNode, args)


__all__ = ['ImpedanceEstimatorNode', 'main']

if __name__ == '__main__':
    sys.exit(main())
