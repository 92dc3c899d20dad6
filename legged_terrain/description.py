"""Robot descriptions: one YAML file per robot tells the graph its legs, sensors and joints.

A description (``robots/<name>.yaml`` for the shipped ones, installed into
``share/legged_terrain/robots``; any path for a user's own) names the robot, its legs (1 to 6,
any names), per leg the foot force source, the joints and how the foot penetration is obtained,
the rates, the contact detector's defaults, the classifier model and the gait profile. Every
field is documented in ``docs/robot_description.md``.

:func:`load_description` validates strictly: a missing, unknown, mistyped or contradictory field
raises :class:`DescriptionError` with one line naming the file and the field::

    robot description robots/x.yaml: legs.FR.force.axis: expected one of x, y, z, got 'q'

:func:`node_parameters` maps a description onto the parameters of the graph's nodes; they are
the lowest layer of the parameters a node gets (description < ``--params-file`` < ``-p``).
"""

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
import math
import os
from pathlib import Path
import re
from typing import Any

import yaml

from hade_impedance.contact import ContactConfig
from hade_impedance.displacement import PlanarLegModel
from hade_impedance.errors import ConfigError

PACKAGE = 'legged_terrain'
SOURCE_TREE = Path(__file__).resolve().parents[1]
MAX_LEGS = 6
WRENCH = 'geometry_msgs/msg/WrenchStamped'
# Scalar types without a header: refused (no message time); a driver that publishes one number
# per foot publishes it as one force component of a WrenchStamped.
SCALARS = ('std_msgs/msg/Float64', 'std_msgs/msg/Float32')
FORCE_TYPES = (WRENCH,)
AXES = ('x', 'y', 'z')
PENETRATION_METHODS = ('linear', 'planar', 'topic', 'none')
GAIT_PROFILES = ('frog_i', 'none')
WINDOW_MODES = ('fixed', 'stance', 'gait')
# Contact parameters that the legs' force fields set (in_air_known, in_air_reading).
CONTACT_FROM_LEGS = ('offset_known', 'initial_offset_n')
_NAME = re.compile(r'[A-Za-z][A-Za-z0-9_]*\Z')
_FOOT_TOPIC = re.compile(r'/?([^/]+)/foot_wrench\Z')


class DescriptionError(ValueError):
    """A robot description that cannot be used: the message names the file and the field."""


@dataclass(frozen=True)
class FsrCalibration:
    """A force-sensing resistor read as a voltage (FROG-I): V = supply * F / (F + half_force).

    Attributes:
        supply_v: divider supply, V.
        half_force_n: force at half the supply, N.
        threshold_v: k_f of eq. (16) of the FROG-I paper, V.
    """

    supply_v: float
    half_force_n: float
    threshold_v: float


@dataclass(frozen=True)
class ForceSource:
    """Where one foot's normal force comes from, and in which unit.

    Attributes:
        topic: absolute topic name.
        msg_type: ``geometry_msgs/msg/WrenchStamped`` (a scalar driver fills one component).
        axis: the wrench's force axis ('x', 'y', 'z') that the nodes read.
        sign: +1 or -1, so that a foot pressing on the ground reads positive.
        scale_n_per_unit: N per unit of the published value (normal force =
            sign * scale_n_per_unit * force.<axis>, ``legged_terrain.ros.sensors.ForceReading``).
        in_air_known: whether the in-air reading is known (else the detector learns it).
        in_air_reading: the in-air reading in the published unit (when known), else 0.
        fsr: the FSR voltage calibration of the features, or None (features in newtons).
    """

    topic: str
    msg_type: str
    axis: str
    sign: int
    scale_n_per_unit: float
    in_air_known: bool
    in_air_reading: float = 0.0
    fsr: FsrCalibration | None = None


@dataclass(frozen=True)
class Penetration:
    """How the foot penetration (displacement) of a leg is obtained.

    Attributes:
        method: 'linear' (gains), 'planar' (link lengths), 'topic' or 'none'.
        joints: the joints it reads (linear, planar), as in JointState.name.
        gains_m_per_unit: m per unit of each joint (linear).
        link_lengths_m: m, hip first (planar).
        joint_signs: +1 or -1 per joint, the direction of its angle in the chain (planar;
            empty = all +1).
        topic: the foot-position topic (topic).
    """

    method: str
    joints: tuple[str, ...] = ()
    gains_m_per_unit: tuple[float, ...] = ()
    link_lengths_m: tuple[float, ...] = ()
    joint_signs: tuple[float, ...] = ()
    topic: str = ''


