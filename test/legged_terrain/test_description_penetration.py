"""A description's ``penetration: {method: topic}``: the impedance estimator reads the foot's
position (geometry_msgs/PointStamped) along the force's axis, offline through ``process``."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip('rclpy')
pytest.importorskip('legged_terrain_msgs')

from legged_terrain import description as d  # noqa: E402
from legged_terrain.bag import bagio  # noqa: E402
from legged_terrain.cli.main import main  # noqa: E402

RATE_HZ = 500.0


def _robot(tmp_path: Path, axis: str, sign: int) -> Path:
    data = {
        'name': 'pogo', 'joint_states': '/joint_states', 'joint_commands': 'none',
        'rates': {'force_hz': RATE_HZ, 'joint_states_hz': RATE_HZ},
        'legs': {'leg': {
            'force': {'topic': '/leg/foot_wrench', 'type': 'geometry_msgs/msg/WrenchStamped',
                      'axis': axis, 'sign': sign, 'scale_n_per_unit': 1.0,
                      'in_air_known': True, 'in_air_reading': 0.0},
            'joints': ['leg_slide'],
            'penetration': {'method': 'topic', 'topic': '/pogo/foot_point'}}},
        'contact': {'initial_phase': 'swing', 'min_threshold_n': 5.0},
        'gait': {'profile': 'none', 'target_total_stiffness_n_per_m': 1500.0}}
    path = tmp_path / f'pogo_{axis}.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def write_hops(path: Path, seed: int, k_n_per_m: float, axis: str = 'z', sign: int = 1,
               duration_s: float = 4.2, b_n_s_per_m: float = 20.0) -> int:
    """Write a hopping foot: force on ``axis`` (times ``sign``) and its position; return hops.

    Hops of 0.8 s: 0.45 s in the air (the foot up to 5 cm above the ground), then a stance of
    0.35 s in which the foot sinks by a half sine x (peak 150-250 N / k) and the ground pushes
    back F = k x + b dx/dt (>= 0). The foot position is in a frame whose ``axis`` points (times
    ``sign``) out of the ground, at a height of its own.
    """
    rng = np.random.default_rng(seed)
    height = rng.uniform(-0.5, 0.5)
    peak = rng.uniform(150.0, 250.0)
    writer = bagio.BagWriter(path)
    writer.open()
    store, types = writer.typestore, writer.typestore.types
    qos = [bagio.make_qos(reliable=True, depth=200)]
    writer.add_topic('/leg/foot_wrench', 'geometry_msgs/msg/WrenchStamped', qos)
    writer.add_topic('/pogo/foot_point', 'geometry_msgs/msg/PointStamped', qos)
    vector = types['geometry_msgs/msg/Vector3']
    hops = 0
    air, stance = int(0.45 * RATE_HZ), int(0.35 * RATE_HZ)
    for i in range(int(duration_s * RATE_HZ)):
        ns = 1_000_000_000 + round(i * 1e9 / RATE_HZ)
        phase = i % (air + stance)
        if phase < air:
            force, up = 0.0, 0.05 * math.sin(math.pi * phase / air)
        else:
            hops += phase == air
            w = math.pi * RATE_HZ / stance
            t = (phase - air) / RATE_HZ
            sunk = peak / k_n_per_m * math.sin(w * t)
            rate = peak / k_n_per_m * w * math.cos(w * t)
            force = max(0.0, k_n_per_m * sunk + b_n_s_per_m * rate)
            up = -sunk
        stamp = types['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)
        header = types['std_msgs/msg/Header'](stamp=stamp, frame_id='leg_foot')
        f = {'x': 0.1 * force, 'y': 3.0, 'z': 7.0}
        f[axis] = sign * (force + rng.normal(0.0, 0.2))
        p = {'x': 0.3, 'y': -0.2, 'z': 0.1}
        p[axis] = sign * (height + up)
        writer.write('/leg/foot_wrench', ns, bytes(store.serialize_cdr(
            types['geometry_msgs/msg/WrenchStamped'](header=header, wrench=types[
                'geometry_msgs/msg/Wrench'](force=vector(**f), torque=vector(x=0.0, y=0.0,
                                                                            z=0.0))),
            'geometry_msgs/msg/WrenchStamped')))
        writer.write('/pogo/foot_point', ns, bytes(store.serialize_cdr(
            types['geometry_msgs/msg/PointStamped'](header=header, point=types[
                'geometry_msgs/msg/Point'](**p)), 'geometry_msgs/msg/PointStamped')))
    writer.close()
    return hops


def test_a_foot_position_topic_gives_the_impedance_estimator_its_penetration(tmp_path):
    robot = d.load_description(_robot(tmp_path, 'z', 1))
    assert d.processing_nodes(robot) == ('contact_detector', 'impedance_estimator',
                                         'gait_adapter')
    estimator = d.node_parameters(robot)['impedance_estimator']
    assert estimator['penetration_source'] == 'topic'
    assert not any(key.endswith('displacement_joints') for key in estimator)
    assert d.remappings(robot) == [('leg/foot_position', '/pogo/foot_point')]


def _finals(tmp_path: Path, name: str, seed: int, k: float, axis: str,
            sign: int) -> tuple[int, list[tuple[float, float]]]:
    bag = tmp_path / f'hops_{name}'
    hops = write_hops(bag, seed, k, axis, sign)
    out = tmp_path / f'out_{name}'
    assert main(['process', str(bag), '--robot', str(_robot(tmp_path, axis, sign)), '--out',
                 str(out), '--quiet']) == 0
    with bagio.BagReader(out) as reader:
        return hops, [(m.decoded.stiffness_n_per_m, m.decoded.damping_n_s_per_m)
                      for m in reader.messages(decode=True)
                      if m.topic == '/leg/impedance' and m.decoded.status == 1]


@pytest.mark.parametrize(('seed', 'k'), [(0, 5000.0), (1, 9000.0)])
def test_hops_read_from_foot_positions_give_the_ground_impedance(tmp_path, seed, k):
    hops, on_z = _finals(tmp_path, 'z', seed, k, 'z', 1)
    assert len(on_z) == hops == 5
    # (the touchdown is detected a few samples into the stance: delta starts from there)
    assert float(np.median([e[0] for e in on_z])) == pytest.approx(k, rel=0.1)
    assert float(np.median([e[1] for e in on_z])) == pytest.approx(20.0, rel=0.15)
    # the same foot in a frame whose -x points out of the ground, its force on -x
    assert _finals(tmp_path, 'minus_x', seed, k, 'x', -1) == (hops, on_z)
