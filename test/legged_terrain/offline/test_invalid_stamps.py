"""``legged-terrain process`` of a bag with header stamps whose nanosec field is 10^9: counted
as 'invalid_stamp' by the nodes that read them, the same by columns and by the general path,
and not used: the output equals that of the bag without those messages. ``classify collect``
(the feature rows of a bag) the same.
"""

from pathlib import Path
import struct

import pytest
from support.bags import read_records, write_records

from legged_terrain.bag import bagio
from legged_terrain.offline.process import process

pytestmark = pytest.mark.ros

BAGS = Path(__file__).resolve().parents[3] / 'bags'
SPOILED = ('/hade/foot_wrench', '/joint_states')


def _bags(tmp_path: Path) -> tuple[Path, Path]:
    """Write hade_rigid with one wrench and one joint state stamped nanosec = 10^9, and
    hade_rigid without those two messages."""
    topics, messages = read_records(BAGS / 'hade_rigid')
    spoiled, kept = list(messages), list(messages)
    chosen = [[i for i, m in enumerate(messages) if m[0] == topic][4000] for topic in SPOILED]
    for i in chosen:
        topic, stamp, data = messages[i]
        assert data[:4] == b'\x00\x01\x00\x00'      # little endian: nanosec at bytes 8-11
        spoiled[i] = (topic, stamp, data[:8] + struct.pack('<I', 10**9) + data[12:])
    kept = [m for i, m in enumerate(messages) if i not in chosen]
    return (write_records(tmp_path / 'spoiled', topics, spoiled),
            write_records(tmp_path / 'kept', topics, kept))


def _derived(path: Path) -> list[tuple[str, int, str]]:
    """Return the derived messages, decoded (CDR padding bytes are no part of a message)."""
    with bagio.BagReader(path) as reader:
        return [(m.topic, m.timestamp_ns, repr(m.decoded)) for m in reader.messages(decode=True)
                if m.topic != '/diagnostics']


def test_process_counts_invalid_stamps_and_does_not_use_them(tmp_path):
    spoiled, kept = _bags(tmp_path)
    runs = {}
    for name, bag, method, fast in (('general', spoiled, 'rosbags', False),
                                    ('columns', spoiled, 'columns', True),
                                    ('kept', kept, 'columns', True)):
        stats = process(str(bag), str(tmp_path / f'out_{name}'), progress=False,
                        method=method, fast=fast)
        runs[name] = (stats['drops'], _derived(tmp_path / f'out_{name}'))
    drops = runs['columns'][0]
    assert runs['general'][0] == drops
    assert drops['hade_contact_detector'].get('invalid_stamp') == 1, drops
    assert drops['hade_impedance_estimator'].get('invalid_stamp') == 2, drops
    assert 'invalid_stamp' not in runs['kept'][0].get('hade_impedance_estimator', {})
    derived = runs['columns'][1]
    assert len(derived) > 10
    assert derived == runs['general'][1] == runs['kept'][1]


def test_classify_collect_counts_invalid_stamps_and_does_not_use_them(tmp_path):
    from legged_terrain.offline.collect import collect_bags

    topics, messages = read_records(BAGS / 'frog_ps1')
    chosen = [[i for i, m in enumerate(messages) if m[0] == topic][k]
              for topic, k in (('/rf/foot_wrench', 1000), ('/joint_states', 2000))]
    spoiled = list(messages)
    for i in chosen:
        topic, stamp, data = messages[i]
        spoiled[i] = (topic, stamp, data[:8] + struct.pack('<I', 2**32 - 1) + data[12:])
    kept = [m for i, m in enumerate(messages) if i not in chosen]
    results = [collect_bags([write_records(tmp_path / name, topics, rows)], label='PS1')
               for name, rows in (('spoiled', spoiled), ('kept', kept))]
    assert results[0].drops['invalid_stamp'] == 2
    assert results[0].drops - results[1].drops == {'invalid_stamp': 2}
    assert len(results[0].labels) == len(results[1].labels) >= 2
    assert results[0].features.tobytes() == results[1].features.tobytes()