@dataclass(frozen=True)
class Leg:
    """One leg: its name, foot force source, joints and penetration."""

    name: str
    force: ForceSource
    joints: tuple[str, ...]
    penetration: Penetration


@dataclass(frozen=True)
class GaitSpec:
    """What the gait adapter drives.

    Attributes:
        profile: 'frog_i' (the touchdown angles and foot lift of FROG-I, Sec. 4.3) or 'none'.
        target_total_stiffness_n_per_m: total leg-ground stiffness kept, N/m (HADE eq. 19).
        identified_leg_stiffness_n_per_m: leg stiffness while the impedance is identified, N/m,
            or None (the adapter's default).
        leg_stiffness_range_n_per_m: (min, max) of the set-point, N/m, or None.
    """

    profile: str
    target_total_stiffness_n_per_m: float
    identified_leg_stiffness_n_per_m: float | None = None
    leg_stiffness_range_n_per_m: tuple[float, float] | None = None


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot description (see the module docstring and docs/robot_description.md).

    Attributes:
        name: the robot's name; its nodes are ``<name>_<node>``.
        path: the file it was read from.
        simulator: the executable of its simulator, or '' (none).
        joint_states: topic of the measured joints.
        joint_commands: topic of the commanded joints, or '' (none).
        efforts_are_currents: whether ``joint_states`` efforts are motor currents (the current
            features of eq. (18) of the FROG-I paper).
        force_hz, joint_states_hz: nominal rates, Hz.
        legs: the legs, in the order of the per-leg arrays.
        contact: the contact detector's defaults (ContactConfig field -> value).
        classifier_model: '' (no classifier), 'default' (the shipped model) or a model path.
        step_window: where a step's feature window ends: 'fixed' (a fixed time after
            touchdown, FROG-I's 2.2 s), 'stance' (after lift-off) or 'gait' (a share of the
            step period).
        gait: the gait adapter's settings.
        publish_provisional: whether the impedance estimator publishes IDENTIFYING estimates
            during each contact (false where nothing reads them: only FINAL ones are used).
        offset_regressor: whether the impedance estimator's form takes a constant regressor
            besides k and b (the touchdown's displacement reference then need not be exact).
    """

    name: str
    path: Path
    simulator: str
    joint_states: str
    joint_commands: str
    efforts_are_currents: bool
    force_hz: float
    joint_states_hz: float
    legs: tuple[Leg, ...]
    contact: Mapping[str, Any] = field(default_factory=dict)
    classifier_model: str = ''
    step_window: str = 'fixed'
    gait: GaitSpec = GaitSpec('none', 1500.0)
    publish_provisional: bool = True
    offset_regressor: bool = False

    @property
    def leg_names(self) -> tuple[str, ...]:
        """Return the legs' names."""
        return tuple(leg.name for leg in self.legs)

    @property
    def has_impedance(self) -> bool:
        """Return whether the impedance estimator runs (penetration from joints or a topic)."""
        return all(leg.penetration.method in ('linear', 'planar', 'topic') for leg in self.legs)

    @property
    def has_classifier(self) -> bool:
        """Return whether a substrate classifier (and its feature extractor) runs."""
        return bool(self.classifier_model)

    def feature_joints(self) -> tuple[str, ...]:
        """Return the joint names the feature extractor takes (``<leg>_<joint>`` -> joint)."""
        suffixes: tuple[str, ...] | None = None
        for leg in self.legs:
            own = []
            for joint in leg.joints:
                if not joint.startswith(f'{leg.name}_'):
                    raise self.error(f'legs.{leg.name}.joints', f'the feature extractor needs '
                                     f'joint names <leg>_<joint>, got {joint!r}')
                own.append(joint[len(leg.name) + 1:])
            if suffixes is not None and tuple(own) != suffixes:
                raise self.error(f'legs.{leg.name}.joints', 'the feature extractor needs the '
                                 f'same joints on every leg: {list(suffixes)} on '
                                 f'{self.legs[0].name}, {own} here')
            suffixes = tuple(own)
        return suffixes or ()

    def error(self, where: str, what: str) -> DescriptionError:
        """Return the one-line error about field ``where``."""
        return DescriptionError(f'robot description {self.path}: {where}: {what}')


def robots_dir() -> Path:
    """Return the folder of the shipped descriptions: the installed one, else the source's."""
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
        try:
            installed = Path(get_package_share_directory(PACKAGE)) / 'robots'
            if installed.is_dir():
                return installed
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return SOURCE_TREE / 'robots'


def shipped_names() -> list[str]:
    """Return the names of the shipped descriptions (file stems), sorted."""
    return sorted(p.stem for p in robots_dir().glob('*.yaml'))


def is_path(robot: str) -> bool:
    """Return whether ``robot`` names a file (a path or a .yaml name) rather than a robot."""
    return robot.endswith(('.yaml', '.yml')) or os.sep in robot or '/' in robot


def find_description(robot: str | os.PathLike[str]) -> Path:
    """Return the file of ``robot``: a shipped name (``frog``) or a path to a YAML file.

    Raises:
        DescriptionError: no such file, or no shipped robot of that name.
    """
    text = os.fspath(robot)
    if is_path(text):
        path = Path(text)
        if not path.is_file():
            raise DescriptionError(f'robot description {path}: no such file')
        return path
    path = robots_dir() / f'{text}.yaml'
    if not path.is_file():
        raise DescriptionError(f'unknown robot {text!r}: expected one of '
                               f'{shipped_names()} or a path to a description .yaml')
    return path


class _Loader(getattr(yaml, 'CSafeLoader', yaml.SafeLoader)):  # type: ignore[misc]
    """Read YAML 1.1 (PyYAML's safe loader) with YAML 1.2's exponent floats.

    '1e-3' and '5E2' are numbers, as in YAML 1.2 and ROS parameters files, not the strings
    that YAML 1.1 makes of an exponent without a dot. PyYAML's C parser when it has one (the
    shipped descriptions, read at every start of a node or a command, in 5 ms rather than 37).
    """


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float', re.compile(r'^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$'),
    list('-+0123456789'))


