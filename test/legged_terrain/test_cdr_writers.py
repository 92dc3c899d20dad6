"""The CDR bytes the nodes write themselves decode, with rclpy, into the message they replace.

Every string length shifts the alignment of the fields after it, so the cases cover lengths
0 to 5 (mod 4 and mod 8) before every aligned field, empty and full sequences, NaN and inf.
"""

import itertools
import math
import struct

from legged_terrain_msgs.msg import GaitParameters, ImpedanceEstimate, TerrainEstimate
import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from frog_terrain.gait import GaitMode, GaitOutput, GaitProfile
from hade_impedance.identification import Estimate
from legged_terrain.conversions.gait import gait_to_cdr, gait_to_msg
from legged_terrain.conversions.impedance import estimate_to_cdr, estimate_to_msg
from legged_terrain.conversions.terrain import (
    TerrainClassification,
    terrain_from_msg,
    terrain_to_cdr,
    terrain_to_msg,
)


def _same(a: TerrainClassification, b: TerrainClassification) -> None:
    """Assert field equality, NaN equal to NaN."""
    for name in TerrainClassification.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, float) and math.isnan(x):
            assert isinstance(y, float) and math.isnan(y), name
        else:
            assert x == y, name


@pytest.mark.parametrize('label, leg, model_id', [
    ('', '', ''), ('ESBR', 'rf', 'f7958f87eecd'), ('unknown', 'lhx', 'a' * 64),
    ('PS1', 'abcde', 'x'), ('ab', 'r', 'abc')])
def test_terrain_cdr_writer_is_what_rclpy_reads(label, leg, model_id):
    # String lengths that shift every later field's alignment, empty and full sequences,
    # every status, NaN impedance, a stamp before the epoch (clamped as the message does).
    for names, status, stamp in itertools.product(
            ((), ('ESBR',), ('ESBR', 'PS1', 'PS2', 'PS3', 'PS4'), ('a', 'bb', 'ccc')),
            (TerrainEstimate.STATUS_OK, TerrainEstimate.STATUS_UNKNOWN,
             TerrainEstimate.STATUS_LOW_CONFIDENCE, TerrainEstimate.STATUS_STALE),
            (0, 1_700_000_000_123_456_789, -5)):
        scores = tuple(0.125 * (i + 1) for i in range(len(names)))
        for stiffness, damping in ((math.nan, math.nan), (2918.4, 12.5)):
            c = TerrainClassification(stamp, label, status, 0.625, names, scores, leg,
                                      2**32 + 7, stiffness, damping, model_id)
            got = deserialize_message(terrain_to_cdr(c), TerrainEstimate)
            _same(terrain_from_msg(got), terrain_from_msg(terrain_to_msg(c)))
            assert got.step_index == 7


def _same_message(got, expected) -> None:
    """Assert two rclpy messages equal field by field, NaN equal to NaN."""
    for name in expected.get_fields_and_field_types():
        a, b = getattr(got, name), getattr(expected, name)
        if hasattr(b, 'get_fields_and_field_types'):
            _same_message(a, b)
        elif isinstance(b, float):
            assert a == b or (math.isnan(a) and math.isnan(b)), name
        elif isinstance(b, (list, np.ndarray)) or type(b).__name__ == 'array':
            assert len(a) == len(b), name
            for x, y in zip(a, b, strict=True):
                assert x == y or (isinstance(y, float) and math.isnan(x) and math.isnan(y)), name
        else:
            assert a == b, name


STRINGS = ('', 'r', 'rf', 'lhx', 'abcd', 'abcde')


