#!/usr/bin/env python3
"""Regenerate the sample bags in bags/ from the simulators (see bags/README.md).

Each bag holds one robot on one ground, as the source contract publishes it: joint_states,
joint_commands, <leg>/foot_wrench (every message of one tick with the same stamp, which is
also its bag timestamp) and the latched ground truth on ground_truth/terrain. MCAP storage with
zstd-compressed chunks; deterministic (fixed seeds): the same command gives the same data.

The generic quadruped's bag (``generic_quadruped``: legs FR, FL, RR, RL, raw-count foot forces
with a non-zero in-air reading, 12 joints, no commands or currents) comes from the synthetic
foot-force sessions of ``hade_impedance.foot_force_traces``, with its contact truth in a CSV
file beside it.

Usage: python scripts/make_sample_bags.py [--out bags] [--hade-s 4.5] [--frog-s 6.5] [--force]
           [--robots hade,frog,generic]
       python scripts/make_sample_bags.py --rewrite [--out bags]
"""

import argparse
from pathlib import Path
import shutil
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

HADE_GROUNDS = ('rigid', 'box', 'sand', 'rocks')
FROG_SUBSTRATES = ('ESBR', 'PS1', 'PS2', 'PS3', 'PS4')


def _hade_truth(ground: str) -> dict:
    from hade_impedance.simulator import GROUNDS, LegConfig, theoretical_impedance

    model = GROUNDS[ground]
    k, b = theoretical_impedance(LegConfig(), model)
    hunt = (float(model.damping * model.stiffness) if model.kind == 'hunt_crossley'
            else float('nan'))
    return dict(label=model.name, stiffness_n_per_m=float(k), damping_n_s_per_m=float(b),
                hunt_crossley_damping=hunt)


def _frog_truth(substrate: str) -> dict:
    from frog_terrain.substrates import get_substrate

    s = get_substrate(substrate)
    return dict(label=s.name, stiffness_n_per_m=float(s.stiffness_n_per_m),
                damping_n_s_per_m=float('nan'), compliance_m_per_n=s.compliance_m_per_n,
                hunt_crossley_damping=s.hunt_crossley_damping, mu_kinetic=s.mu_kinetic,
                mu_viscous=s.mu_viscous, mu_static=s.mu_static)


def make_bag(path: Path, robot: str, ground: str, duration_s: float, seed: int) -> int:
    """Write one sample bag; return its size in bytes."""
    from legged_terrain.bag import bagio
    from legged_terrain.sources.emulator import samples_from_simulator
    from legged_terrain.sources.telemetry import layout_for

    layout = layout_for(robot)
    truth = _hade_truth(ground) if robot == 'hade' else _frog_truth(ground)
    with bagio.BagWriter(path, compress=True) as writer:
        bagio.add_contract_topics(writer, layout.legs, ground_truth=True)
        first = True
        for sample in samples_from_simulator(robot, duration_s, ground, seed=seed):
            if first:
                bagio.write_ground_truth(writer, sample.stamp_ns, **truth)
                first = False
            bagio.write_sample(writer, sample, layout.joints, layout.legs,
                               commanded=layout.commanded_joints)
    return sum(f.stat().st_size for f in path.iterdir())


GENERIC_LEGS = ('FR', 'FL', 'RR', 'RL')
GENERIC_JOINTS = ('hip', 'thigh', 'calf')
GENERIC_COUNTS_PER_N = 10.0   # the force sensors' scale: 0.1 N per count
GENERIC_TRUTH = 'contacts_truth.csv'