def read_yaml(text: str) -> Any:
    """Return the YAML document ``text`` as ROS reads it: YAML 1.1 with 1.2's exponent floats.

    rcl reads ``1.0e6`` in a parameters file as a double, PyYAML's safe loader as a string.

    Raises:
        yaml.YAMLError: ``text`` is not YAML.
    """
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a safe loader


def load_description(robot: str | os.PathLike[str]) -> RobotDescription:
    """Read and validate the description of ``robot`` (a shipped name or a path).

    Raises:
        DescriptionError: one line naming the file and the first bad field.
    """
    path = find_description(robot)
    try:
        data = read_yaml(path.read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError) as error:
        raise DescriptionError(f'robot description {path}: cannot read: {error}') from None
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' (line {mark.line + 1})' if mark is not None else ''
        raise DescriptionError(f'robot description {path}: not YAML{where}') from None
    return _Reader(path).description(data)


class _Reader:
    """Validate the parsed YAML of one file, naming each field in its errors."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, what: str) -> DescriptionError:
        return DescriptionError(f'robot description {self.path}: {where}: {what}')

    def mapping(self, value: Any, where: str, allowed: tuple[str, ...],
                required: tuple[str, ...] = ()) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where or '(top level)', f'expected a mapping, got {value!r}')
        for key in value:
            if key not in allowed:
                raise self.fail(_join(where, str(key)), 'unknown field; expected one of '
                                + ', '.join(allowed))
        for key in required:
            if key not in value or value[key] is None:
                raise self.fail(_join(where, key), 'missing')
        return value

    def number(self, value: Any, where: str, positive: bool = True) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f'expected a number, got {value!r}')
        if not math.isfinite(value) or (positive and value <= 0):
            raise self.fail(where, f'expected a finite number{" > 0" if positive else ""}, '
                            f'got {value!r}')
        return float(value)

    def flag(self, value: Any, where: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(where, f'expected true or false, got {value!r}')
        return value

    def choice(self, value: Any, where: str, choices: tuple[str, ...]) -> str:
        if value not in choices:
            raise self.fail(where, f'expected one of {", ".join(choices)}, got {value!r}')
        return str(value)

    def topic(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or not re.fullmatch(r'/[A-Za-z0-9_/]*[A-Za-z0-9_]', value) \
                or '//' in value:
            raise self.fail(where, f'expected an absolute topic name, got {value!r}')
        return value

    def names(self, value: Any, where: str) -> tuple[str, ...]:
        if not isinstance(value, list) or not value or not all(
                isinstance(v, str) and v for v in value):
            raise self.fail(where, f'expected a non-empty list of names, got {value!r}')
        if len(set(value)) != len(value):
            raise self.fail(where, f'duplicate names in {value}')
        return tuple(value)

    def numbers(self, value: Any, where: str, positive: bool) -> tuple[float, ...]:
        if not isinstance(value, list) or not value:
            raise self.fail(where, f'expected a non-empty list of numbers, got {value!r}')
        return tuple(self.number(v, f'{where}[{i}]', positive) for i, v in enumerate(value))

    # -- sections --------------------------------------------------------------------------
    def description(self, data: Any) -> RobotDescription:
        top = self.mapping(data, '', ('name', 'simulator', 'joint_states', 'joint_commands',
                                      'joint_efforts', 'rates', 'legs', 'contact', 'classifier',
                                      'gait', 'impedance'),
                           ('name', 'joint_states', 'joint_commands', 'rates', 'legs', 'gait'))
        name = top['name']
        if not isinstance(name, str) or not _NAME.match(name):
            raise self.fail('name', f'expected a name of letters, digits and _, starting with '
                            f'a letter, got {name!r}')
        simulator = top.get('simulator') or ''
        if not isinstance(simulator, str):
            raise self.fail('simulator', f'expected an executable name, got {simulator!r}')
        joint_states = self.topic(top['joint_states'], 'joint_states')
        commands = top['joint_commands']
        joint_commands = '' if commands == 'none' else self.topic(commands, 'joint_commands')
        efforts = self.choice(top.get('joint_efforts', 'none'), 'joint_efforts',
                              ('motor_currents', 'none'))
        rates = self.mapping(top['rates'], 'rates', ('force_hz', 'joint_states_hz'),
                             ('force_hz', 'joint_states_hz'))
        legs_data = top['legs']
        if not isinstance(legs_data, dict) or not 1 <= len(legs_data) <= MAX_LEGS:
            count = len(legs_data) if isinstance(legs_data, dict) else legs_data
            raise self.fail('legs', f'expected a mapping of 1 to {MAX_LEGS} legs, got {count!r}')
        legs = tuple(self.leg(str(key), value, tuple(map(str, legs_data)))
                     for key, value in legs_data.items())
        self.check_across_legs(legs, joint_states, joint_commands)
        contact = self.contact(top.get('contact') or {}, legs)
        classifier, window = self.classifier(top.get('classifier') or {'model': 'none'})
        gait = self.gait(top['gait'])
        impedance = self.mapping(top.get('impedance') or {}, 'impedance',
                                 ('publish_provisional', 'offset_regressor'))
        if impedance and legs[0].penetration.method == 'none':
            raise self.fail('impedance', 'contradicts legs.<leg>.penetration.method none (no '
                            'impedance estimator runs)')
        provisional = self.flag(impedance.get('publish_provisional', True),
                                'impedance.publish_provisional')
        offset = self.flag(impedance.get('offset_regressor', False),
                           'impedance.offset_regressor')
        description = RobotDescription(
            name=name, path=self.path, simulator=simulator, joint_states=joint_states,
            joint_commands=joint_commands, efforts_are_currents=efforts == 'motor_currents',
            force_hz=self.number(rates['force_hz'], 'rates.force_hz'),
            joint_states_hz=self.number(rates['joint_states_hz'], 'rates.joint_states_hz'),
            legs=legs, contact=contact, classifier_model=classifier, step_window=window,
            gait=gait, publish_provisional=provisional, offset_regressor=offset)
        return description

    def leg(self, name: str, data: Any, all_legs: tuple[str, ...]) -> Leg:
        where = f'legs.{name}'
        if not _NAME.match(name):
            raise self.fail(where, 'a leg name is letters, digits and _, starting with a letter')
        leg = self.mapping(data, where, ('force', 'joints', 'penetration'),
                           ('force', 'joints', 'penetration'))
        joints = self.names(leg['joints'], f'{where}.joints')
        return Leg(name, self.force(leg['force'], f'{where}.force', name, all_legs), joints,
                   self.penetration(leg['penetration'], f'{where}.penetration', joints))

    def force(self, data: Any, where: str, leg: str, all_legs: tuple[str, ...]) -> ForceSource:
        force = self.mapping(data, where, ('topic', 'type', 'axis', 'sign', 'scale_n_per_unit',
                                           'in_air_known', 'in_air_reading', 'fsr'),
                             ('topic', 'type', 'scale_n_per_unit', 'in_air_known'))
        topic = self.topic(force['topic'], f'{where}.topic')
        named = _FOOT_TOPIC.search(topic)
        if named and named.group(1) != leg:
            other = named.group(1)
            if other in all_legs:
                raise self.fail(f'{where}.topic', f'{topic} is the topic of leg {other}, not of '
                                f'leg {leg}')
            raise self.fail(f'{where}.topic', f'{topic} names leg {other!r}, which is not '
                            f'among the legs ({", ".join(all_legs)})')
        if force['type'] in SCALARS:
            raise self.fail(f'{where}.type', f"{force['type']} has no header, so no message "
                            f'time to run on: publish the number as one force component of a '
                            f'{WRENCH} (type {WRENCH}, axis: that component)')
        msg_type = self.choice(force['type'], f'{where}.type', FORCE_TYPES)
        if 'axis' not in force:
            raise self.fail(f'{where}.axis', f'missing (required with {WRENCH})')
        axis = self.choice(force['axis'], f'{where}.axis', AXES)
        sign = force.get('sign', 1)
        if sign not in (1, -1) or isinstance(sign, bool):
            raise self.fail(f'{where}.sign', f'expected 1 or -1, got {sign!r}')
        known = self.flag(force['in_air_known'], f'{where}.in_air_known')
        if known and 'in_air_reading' not in force:
            raise self.fail(f'{where}.in_air_reading', 'missing (in_air_known is true)')
        if not known and 'in_air_reading' in force:
            raise self.fail(f'{where}.in_air_reading', 'contradicts in_air_known: false (an '
                            'unknown in-air reading is learned, not given)')
        reading = (self.number(force['in_air_reading'], f'{where}.in_air_reading',
                               positive=False) if known else 0.0)
        fsr = None
        if force.get('fsr') is not None:
            f = self.mapping(force['fsr'], f'{where}.fsr', ('supply_v', 'half_force_n',
                                                            'threshold_v'),
                             ('supply_v', 'half_force_n', 'threshold_v'))
            fsr = FsrCalibration(*(self.number(f[k], f'{where}.fsr.{k}') for k in (
                'supply_v', 'half_force_n', 'threshold_v')))
            if fsr.threshold_v >= fsr.supply_v:
                raise self.fail(f'{where}.fsr.threshold_v', f'{fsr.threshold_v} V is not below '
                                f'the supply ({fsr.supply_v} V)')
        return ForceSource(topic, msg_type, axis, int(sign),
                           self.number(force['scale_n_per_unit'], f'{where}.scale_n_per_unit'),
                           known, reading, fsr)

    def penetration(self, data: Any, where: str, joints: tuple[str, ...]) -> Penetration:
        keys = ('method', 'joints', 'gains_m_per_unit', 'link_lengths_m', 'topic', 'joint_signs')
        optional = {'planar': ('joint_signs',)}
        p = self.mapping(data, where, keys, ('method',))
        method = self.choice(p['method'], f'{where}.method', PENETRATION_METHODS)
        needed = {'linear': ('joints', 'gains_m_per_unit'), 'planar': ('joints', 'link_lengths_m'),
                  'topic': ('topic',), 'none': ()}[method]
        for key in keys[1:]:
            if key in needed and key not in p:
                raise self.fail(f'{where}.{key}', f'missing (method {method})')
            if key not in needed and key in p and key not in optional.get(method, ()):
                raise self.fail(f'{where}.{key}', f'contradicts method {method}')
        if method == 'topic':
            return Penetration(method, topic=self.topic(p['topic'], f'{where}.topic'))
        if method == 'none':
            return Penetration(method)
        used = self.names(p['joints'], f'{where}.joints')
        for joint in used:
            if joint not in joints:
                raise self.fail(f'{where}.joints', f"{joint!r} is not one of the leg's joints "
                                f'{list(joints)}')
        if method == 'linear':
            gains = self.numbers(p['gains_m_per_unit'], f'{where}.gains_m_per_unit', False)
            if len(gains) != len(used):
                raise self.fail(f'{where}.gains_m_per_unit', f'{len(gains)} gains for '
                                f'{len(used)} joints')
            return Penetration(method, used, gains_m_per_unit=gains)
        lengths = self.numbers(p['link_lengths_m'], f'{where}.link_lengths_m', True)
        try:
            PlanarLegModel(used, lengths)
        except ConfigError as error:
            raise self.fail(f'{where}.link_lengths_m', str(error)) from None
        signs: tuple[float, ...] = ()
        if 'joint_signs' in p:
            signs = self.numbers(p['joint_signs'], f'{where}.joint_signs', False)
            try:
                PlanarLegModel(used, lengths, joint_signs=signs)
            except ConfigError as error:
                raise self.fail(f'{where}.joint_signs', str(error)) from None
        return Penetration(method, used, link_lengths_m=lengths, joint_signs=signs)

    def check_across_legs(self, legs: tuple[Leg, ...], joint_states: str,
                          joint_commands: str) -> None:
        topics: dict[str, str] = {joint_states: 'joint_states'}
        if joint_commands:
            if joint_commands in topics:
                raise self.fail('joint_commands', f'{joint_commands} is also joint_states')
            topics[joint_commands] = 'joint_commands'
        owner: dict[str, str] = {}
        for leg in legs:
            if leg.force.topic in topics:
                raise self.fail(f'legs.{leg.name}.force.topic', f'{leg.force.topic} is also '
                                f'{topics[leg.force.topic]}')
            topics[leg.force.topic] = f'legs.{leg.name}.force.topic'
            for joint in leg.joints:
                if joint in owner:
                    raise self.fail(f'legs.{leg.name}.joints', f'{joint!r} is also a joint of '
                                    f'leg {owner[joint]}')
                owner[joint] = leg.name
        first = legs[0]
        for leg in legs[1:]:
            # one contact detector setting and one feature calibration for all legs
            if leg.force.in_air_known != first.force.in_air_known:
                raise self.fail(f'legs.{leg.name}.force.in_air_known', f'{leg.force.in_air_known}'
                                f' contradicts leg {first.name} ({first.force.in_air_known}): '
                                'the contact detector takes one setting for all legs')
            if _in_air_n(leg.force) != _in_air_n(first.force):
                raise self.fail(f'legs.{leg.name}.force.in_air_reading', 'differs from leg '
                                f'{first.name}: the contact detector takes one in-air level '
                                'for all legs (or set in_air_known: false)')
            if leg.force.fsr != first.force.fsr:
                raise self.fail(f'legs.{leg.name}.force.fsr', f'differs from leg {first.name}: '
                                'the feature extractor takes one calibration for all legs')
            if leg.penetration.method != first.penetration.method:
                raise self.fail(f'legs.{leg.name}.penetration.method',
                                f'{leg.penetration.method} contradicts leg {first.name} '
                                f'({first.penetration.method}): one impedance estimator runs '
                                'all legs or none')

    def contact(self, data: Any, legs: tuple[Leg, ...]) -> dict[str, Any]:
        defaults = {f.name: f.default for f in fields(ContactConfig)}
        allowed = tuple(k for k in defaults if k not in CONTACT_FROM_LEGS)
        for key in CONTACT_FROM_LEGS:
            if isinstance(data, dict) and key in data:
                raise self.fail(f'contact.{key}', 'set by legs.<leg>.force.in_air_known and '
                                'in_air_reading; remove it here')
        contact = dict(self.mapping(data, 'contact', allowed))
        for key, value in contact.items():
            default = defaults[key]
            if isinstance(default, bool) or isinstance(default, str):
                ok = type(value) is type(default)
            elif isinstance(default, int):
                ok = type(value) is int
                if ok and not -2**63 <= value < 2**63:   # a ROS integer parameter is 64-bit
                    raise self.fail(f'contact.{key}', f'{value} does not fit a 64-bit integer')
            else:
                ok = isinstance(value, (int, float)) and not isinstance(value, bool)
                value = float(value) if ok else value
                contact[key] = value
            if not ok:
                raise self.fail(f'contact.{key}', f'expected a {type(default).__name__}, got '
                                f'{value!r}')
        first = legs[0].force
        if first.in_air_known:
            contact.update(offset_known=True, initial_offset_n=_in_air_n(first))
        try:
            ContactConfig(**contact)
        except (ValueError, TypeError) as error:
            raise self.fail('contact', str(error)) from None
        return contact

    def classifier(self, data: Any) -> tuple[str, str]:
        c = self.mapping(data, 'classifier', ('model', 'window'), ('model',))
        window = self.choice(c.get('window', 'fixed'), 'classifier.window', WINDOW_MODES)
        model = c['model']
        if not isinstance(model, str) or not model:
            raise self.fail('classifier.model', f"expected 'none', 'default' or a model file, "
                            f'got {model!r}')
        if model == 'none':
            return '', window
        if model == 'default':
            return model, window
        path = Path(model) if Path(model).is_absolute() else self.path.parent / model
        if not path.is_file():
            raise self.fail('classifier.model', f'no model file {path}')
        return str(path.resolve()), window

    def gait(self, data: Any) -> GaitSpec:
        g = self.mapping(data, 'gait', ('profile', 'target_total_stiffness_n_per_m',
                                        'identified_leg_stiffness_n_per_m',
                                        'leg_stiffness_range_n_per_m'),
                         ('profile', 'target_total_stiffness_n_per_m'))
        profile = self.choice(g['profile'], 'gait.profile', GAIT_PROFILES)
        identified = g.get('identified_leg_stiffness_n_per_m')
        if identified is not None:
            identified = self.number(identified, 'gait.identified_leg_stiffness_n_per_m')
        bounds = None
        if g.get('leg_stiffness_range_n_per_m') is not None:
            values = self.numbers(g['leg_stiffness_range_n_per_m'],
                                  'gait.leg_stiffness_range_n_per_m', True)
            if len(values) != 2 or values[0] >= values[1]:
                raise self.fail('gait.leg_stiffness_range_n_per_m', f'expected [min, max] with '
                                f'min < max, got {list(values)}')
            bounds = (values[0], values[1])
        return GaitSpec(profile, self.number(g['target_total_stiffness_n_per_m'],
                                             'gait.target_total_stiffness_n_per_m'),
                        identified, bounds)


def _in_air_n(force: ForceSource) -> float:
    """Return the in-air reading in newtons, as the nodes read it (sign * scale * reading)."""
    return force.sign * force.scale_n_per_unit * force.in_air_reading


def _join(where: str, key: str) -> str:
    return f'{where}.{key}' if where else key


def processing_nodes(description: RobotDescription) -> tuple[str, ...]:
    """Return the processing executables the description's graph runs, upstream first."""
    nodes = ['contact_detector']
    if description.has_impedance:
        nodes.append('impedance_estimator')
    if description.has_classifier:
        nodes += ['feature_extractor', 'substrate_classifier']
    nodes.append('gait_adapter')
    return tuple(nodes)


