"""legged_terrain.mcap_writer writes the bytes mcap's own Writer writes for the same calls."""

import io
import random

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
import pytest

from legged_terrain.mcap_writer import McapWriter


def _calls(seed: int, messages: int) -> list[tuple]:
    """A sequence of writer calls: schemas and channels added as it goes, messages out of time
    order now and then, of several sizes (some empty), metadata after a flush at the end."""
    rng = random.Random(seed)
    calls = [('start', 'ros2')]
    channels = 0
    for k in range(messages):
        if channels == 0 or rng.random() < 0.01:
            calls.append(('register_schema', f'pkg/msg/T{channels}', 'ros2msg',
                          f'float64 x{channels}\n'.encode()))
            calls.append(('register_channel', f'/topic_{channels}', 'cdr', channels + 1,
                          {'offered_qos_profiles': '- history: 3\n' * (channels + 1),
                           'topic_type_hash': f'RIHS01_{channels:064d}'}))
            channels += 1
        stamp = 1_000_000_000 + 500_000 * k - rng.choice((0, 0, 0, 7_000_000))
        size = rng.choice((0, 8, 64, 180, 300, 2048))
        calls.append(('add_message', rng.randint(1, channels), stamp,
                      bytes(rng.getrandbits(8) for _ in range(size)), stamp))
    calls.append(('flush',))
    calls.append(('add_metadata', 'rosbag2', {'serialized_metadata': 'version: 9\n' * 20}))
    calls.append(('finish',))
    return calls


def _write(writer, calls) -> None:
    for name, *args in calls:
        if name == 'start':
            writer.start(profile=args[0])
        else:
            getattr(writer, name)(*args)


@pytest.mark.parametrize('compress', [False, True], ids=['uncompressed', 'zstd'])
@pytest.mark.parametrize('chunk_size', [1024 * 1024, 4096, 1])
@pytest.mark.parametrize('seed', [1, 2])
def test_the_same_bytes_as_mcaps_writer(compress, chunk_size, seed):
    calls = _calls(seed, 1500)
    expected, got = io.BytesIO(), io.BytesIO()
    _write(Writer(expected, chunk_size=chunk_size,
                  compression=CompressionType.ZSTD if compress else CompressionType.NONE),
           calls)
    _write(McapWriter(got, chunk_size=chunk_size, compress=compress), calls)
    assert got.getvalue() == expected.getvalue()
    # And it reads back: every message, with its channel.
    got.seek(0)
    reader = make_reader(got)
    messages = [(c.id, m.log_time, m.data)
                for _, c, m in reader.iter_messages(log_time_order=False)]
    sent = [(args[0], args[1], args[2]) for name, *args in calls if name == 'add_message']
    assert sorted(messages) == sorted(sent)
    assert reader.get_summary().statistics.message_count == len(sent)


@pytest.mark.parametrize('with_messages', [False, True])
def test_a_file_without_messages_or_channels_is_the_same(with_messages):
    calls = [('start', 'ros2')]
    if with_messages:
        calls += [('register_schema', 'a/msg/B', 'ros2msg', b'int8 x\n'),
                  ('register_channel', '/b', 'cdr', 1, {})]
    calls += [('flush',), ('add_metadata', 'rosbag2', {}), ('finish',)]
    expected, got = io.BytesIO(), io.BytesIO()
    _write(Writer(expected, compression=CompressionType.NONE), calls)
    _write(McapWriter(got), calls)
    assert got.getvalue() == expected.getvalue()