def make_generic_bag(path: Path, duration_s: float, seed: int,
                     surface: str = 'stiff') -> int:
    """Write the generic quadruped's sample bag and its contact truth; return the size, bytes.

    Topics: ``/<leg>/foot_wrench`` (force.z in raw counts, 500 Hz stream of a sensor that
    holds its value for 20 ms, non-zero in-air reading per foot) and ``/joint_states`` (12
    joints ``<leg>_hip_joint``, ``<leg>_thigh_joint``, ``<leg>_calf_joint``: positions and
    velocities, no efforts: ``leg_joint_angles``, the body level and each foot sinking into
    the ``surface``'s Kelvin-Voigt ground, so that the impedance identified from them is its
    k and b); message time from 0 s. The truth CSV lists every contact:
    ``leg,touchdown_s,liftoff_s,tap`` (message time, s; ``tap`` 1 for a short tap).
    """
    import numpy as np

    from hade_impedance.foot_force_traces import SessionConfig, leg_joint_angles, make_session
    from legged_terrain.bag import bagio

    session = make_session(seed, SessionConfig(surface=surface, legs=GENERIC_LEGS,
                                               duration_s=duration_s, rate_hz=500.0,
                                               hold_hz=50.0,
                                               counts_per_n=GENERIC_COUNTS_PER_N))
    names = [f'{leg}_{joint}_joint' for leg in GENERIC_LEGS for joint in GENERIC_JOINTS]
    angles = [leg_joint_angles(session[leg], surface) for leg in GENERIC_LEGS]
    positions = np.concatenate([p for p, _ in angles], axis=1)
    rates = np.concatenate([r for _, r in angles], axis=1)
    times = session[GENERIC_LEGS[0]].t_s
    stamps = [int(round(t * 1e9)) for t in times]
    with bagio.BagWriter(path, compress=True) as writer:
        sensor = [bagio.make_qos(reliable=True, depth=200)]
        writer.add_topic('/joint_states', bagio.CONTRACT_TYPES['joint_states'], sensor)
        for leg in GENERIC_LEGS:
            writer.add_topic(f'/{leg}/foot_wrench', bagio.CONTRACT_TYPES['foot_wrench'], sensor)
        store = writer.typestore
        types = store.types
        joint_state = types['sensor_msgs/msg/JointState']
        wrench_type = types['geometry_msgs/msg/WrenchStamped']
        vector = types['geometry_msgs/msg/Vector3']
        for k, ns in enumerate(stamps):
            stamp = types['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000,
                                                         nanosec=ns % 1_000_000_000)
            for leg in GENERIC_LEGS:
                wrench = wrench_type(
                    header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=f'{leg}_foot'),
                    wrench=types['geometry_msgs/msg/Wrench'](
                        force=vector(x=0.0, y=0.0, z=float(session[leg].counts[k])),
                        torque=vector(x=0.0, y=0.0, z=0.0)))
                writer.write(f'/{leg}/foot_wrench', ns,
                             bytes(store.serialize_cdr(wrench, wrench_type.__msgtype__)))
            states = joint_state(header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=''),
                                 name=names, position=np.round(positions[k], 5),
                                 velocity=np.round(rates[k], 4), effort=np.zeros(0))
            writer.write('/joint_states', ns,
                         bytes(store.serialize_cdr(states, joint_state.__msgtype__)))
    rows = sorted((float(td), leg, float(lo), int(tap)) for leg in GENERIC_LEGS
                  for td, lo, tap in zip(session[leg].touchdown_s, session[leg].liftoff_s,
                                         session[leg].is_tap, strict=True))
    lines = ['leg,touchdown_s,liftoff_s,tap']
    lines += [f'{leg},{td:.4f},{lo:.4f},{tap}' for td, leg, lo, tap in rows]
    (path / GENERIC_TRUTH).write_text('\n'.join(lines) + '\n')
    return sum(f.stat().st_size for f in path.iterdir())


def rewrite_bag(path: Path) -> int:
    """Write the bag at ``path`` again with the current writer, every message kept as it is.

    For a change of the storage layout (e.g. chunk CRCs) without regenerating the data, whose
    simulators may have changed since the bag was made. Returns the new size in bytes.
    """
    import tempfile

    from legged_terrain.bag import bagio

    with tempfile.TemporaryDirectory(dir=path.parent) as folder:
        fresh = Path(folder) / path.name  # the same name: the storage file and metadata hold it
        with bagio.BagReader(path) as reader, bagio.BagWriter(fresh, compress=True) as writer:
            for name, topic in reader.topics.items():
                writer.add_topic(name, topic.msgtype, topic.qos)
            for message in reader.messages():
                writer.write(message.topic, message.timestamp_ns, message.data)
        shutil.rmtree(path)
        fresh.rename(path)
    return sum(f.stat().st_size for f in path.iterdir())


def main(argv=None) -> int:
    """Write every sample bag; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--out', type=Path, default=ROOT / 'bags')
    parser.add_argument('--hade-s', type=float, default=4.5,
                        help='seconds of HADE data per ground (one touchdown and lift-off)')
    parser.add_argument('--frog-s', type=float, default=6.5,
                        help='seconds of FROG-I data per substrate (standing, then steps; '
                             'the first step window closes at 4.7 s)')
    parser.add_argument('--generic-s', type=float, default=12.0,
                        help='seconds of the generic quadruped (standing, then trot)')
    parser.add_argument('--robots', default='hade,frog,generic',
                        help='comma-separated robots whose bags are written')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--force', action='store_true', help='replace existing bags')
    parser.add_argument('--rewrite', action='store_true',
                        help='write the existing bags again, every message kept as it is')
    args = parser.parse_args(argv)
    if args.rewrite:
        for path in sorted(p for p in args.out.iterdir() if (p / 'metadata.yaml').is_file()):
            print(f'{path}  rewritten  {rewrite_bag(path) / 1e6:.2f} MB')
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    robots = [r.strip() for r in args.robots.split(',') if r.strip()]
    unknown = sorted(set(robots) - {'hade', 'frog', 'generic'})
    if unknown:
        print(f'--robots: unknown robot(s) {unknown}: expected hade, frog, generic',
              file=sys.stderr)
        return 2
    jobs = [('hade', g, args.hade_s) for g in HADE_GROUNDS if 'hade' in robots]
    jobs += [('frog', s, args.frog_s) for s in FROG_SUBSTRATES if 'frog' in robots]
    jobs += [('generic', 'quadruped', args.generic_s)] if 'generic' in robots else []
    total = 0
    for robot, ground, duration in jobs:
        path = args.out / f'{robot}_{ground.lower()}'
        if path.exists():
            if not args.force:
                print(f'{path} exists (use --force to replace)', file=sys.stderr)
                return 1
            shutil.rmtree(path)
        if robot == 'generic':
            size = make_generic_bag(path, duration, args.seed)
        else:
            size = make_bag(path, robot, ground, duration, args.seed)

        total += size
        print(f'{path.relative_to(args.out.parent) if args.out.is_relative_to(ROOT) else path}'
              f'  {duration:.1f} s  {size / 1e6:.2f} MB')
    print(f'total {total / 1e6:.2f} MB')
    return 0


if __name__ == '__main__':
    sys.exit(main())
