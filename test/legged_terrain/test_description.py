"""Robot descriptions (legged_terrain.description): the shipped files load, and each bad field
of a description is one line that names the file and the field."""

import copy
from pathlib import Path

import pytest
import yaml

from legged_terrain import description as d

ROOT = Path(__file__).resolve().parents[2]
GENERIC = ROOT / 'robots' / 'generic_quadruped.yaml'


def _write(tmp_path: Path, data: dict, name: str = 'x.yaml') -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _generic() -> dict:
    return yaml.safe_load(GENERIC.read_text())


def test_the_shipped_descriptions_load_by_name_and_by_path():
    assert {'hade', 'frog', 'generic_quadruped'} <= set(d.shipped_names())
    frog = d.load_description('frog')
    assert frog.leg_names == ('rf', 'lf', 'rh', 'lh')
    assert frog.joint_commands == '/joint_commands' and frog.has_classifier
    assert d.processing_nodes(frog) == ('contact_detector', 'impedance_estimator',
                                        'feature_extractor', 'substrate_classifier',
                                        'gait_adapter')
    assert frog.legs[0].penetration.joint_signs == (1.0, -1.0)   # FROG-I's knee convention
    hade = d.load_description(ROOT / 'robots' / 'hade.yaml')
    assert hade.leg_names == ('hade',) and hade.has_impedance and not hade.has_classifier
    generic = d.load_description(str(GENERIC))
    assert generic.leg_names == ('FR', 'FL', 'RR', 'RL')
    assert generic.legs[0].penetration.method == 'planar'
    assert generic.legs[0].force.scale_n_per_unit == 0.1
    assert not generic.joint_commands
    assert d.processing_nodes(generic) == ('contact_detector', 'impedance_estimator',
                                           'gait_adapter')


def test_a_description_maps_onto_the_nodes_parameters():
    params = d.node_parameters(d.load_description('generic_quadruped'))
    assert params['contact_detector']['legs'] == ['FR', 'FL', 'RR', 'RL']
    estimator = params['impedance_estimator']
    assert estimator['FR.displacement_joints'] == ['FR_thigh_joint', 'FR_calf_joint']
    assert estimator['FR.displacement_link_lengths_m'] == [0.213, 0.213]
    assert 'FR.displacement_joint_signs' not in estimator     # none given: all +1
    assert estimator['publish_provisional'] is False           # FINAL ones only
    assert estimator['offset_regressor'] is True               # its reference is uncertain
    frog = d.node_parameters(d.load_description('frog'))
    assert frog['contact_detector']['offset_known'] is True  # in_air_known: true
    assert frog['impedance_estimator']['rf.displacement_joint_signs'] == [1.0, -1.0]
    assert frog['impedance_estimator']['rf.displacement_link_lengths_m'] == [0.39, 0.39]
    assert frog['impedance_estimator']['publish_provisional'] is False   # FINAL ones only
    hade = d.node_parameters(d.load_description('hade'))['impedance_estimator']
    assert 'publish_provisional' not in hade                           # the default, true
    assert 'offset_regressor' not in hade                              # the paper's forms
    assert frog['feature_extractor']['joints'] == ['hip', 'knee']
    assert 'touchdown_source' not in frog['feature_extractor']          # its force thresholds
    generic = d.feature_parameters(d.load_description('generic_quadruped'))
    assert generic['touchdown_source'] == 'contact'    # an unknown in-air level: the detector's
    assert frog['substrate_classifier']['model_path'] == ''  # 'default': the shipped model


def test_a_known_in_air_reading_is_converted_to_newtons(tmp_path):
    data = _generic()
    for leg in data['legs'].values():
        leg['force'].update(in_air_known=True, in_air_reading=80.0)  # counts, 0.1 N each
    contact = d.node_parameters(d.load_description(_write(tmp_path, data)))['contact_detector']
    assert contact['offset_known'] is True
    assert contact['initial_offset_n'] == pytest.approx(8.0)


def _set(data: dict, dotted: str, value) -> None:
    keys = dotted.split('.')
    for key in keys[:-1]:
        data = data[key]
    if value is _DELETE:
        del data[keys[-1]]
    else:
        data[keys[-1]] = value