def test_impedance_cdr_writer_is_what_rclpy_reads():
    for leg, reason, form in itertools.product(STRINGS, STRINGS[:4], ('', 'kelvin_voigt', 'ab')):
        for status, converged, error in ((0, False, math.nan), (1, True, 0.0123),
                                         (2, False, math.inf)):
            estimate = Estimate(leg, 41, status, reason, 12.3456789012, 12.7000000004,
                                2918.4, 12.5, 3.25, 0.5, error, converged, 0.0105, 813, form,
                                (2918.4, 12.5))
            got = deserialize_message(estimate_to_cdr(estimate), ImpedanceEstimate)
            _same_message(got, estimate_to_msg(estimate))
    # Before the epoch (clamped as the message is) and a step index outside uint32 (refused).
    early = Estimate('hade', 0, 0, '', -1.0, -0.5, math.nan, math.nan, math.nan, math.nan,
                     math.nan, False, math.nan, 0, 'kelvin_voigt', (math.nan, math.nan))
    _same_message(deserialize_message(estimate_to_cdr(early), ImpedanceEstimate),
                  estimate_to_msg(early))
    with pytest.raises(struct.error):
        estimate_to_cdr(Estimate('hade', -1, 0, '', 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, False,
                                 1.0, 0, '', (1.0, 1.0)))


def test_gait_cdr_writer_is_what_rclpy_reads():
    profile = GaitProfile(0.21, 0.2618, 0.4887, 0.05, 0.06, 0.03)
    for reason, substrate, frame in itertools.product(STRINGS, STRINGS[:4], ('', 'base')):
        for legs in ((), ('hade',), ('rf', 'lf', 'rh', 'lh')):
            n = len(legs)
            output = GaitOutput(1234.5678901234, GaitMode(len(reason) % 2), reason, substrate,
                                0.375, profile, 1500.0, legs, np.linspace(900.0, 1200.0, n),
                                np.array([math.nan, math.inf, 2918.4, 100.0][:n]))
            got = deserialize_message(gait_to_cdr(output, frame), GaitParameters)
            _same_message(got, gait_to_msg(output, frame))


def test_a_stamp_before_zero_is_written_as_the_time_it_is():
    # A source with stamps before 1970 must not stop the node that writes its output's CDR.
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Header

    from legged_terrain.conversions import cdr

    out = bytearray(cdr.LITTLE_ENDIAN_HEADER)
    cdr.put_stamped_header(out, -1, 'ab')
    got = deserialize_message(bytes(out), Header)
    assert (got.stamp.sec, got.stamp.nanosec, got.frame_id) == (-1, 999_999_999, 'ab')
    assert bytes(out) == serialize_message(Header(stamp=Time(sec=-1, nanosec=999_999_999),
                                                  frame_id='ab'))


@pytest.mark.parametrize('leg', ['', 'h', 'rf', 'abc', 'hade', 'abcde', 'a' * 9])
def test_contact_cdr_writer_is_what_rclpy_reads(leg):
    from legged_terrain_msgs.msg import ContactState

    from hade_impedance.contact import ContactEvent
    from legged_terrain.conversions.contact import contact_event_to_cdr, contact_event_to_msg

    for phase, step, t, touchdown, force in itertools.product(
            range(5), (0, 7, 2**32 - 1), (0.0, 1.2345678915, 1_700_000_000.25, -3.0),
            (math.nan, 0.0, 1.0005, -1.0, math.inf), (0.0, -2.5, math.nan, math.inf)):
        # Times before 0 are clamped as the message does; a touchdown not finite is 0.
        event = ContactEvent(leg, phase, step, t, touchdown, force, 2.0)
        got = deserialize_message(contact_event_to_cdr(event), ContactState)
        _same_message(got, contact_event_to_msg(event))
    with pytest.raises(ValueError):
        contact_event_to_cdr(ContactEvent(leg, 1, 1, math.nan, 0.0, 1.0, 2.0))
    with pytest.raises(ValueError):
        contact_event_to_msg(ContactEvent(leg, 1, 1, math.nan, 0.0, 1.0, 2.0))
    for phase, step in ((256, 1), (-1, 1), (1, 2**32), (1, -1)):  # outside uint8, uint32
        with pytest.raises(struct.error):
            contact_event_to_cdr(ContactEvent(leg, phase, step, 1.0, 0.5, 1.0, 2.0))


