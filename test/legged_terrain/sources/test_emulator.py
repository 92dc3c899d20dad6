"""The controller emulator core: loopback only, pacing-free bounded sends, bag samples."""

import socket

import numpy as np
import pytest

from legged_terrain.sources import emulator
from legged_terrain.sources.telemetry import FROG_LAYOUT, HADE_LAYOUT, decode_frame


def test_only_loopback_targets_are_accepted():
    with pytest.raises(ValueError, match='not a loopback'):
        emulator.ControllerEmulator(HADE_LAYOUT, 15000, host='192.168.1.10')
    with pytest.raises(ValueError, match='numeric loopback'):
        emulator.ControllerEmulator(HADE_LAYOUT, 15000, host='robot.local')


def test_frames_arrive_in_sequence():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(('127.0.0.1', 0))
        sink.settimeout(2.0)
        port = sink.getsockname()[1]
        with emulator.ControllerEmulator(FROG_LAYOUT, port, rate_factor=0,
                                         first_sequence=2**32 - 2) as source:
            stats = source.run(emulator.pattern_samples(FROG_LAYOUT, 1.0), max_frames=5)
        frames = [decode_frame(sink.recvfrom(2048)[0]) for _ in range(5)]
    assert stats.frames == 5 and stats.bytes == 5 * FROG_LAYOUT.frame_size
    assert [f.sequence for f in frames] == [2**32 - 2, 2**32 - 1, 0, 1, 2]


def test_samples_from_a_contract_bag_round_trip(tmp_path, write_contract_bag):
    samples = list(emulator.pattern_samples(HADE_LAYOUT, 0.01))
    path = write_contract_bag(tmp_path / 'bag', HADE_LAYOUT, samples)
    back = list(emulator.samples_from_bag(path, HADE_LAYOUT))
    assert len(back) == len(samples)
    for a, b in zip(samples, back, strict=True):
        assert a.stamp_ns == b.stamp_ns
        np.testing.assert_array_equal(a.force, b.force)
        np.testing.assert_array_equal(a.command, b.command)


def test_emulator_command_line_refuses_a_missing_bag(tmp_path, capsys):
    assert emulator.main(['--source', str(tmp_path / 'absent'), '--port', '15999']) == 1
    assert 'no such file' in capsys.readouterr().err


@pytest.mark.parametrize('robot,ground,rate', [('hade', 'sand', 2000), ('frog', 'PS2', 500)])
def test_samples_from_the_simulator_cores(robot, ground, rate):
    pytest.importorskip('hade_impedance.simulator')
    pytest.importorskip('frog_terrain.simulator')
    from legged_terrain.sources.telemetry import layout_for

    layout = layout_for(robot)
    samples = list(emulator.samples_from_simulator(robot, 0.1, ground, seed=2))
    assert len(samples) == int(0.1 * rate)
    assert samples[1].stamp_ns - samples[0].stamp_ns == round(1e9 / rate)
    assert samples[0].stamp_ns == emulator.SIM_START_NS[robot]
    assert samples[0].position.shape == (layout.joint_count,)
    assert samples[0].force.shape == (layout.foot_count, 3)
    again = list(emulator.samples_from_simulator(robot, 0.1, ground, seed=2))
    np.testing.assert_array_equal(samples[-1].position, again[-1].position)


def test_unknown_ground_is_a_clear_error():
    pytest.importorskip('hade_impedance.simulator')
    with pytest.raises(ValueError, match='ground'):
        list(emulator.samples_from_simulator('hade', 0.01, 'lava'))


def test_frog_walks_onto_the_switched_substrate_at_its_time():
    pytest.importorskip('frog_terrain.simulator')

    def forces(switches):
        samples = emulator.samples_from_simulator('frog', 2.0, 'ESBR', seed=4,
                                                  switches=switches)
        return np.array([s.force[:, 2] for s in samples])

    plain = forces(())
    # The same substrate again, at a time that splits a chunk: the very same walk.
    np.testing.assert_array_equal(forces([(1.3, 'ESBR')]), plain)
    softer = forces([(1.3, 'PS4')])
    switch = int(1.3 * 500)
    np.testing.assert_array_equal(softer[:switch], plain[:switch])
    assert not np.array_equal(softer[switch:], plain[switch:])


@pytest.mark.parametrize('robot, switches, match', [
    ('hade', [(1.0, 'box')], 'FROG-I'),
    ('frog', [(1.0, 'PS4'), (0.5, 'PS1')], 'increasing'),
    ('frog', [(1.0, 'lava')], 'lava'),
])
def test_bad_switches_are_clear_errors(robot, switches, match):
    pytest.importorskip('frog_terrain.simulator')
    with pytest.raises(ValueError, match=match):
        list(emulator.samples_from_simulator(robot, 0.01, switches=switches))