def node_parameters(description: RobotDescription) -> dict[str, dict[str, Any]]:
    """Return the parameters the description gives each processing node (executable -> values).

    These are the defaults of the graph's nodes for this robot; a ``--params-file`` and ``-p``
    override them. Fields that this version's nodes cannot apply are listed by
    :func:`not_applied`.
    """
    legs = list(description.leg_names)
    contact = dict(description.contact)
    force = force_parameters(description)
    params: dict[str, dict[str, Any]] = {'contact_detector': {'legs': legs, **force, **contact}}
    if description.has_impedance:
        estimator: dict[str, Any] = {'legs': legs, **force, **contact}
        for leg in description.legs:
            p = leg.penetration
            if p.method == 'topic':
                estimator['penetration_source'] = 'topic'
                continue
            estimator[f'{leg.name}.displacement_joints'] = list(p.joints)
            if p.method == 'linear':
                estimator[f'{leg.name}.displacement_gains'] = list(p.gains_m_per_unit)
            else:
                estimator[f'{leg.name}.displacement_link_lengths_m'] = list(p.link_lengths_m)
                if p.joint_signs:
                    estimator[f'{leg.name}.displacement_joint_signs'] = list(p.joint_signs)
        if not description.publish_provisional:
            estimator['publish_provisional'] = False
        if description.offset_regressor:
            estimator['offset_regressor'] = True
        params['impedance_estimator'] = estimator
    if description.has_classifier:
        params['feature_extractor'] = feature_parameters(description)
        model = description.classifier_model
        params['substrate_classifier'] = {
            **layout_parameters(description), 'model_path': '' if model == 'default' else model}
    gait: dict[str, Any] = {'legs': legs, 'target_total_stiffness_n_per_m':
                            description.gait.target_total_stiffness_n_per_m}
    if description.gait.profile == 'none':  # the adapter's default drives FROG-I's profile
        gait['gait_profile'] = 'none'
    if description.gait.identified_leg_stiffness_n_per_m is not None:
        gait['identified_leg_stiffness_n_per_m'] = (
            description.gait.identified_leg_stiffness_n_per_m)
    if description.gait.leg_stiffness_range_n_per_m is not None:
        low, high = description.gait.leg_stiffness_range_n_per_m
        gait.update(leg_stiffness_min_n_per_m=low, leg_stiffness_max_n_per_m=high)
    params['gait_adapter'] = gait
    return params