def _provisional(leg, form, **columns):
    """ProvisionalFields of len(t_end) estimates, the columns not given filled in."""
    from hade_impedance.identification import ProvisionalFields

    count = len(columns['t_end'])
    rng = np.random.default_rng(count)
    defaults = dict(
        step=np.arange(count, dtype=float), t_start=np.zeros(count),
        stiffness=rng.uniform(100.0, 9000.0, count), damping=rng.uniform(0.0, 80.0, count),
        stiffness_std=rng.uniform(0.0, 50.0, count), damping_std=rng.uniform(0.0, 5.0, count),
        normalized_error=rng.uniform(0.0, 1.0, count), converged=rng.random(count) < 0.5,
        convergence_time=rng.uniform(0.0, 0.2, count),
        n_samples=rng.integers(0, 400, count).astype(float))
    defaults.update(columns)
    return ProvisionalFields(leg=leg, model_form=form, **{
        k: np.asarray(v, dtype=bool if k == 'converged' else float) for k, v in defaults.items()})


def _one_by_one(fields):
    """What estimate_to_cdr writes for each estimate of ``fields``, or the error it raises."""
    out = []
    for i in range(len(fields.t_end)):
        est = Estimate(
            leg=fields.leg, step=int(fields.step[i]), status=0, reason='',
            t_start=float(fields.t_start[i]), t_end=float(fields.t_end[i]),
            stiffness=float(fields.stiffness[i]), damping=float(fields.damping[i]),
            stiffness_std=float(fields.stiffness_std[i]),
            damping_std=float(fields.damping_std[i]),
            normalized_error=float(fields.normalized_error[i]),
            converged=bool(fields.converged[i]),
            convergence_time=float(fields.convergence_time[i]),
            n_samples=int(fields.n_samples[i]), model_form=fields.model_form,
            theta=(0.0, 0.0))
        try:
            out.append(estimate_to_cdr(est))
        except (ValueError, OverflowError, struct.error) as error:
            return type(error)
    return out


@pytest.mark.parametrize('leg, form', [('hade', 'displacement'), ('', 'force'), ('r', 'x'),
                                       ('abcde', ''), ('lf', 'displacement')])
def test_provisional_estimates_written_column_wise_are_estimate_to_cdr(leg, form):
    """Every byte as estimate_to_cdr writes it: rounding to the ns (halves to even), times
    before 0 clamped, NaN and inf, extreme counts, every string alignment."""
    from legged_terrain.conversions.impedance import provisional_estimates_to_cdr

    rng = np.random.default_rng(len(leg) + len(form))
    t = np.concatenate([rng.uniform(0.0, 2e4, 300), np.arange(1, 40) * 0.5e-9,
                        [0.0, -0.0, -1e-12, -3.0, 1.0000000005, 2.0**31 - 1e-6, 7.25]])
    cases = [
        dict(t_end=t, t_start=t - rng.uniform(0.0, 0.3, len(t))),
        dict(t_end=t[:5], normalized_error=[math.nan, math.inf, -math.inf, 0.5, -0.0],
             stiffness=[math.nan, math.inf, -1.0, 0.0, 1e300], converged=[1, 0, 1, 0, 1],
             step=[0.0, 2.0**32 - 1, 4.9, 0.5, 12.0],
             n_samples=[0.0, 2.0**32 - 1, 3.7, 1.0, 2.0]),
        dict(t_end=[]),
    ]
    for columns in cases:
        fields = _provisional(leg, form, **columns)
        got = provisional_estimates_to_cdr(fields)
        assert got == _one_by_one(fields)
        for data in got[:20]:   # and rclpy reads them
            deserialize_message(data, ImpedanceEstimate)
    # What estimate_to_cdr refuses, refused alike (through it, one by one).
    for bad in (dict(t_end=[1.0, math.nan]), dict(t_end=[1.0, math.inf]),
                dict(t_end=[1.0, 2.0**31]), dict(t_end=[1.0, 2.0], t_start=[0.0, math.nan]),
                dict(t_end=[1.0, 2.0], step=[1.0, 2.0**32]),
                dict(t_end=[1.0, 2.0], step=[1.0, -1.0]),
                dict(t_end=[1.0, 2.0], n_samples=[1.0, 2.0**40])):
        fields = _provisional(leg, form, **bad)
        expected = _one_by_one(fields)
        assert isinstance(expected, type) and issubclass(expected, Exception), bad
        with pytest.raises(expected):
            provisional_estimates_to_cdr(fields)
