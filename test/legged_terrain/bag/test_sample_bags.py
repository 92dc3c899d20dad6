"""The sample bags in bags/ follow the source contract and are reproducible by their script."""

from pathlib import Path

import numpy as np
import pytest

from legged_terrain.bag import bagio
from legged_terrain.sources.telemetry import FROG_LAYOUT, HADE_LAYOUT

ROOT = Path(__file__).resolve().parents[3]
BAGS = ROOT / 'bags'
HADE = ['rigid', 'box', 'sand', 'rocks']
FROG = ['ESBR', 'PS1', 'PS2', 'PS3', 'PS4']
DURATION_S = {'hade': 4.5, 'frog': 6.5}


@pytest.mark.parametrize('robot,ground', [('hade', g) for g in HADE] + [('frog', s) for s in FROG])
def test_sample_bag_follows_the_contract(robot, ground):
    layout = HADE_LAYOUT if robot == 'hade' else FROG_LAYOUT
    path = BAGS / f'{robot}_{ground.lower()}'
    with bagio.BagReader(path) as reader:
        topics = reader.topics
        assert topics['/ground_truth/terrain'].latched
        ticks = topics['/joint_states'].count
        assert ticks == int(DURATION_S[robot] * layout.rate_hz)
        for leg in layout.legs:
            assert topics[f'/{leg}/foot_wrench'].count == ticks
        truth = [m.decoded for m in reader.messages(topics=['/ground_truth/terrain'],
                                                    decode=True)]
        assert truth[0].label == ground
        wanted = ['/joint_states', f'/{layout.legs[-1]}/foot_wrench', '/joint_commands']
        stamps = {}
        for message in reader.messages(topics=wanted, stop_ns=None, decode=True):
            stamp = message.decoded.header.stamp
            stamp_ns = stamp.sec * 10**9 + stamp.nanosec
            assert stamp_ns == message.timestamp_ns
            stamps.setdefault(message.topic, []).append(stamp_ns)
            if message.topic == '/joint_states' and len(stamps[message.topic]) == 1:
                assert list(message.decoded.name) == list(layout.joints)
            if message.topic.endswith('foot_wrench') and len(stamps[message.topic]) == 1:
                assert message.decoded.header.frame_id == f'{layout.legs[-1]}_foot'
    # Every tick has the same stamp on every topic, at the robot's rate.
    assert stamps[wanted[0]] == stamps[wanted[1]] == stamps[wanted[2]]
    assert set(np.diff(stamps[wanted[0]])) == {round(1e9 / layout.rate_hz)}


def test_script_regenerates_identical_data(tmp_path):
    pytest.importorskip('hade_impedance.simulator')
    import importlib.util

    spec = importlib.util.spec_from_file_location('make_sample_bags',
                                                  ROOT / 'scripts' / 'make_sample_bags.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.make_bag(tmp_path / 'again', 'hade', 'sand', 4.5, seed=1)
    topics = ['/hade/foot_wrench', '/joint_states']
    with bagio.BagReader(tmp_path / 'again') as new, \
            bagio.BagReader(BAGS / 'hade_sand') as old:
        for a, b in zip(new.messages(topics=topics), old.messages(topics=topics), strict=True):
            assert (a.topic, a.timestamp_ns, a.data) == (b.topic, b.timestamp_ns, b.data)


@pytest.mark.parametrize('path', sorted(BAGS.glob('*/*.mcap')), ids=lambda p: p.parent.name)
def test_every_chunk_of_a_sample_bag_carries_its_crc(path):
    import struct

    from mcap.reader import make_reader

    with path.open('rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
        assert chunks
        for chunk in chunks:
            stream.seek(chunk.chunk_start_offset + 9 + 24)  # opcode, length, 3 x uint64
            (crc,) = struct.unpack('<I', stream.read(4))
            assert crc != 0
            assert bagio.read_chunk(stream, chunk, str(path))  # and it matches