def _one_or_per_leg(values: list[Any]) -> list[Any]:
    return values[:1] if len(set(values)) == 1 else values


def force_parameters(description: RobotDescription) -> dict[str, Any]:
    """Return how the nodes read each foot's normal force: force_axis, force_sign, force_scale.

    ``legged_terrain.ros.sensors.ForceReading`` of each leg, one value for all legs or one per
    leg; only those that differ from the nodes' defaults (z, 1, 1.0), so that a description of
    newtons on force.z gives exactly the parameters a params file gave before.
    """
    axes = [leg.force.axis for leg in description.legs]
    signs = [leg.force.sign for leg in description.legs]
    scales = [leg.force.scale_n_per_unit for leg in description.legs]
    params: dict[str, Any] = {}
    if axes != ['z'] * len(axes):
        params['force_axis'] = _one_or_per_leg(axes)
    if signs != [1] * len(signs):
        params['force_sign'] = _one_or_per_leg(signs)
    if scales != [1.0] * len(scales):
        params['force_scale'] = _one_or_per_leg(scales)
    return params


def layout_parameters(description: RobotDescription) -> dict[str, Any]:
    """Return the feature layout's parameters (feature extractor, classifier, collect).

    The legs, their joints, the force scale and unit, and which feature groups the robot's
    data allows (position errors with commands, currents with motor-current efforts).
    """
    scales = [leg.force.scale_n_per_unit for leg in description.legs]
    fsr = description.legs[0].force.fsr
    params: dict[str, Any] = {
        'legs': list(description.leg_names),
        'force_scale': scales[:1] if len(set(scales)) == 1 else scales,
        'force_units': 'fsr_volts' if fsr is not None else 'newtons',
        'use_commands': bool(description.joint_commands),
        'use_efforts': description.efforts_are_currents, 'description': description.name}
    try:
        params['joints'] = list(description.feature_joints())
    except DescriptionError:  # joints not named <leg>_<joint> alike: their full names
        params['joint_names'] = [j for leg in description.legs for j in leg.joints]
        params['joints_per_leg'] = [len(leg.joints) for leg in description.legs]
    return params