def test_a_number_with_an_exponent_but_no_dot_is_a_number(tmp_path):
    """Issue 19: 'scale_n_per_unit: 1e-1' (YAML 1.1 reads a string) was 'expected a number,
    got '1e-1''; ROS parameters files read it as a number."""
    text = GENERIC.read_text().replace('scale_n_per_unit: 0.1 ', 'scale_n_per_unit: 1e-1 ', 1)
    text = text.replace('force_hz: 500.0', 'force_hz: 5E2')
    assert 'scale_n_per_unit: 1e-1' in text and 'force_hz: 5E2' in text
    path = tmp_path / 'exponents.yaml'
    path.write_text(text)
    loaded = d.load_description(path)
    assert loaded.legs[0].force.scale_n_per_unit == 0.1 and loaded.force_hz == 500.0


_DELETE = object()

# (field to change, new value, the field the error names, what it says)
BAD = [
    ('name', _DELETE, 'name', 'missing'),
    ('name', 'has space', 'name', 'letters, digits and _'),
    ('colour', 'red', 'colour', 'unknown field'),
    ('legs', {}, 'legs', '1 to 6 legs'),
    ('legs.FR.force.axis', 'q', 'legs.FR.force.axis', "expected one of x, y, z, got 'q'"),
    ('legs.FR.force.sign', 2, 'legs.FR.force.sign', 'expected 1 or -1'),
    ('legs.FR.force.type', 'std_msgs/msg/Int8', 'legs.FR.force.type', 'expected one of'),
    ('legs.FR.force.scale_n_per_unit', 0, 'legs.FR.force.scale_n_per_unit', '> 0'),
    ('legs.FR.force.scale_n_per_unit', 'ten', 'legs.FR.force.scale_n_per_unit',
     'expected a number'),
    ('legs.FR.force.in_air_known', _DELETE, 'legs.FR.force.in_air_known', 'missing'),
    ('legs.FR.force.in_air_reading', 5.0, 'legs.FR.force.in_air_reading',
     'contradicts in_air_known: false'),
    ('legs.FR.force.topic', 'FR/foot_wrench', 'legs.FR.force.topic', 'absolute topic'),
    ('legs.FR.force.topic', '/XX/foot_wrench', 'legs.FR.force.topic',
     "names leg 'XX', which is not among the legs (FR, FL, RR, RL)"),
    ('legs.FR.force.topic', '/FL/foot_wrench', 'legs.FR.force.topic',
     'is the topic of leg FL'),
    ('legs.FR.joints', [], 'legs.FR.joints', 'non-empty list'),
    ('legs.FR.joints', ['FL_hip_joint', 'FR_thigh_joint', 'FR_calf_joint'], 'legs.FL.joints',
     "'FL_hip_joint' is also a joint of leg FR"),
    ('legs.FR.penetration.method', 'magic', 'legs.FR.penetration.method', 'expected one of'),
    ('legs.FR.penetration.link_lengths_m', [0.2], 'legs.FR.penetration.link_lengths_m',
     '2 joints but 1 link lengths'),
    ('legs.FR.penetration.link_lengths_m', [0.2, -0.2],
     'legs.FR.penetration.link_lengths_m[1]', '> 0'),
    ('legs.FR.penetration.joints', ['FR_thigh_joint', 'FR_knee'],
     'legs.FR.penetration.joints', "'FR_knee' is not one of the leg's joints"),
    ('legs.FR.penetration.gains_m_per_unit', [1.0, 1.0], 'legs.FR.penetration.gains_m_per_unit',
     'contradicts method planar'),
    ('legs.FR.penetration', {'method': 'none'}, 'legs.FL.penetration.method',
     'contradicts leg FR'),
    ('legs.FR.penetration.joint_signs', [1, 0.5], 'legs.FR.penetration.joint_signs',
     'joint signs must be 1 or -1'),
    ('legs.FR.penetration.joint_signs', [1, -1, 1], 'legs.FR.penetration.joint_signs',
     '2 joints but 3 joint signs'),
    ('legs.FR.penetration.joint_signs', 'minus', 'legs.FR.penetration.joint_signs',
     'list of numbers'),
    ('impedance', {'publish_provisional': 'no'}, 'impedance.publish_provisional',
     'expected true or false'),
    ('impedance', {'offset_regressor': 1}, 'impedance.offset_regressor',
     'expected true or false'),
    ('impedance', {'rate_hz': 200}, 'impedance.rate_hz', 'unknown field'),
    ('contact.debounce_samples', 2**70, 'contact.debounce_samples', '64-bit integer'),
    ('rates.force_hz', _DELETE, 'rates.force_hz', 'missing'),
    ('rates.joint_states_hz', -500, 'rates.joint_states_hz', '> 0'),
    ('joint_commands', 'commands', 'joint_commands', 'absolute topic'),
    ('joint_commands', '/joint_states', 'joint_commands', 'is also joint_states'),
    ('contact.offset_known', True, 'contact.offset_known', 'set by legs.<leg>.force'),
    ('contact.threshold_sigma', 'high', 'contact.threshold_sigma', 'expected a float'),
    ('contact.debounce_samples', 2.5, 'contact.debounce_samples', 'expected a int'),
    ('contact.loudness', 3, 'contact.loudness', 'unknown field'),
    ('classifier.model', 'missing_model.npz', 'classifier.model', 'no model file'),
    ('classifier.window', 'forever', 'classifier.window', 'expected one of fixed, stance, gait'),
    ('gait.profile', 'hop', 'gait.profile', 'expected one of frog_i, none'),
    ('gait', _DELETE, 'gait', 'missing'),
    ('gait.leg_stiffness_range_n_per_m', [500.0, 100.0], 'gait.leg_stiffness_range_n_per_m',
     'min < max'),
]


@pytest.mark.parametrize(('where', 'value', 'field', 'message'), BAD,
                         ids=[f'{b[0]}=' + ('(deleted)' if b[1] is _DELETE else repr(b[1]))
                              for b in BAD])
def test_each_bad_field_is_one_line_naming_it(tmp_path, where, value, field, message):
    data = copy.deepcopy(_generic())
    _set(data, where, value)
    path = _write(tmp_path, data)
    with pytest.raises(d.DescriptionError) as caught:
        d.load_description(path)
    text = str(caught.value)
    assert '\n' not in text
    assert text.startswith(f'robot description {path}: {field}: '), text
    assert message in text, text


def test_impedance_settings_without_an_impedance_estimator_are_a_contradiction(tmp_path):
    data = yaml.safe_load((ROOT / 'robots' / 'frog.yaml').read_text())
    for leg in data['legs'].values():
        leg['penetration'] = {'method': 'none'}
    with pytest.raises(d.DescriptionError, match=r': impedance: contradicts legs\.<leg>\.'
                                                 r'penetration\.method none'):
        d.load_description(_write(tmp_path, data))
    del data['impedance']
    assert not d.load_description(_write(tmp_path, data, 'y.yaml')).has_impedance


def test_contradictory_fields_across_legs(tmp_path):
    data = _generic()
    data['legs']['FR']['force'].update(in_air_known=True, in_air_reading=0.0)
    with pytest.raises(d.DescriptionError, match=r'legs\.FL\.force\.in_air_known: False '
                                                 r'contradicts leg FR \(True\)'):
        d.load_description(_write(tmp_path, data, 'y.yaml'))
    scalar = _generic()
    scalar['legs']['FR']['force']['type'] = 'std_msgs/msg/Float64'
    with pytest.raises(d.DescriptionError, match=r'legs\.FR\.force\.type: std_msgs/msg/Float64 '
                                                 r'has no header, so no message time'):
        d.load_description(_write(tmp_path, scalar, 'z.yaml'))


def test_legs_with_joints_named_otherwise_give_the_features_their_full_names(tmp_path):
    data = _generic()
    data['classifier'] = {'model': 'default'}
    data['legs']['RL']['joints'] = ['RL_hip_joint', 'RL_thigh_joint', 'RL_knee_joint']
    data['legs']['RL']['penetration']['joints'] = ['RL_thigh_joint', 'RL_knee_joint']
    layout = d.layout_parameters(d.load_description(_write(tmp_path, data)))
    assert 'joints' not in layout and layout['joints_per_leg'] == [3, 3, 3, 3]
    assert layout['joint_names'][-3:] == ['RL_hip_joint', 'RL_thigh_joint', 'RL_knee_joint']
    assert layout['force_scale'] == [0.1] and layout['force_units'] == 'newtons'
    assert (layout['use_commands'], layout['use_efforts']) == (False, False)
    frog = d.layout_parameters(d.load_description('frog'))
    assert frog['joints'] == ['hip', 'knee'] and frog['force_units'] == 'fsr_volts'