def feature_parameters(description: RobotDescription) -> dict[str, Any]:
    """Return the feature extractor's parameters of a description (its layout and rates)."""
    params = {**layout_parameters(description), 'sample_rate_hz': description.joint_states_hz,
              'window_mode': description.step_window}
    # The axis and sign; the layout's force_scale is applied by the features' core.
    params.update({k: v for k, v in force_parameters(description).items()
                   if k != 'force_scale'})
    if not description.legs[0].force.in_air_known:
        # An in-air reading that differs per foot and drifts: force features relative to it,
        # and the touchdowns of the contact detector, which learns it (fixed force thresholds
        # cannot know where a foot's level lies).
        params['force_baseline'] = 'in_air'
        params['touchdown_source'] = 'contact'
    fsr = description.legs[0].force.fsr
    if fsr is not None:
        params.update(fsr_supply_v=fsr.supply_v, fsr_half_force_n=fsr.half_force_n,
                      force_threshold_v=fsr.threshold_v)
    return params


def remappings(description: RobotDescription) -> list[tuple[str, str]]:
    """Return (node topic, description topic) for each topic not at its contract name."""
    pairs = []
    if description.joint_states != '/joint_states':
        pairs.append(('joint_states', description.joint_states))
    if description.joint_commands and description.joint_commands != '/joint_commands':
        pairs.append(('joint_commands', description.joint_commands))
    for leg in description.legs:
        if leg.force.topic != f'/{leg.name}/foot_wrench':
            pairs.append((f'{leg.name}/foot_wrench', leg.force.topic))
        topic = leg.penetration.topic
        if topic and topic != f'/{leg.name}/foot_position':
            pairs.append((f'{leg.name}/foot_position', topic))
    return pairs


def unsupported(description: RobotDescription) -> list[str]:
    """Return one line per field that keeps this version's graph from running the robot."""
    return [f"legs.{leg.name}.force.type: {leg.force.msg_type} is not read by this version's "
            f'nodes (only {WRENCH})' for leg in description.legs
            if leg.force.msg_type != WRENCH]


def not_applied(description: RobotDescription) -> list[str]:
    """Return one line per field that this version's nodes do not apply yet (a warning).

    None today: every field the loader accepts is applied (a field that cannot be, a scalar
    force type without a header, is refused when the description is read).
    """
    del description
    return []


__all__ = ['AXES', 'FORCE_TYPES', 'GAIT_PROFILES', 'MAX_LEGS', 'PENETRATION_METHODS',
           'WINDOW_MODES',
           'DescriptionError', 'ForceSource', 'FsrCalibration', 'GaitSpec', 'Leg',
           'Penetration', 'RobotDescription', 'feature_parameters', 'find_description', 'is_path',
           'layout_parameters', 'load_description',
           'node_parameters', 'not_applied', 'processing_nodes', 'read_yaml', 'remappings',
           'robots_dir',
           'shipped_names', 'unsupported']