def test_seven_legs_and_unreadable_files_are_refused(tmp_path):
    data = _generic()
    leg = data['legs']['FR']
    data['legs'] = {}
    for i in range(7):
        name = f'L{i}'
        data['legs'][name] = {
            'force': {**leg['force'], 'topic': f'/{name}/foot_wrench'},
            'joints': [f'{name}_a', f'{name}_b'],
            'penetration': {'method': 'none'}}
    with pytest.raises(d.DescriptionError, match='legs: expected a mapping of 1 to 6 legs, '
                                                 'got 7'):
        d.load_description(_write(tmp_path, data))
    broken = tmp_path / 'broken.yaml'
    broken.write_text('name: [unclosed\n')
    with pytest.raises(d.DescriptionError, match=r'broken\.yaml: not YAML'):
        d.load_description(broken)
    with pytest.raises(d.DescriptionError, match='no such file'):
        d.load_description(tmp_path / 'absent.yaml')
    with pytest.raises(d.DescriptionError, match="unknown robot 'spot': expected one of"):
        d.load_description('spot')


def test_a_scalar_without_a_header_is_refused_and_one_wrench_component_is_its_stamped_form(
        tmp_path):
    leg = {'force': {'topic': '/leg/foot_force', 'type': 'std_msgs/msg/Float32',
                     'scale_n_per_unit': 2.0, 'in_air_known': False},
           'joints': ['leg_prismatic'],
           'penetration': {'method': 'linear', 'joints': ['leg_prismatic'],
                           'gains_m_per_unit': [1.0]}}
    data = {'name': 'hopper', 'joint_states': '/joint_states', 'joint_commands': 'none',
            'rates': {'force_hz': 1000.0, 'joint_states_hz': 1000.0}, 'legs': {'leg': leg},
            'gait': {'profile': 'none', 'target_total_stiffness_n_per_m': 2000.0}}
    path = _write(tmp_path, data)
    with pytest.raises(d.DescriptionError) as caught:
        d.load_description(path)
    assert str(caught.value) == (
        f'robot description {path}: legs.leg.force.type: std_msgs/msg/Float32 has no header, '
        'so no message time to run on: publish the number as one force component of a '
        'geometry_msgs/msg/WrenchStamped (type geometry_msgs/msg/WrenchStamped, axis: that '
        'component)')
    # the same driver publishing its number as force.y of a WrenchStamped, in -0.5 N units
    leg['force'].update(type='geometry_msgs/msg/WrenchStamped', axis='y', sign=-1)
    hopper = d.load_description(_write(tmp_path, data))
    assert d.remappings(hopper) == [('leg/foot_wrench', '/leg/foot_force')]
    assert d.unsupported(hopper) == [] and d.not_applied(hopper) == []
    params = d.node_parameters(hopper)
    for node in ('contact_detector', 'impedance_estimator'):
        assert (params[node]['force_axis'], params[node]['force_sign'],
                params[node]['force_scale']) == (['y'], [-1], [2.0])


def test_the_force_reading_of_each_leg_goes_to_every_node_that_reads_forces(tmp_path):
    # HADE and FROG-I read newtons on force.z: no force parameter (the nodes' defaults).
    for robot in ('hade', 'frog'):
        for node, params in d.node_parameters(d.load_description(robot)).items():
            assert not {'force_axis', 'force_sign'} & set(params)
            # (force_scale of the features' layout is theirs, recorded in a model)
            assert node in ('feature_extractor', 'substrate_classifier') or (
                'force_scale' not in params)
    data = _generic()
    data['classifier'] = {'model': 'default'}
    data['legs']['RL']['force'].update(axis='x', sign=-1)
    params = d.node_parameters(d.load_description(_write(tmp_path, data)))
    for node in ('contact_detector', 'impedance_estimator', 'feature_extractor'):
        assert params[node]['force_axis'] == ['z', 'z', 'z', 'x'], node
        assert params[node]['force_sign'] == [1, 1, 1, -1], node
    assert params['contact_detector']['force_scale'] == [0.1]
    # the features apply their layout's force_scale themselves: not a second time
    assert 'force_scale' not in params['feature_extractor'] or (
        params['feature_extractor']['force_scale'] == d.layout_parameters(
            d.load_description(_write(tmp_path, data)))['force_scale'])


def test_a_known_in_air_reading_is_read_with_the_sign(tmp_path):
    data = _generic()
    for leg in data['legs'].values():
        leg['force'].update(in_air_known=True, in_air_reading=-80.0, sign=-1)
    contact = d.node_parameters(d.load_description(_write(tmp_path, data)))['contact_detector']
    assert contact['initial_offset_n'] == pytest.approx(8.0)

