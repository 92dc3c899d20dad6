"""Controller emulator: stream telemetry frames over UDP as a robot's embedded controller would.

Pure core (no rclpy). The emulator takes any iterable of ``TelemetrySample`` (one per control
tick): from a simulator core through ``samples_from_simulator``, from a recorded bag through
``samples_from_bag``, or a deterministic test pattern from ``pattern_samples``. It frames them
with ``legged_terrain.sources.telemetry.encode_frame`` and sends them to 127.0.0.1 (loopback
only: the emulator is for tests and for trying the driver at the desk), paced on the samples' own
timestamps or as fast as possible.

Command line: ``python -m legged_terrain.sources.emulator --robot hade --port 15600 --duration 5``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
import ipaddress
import itertools
import math
from pathlib import Path
import socket
import sys
import time

import numpy as np

from legged_terrain.sources.telemetry import (
    FROG_LAYOUT,
    HADE_LAYOUT,
    LAYOUTS,
    RobotId,
    RobotLayout,
    TelemetrySample,
    encode_frame,
    layout_for,
)

NS_PER_S = 1_000_000_000


def check_loopback(host: str) -> str:
    """Return ``host`` when it is a loopback address; ValueError otherwise."""
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        raise ValueError(f'host {host!r} must be a numeric loopback address such as '
                         '127.0.0.1') from None
    if not address.is_loopback:
        raise ValueError(f'host {host} is not a loopback address: the emulator only sends to '
                         '127.0.0.1/8 or ::1')
    return host


@dataclass(frozen=True)
class EmulatorStats:
    """What one ``run`` sent: frames, bytes and the wall time it took, s."""

    frames: int
    bytes: int
    wall_s: float


class ControllerEmulator:
    """Send the telemetry of ``layout`` to a driver listening on ``host``:``port``.

    ``rate_factor`` scales the pacing (1 = real time as stamped; 0 = as fast as possible).
    With ``float64`` the frames carry float64 values (flag bit 1: lossless, for tests that
    compare sources exactly); real controllers send float32.
    Sequence numbers start at ``first_sequence`` and wrap at 2**32. Frames leave from
    ``source_host``:``bind_port`` (0 = any port), a loopback address too.
    """

    def __init__(self, layout: RobotLayout, port: int, host: str = '127.0.0.1',
                 rate_factor: float = 1.0, first_sequence: int = 0,
                 source_host: str = '127.0.0.1', bind_port: int = 0,
                 float64: bool = False) -> None:
        if not 0 < port < 65536:
            raise ValueError(f'port must be in 1..65535, got {port}')
        if rate_factor < 0 or not math.isfinite(rate_factor):
            raise ValueError(f'rate_factor must be finite and >= 0, got {rate_factor}')
        self.layout = layout
        self.target = (check_loopback(host), port)
        self.rate_factor = rate_factor
        self.sequence = first_sequence
        self.float64 = float64
        family = socket.AF_INET6 if ':' in host else socket.AF_INET
        self._socket = socket.socket(family, socket.SOCK_DGRAM)
        self._socket.bind((check_loopback(source_host), bind_port))

    @property
    def address(self) -> tuple[str, int]:
        """Return the (host, port) frames are sent from."""
        return self._socket.getsockname()[:2]

    def frame(self, sample: TelemetrySample) -> bytes:
        """Encode ``sample`` with the next sequence number."""
        data = encode_frame(self.layout.robot, self.sequence, sample, self.float64)
        self.sequence = (self.sequence + 1) % (1 << 32)
        return data

    def send_raw(self, data: bytes) -> None:
        """Send one datagram as is (for tests of malformed frames)."""
        self._socket.sendto(data, self.target)

    def run(self, samples: Iterable[TelemetrySample], max_frames: int | None = None,
            should_stop: Callable[[], bool] | None = None) -> EmulatorStats:
        """Send ``samples`` (at most ``max_frames``), paced on their stamps; return stats."""
        frames = 0
        sent = 0
        start_wall = time.perf_counter()
        first_ns: int | None = None
        for sample in samples:
            if max_frames is not None and frames >= max_frames:
                break
            if should_stop is not None and should_stop():
                break
            if first_ns is None:
                first_ns = sample.stamp_ns
            if self.rate_factor > 0:
                due = start_wall + (sample.stamp_ns - first_ns) / NS_PER_S / self.rate_factor
                delay = due - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            data = self.frame(sample)
            self._socket.sendto(data, self.target)
            frames += 1
            sent += len(data)
        return EmulatorStats(frames, sent, time.perf_counter() - start_wall)

    def close(self) -> None:
        """Close the socket."""
        self._socket.close()

    def __enter__(self) -> ControllerEmulator:
        """Return self."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the socket."""
        self.close()


def pattern_samples(layout: RobotLayout, duration_s: float, start_ns: int = 1_000_000_000,
                    float32: bool = True) -> Iterator[TelemetrySample]:
    """Yield a deterministic test pattern (not a simulation): sines and periodic foot loads.

    Each foot is loaded for half of a 0.5 s cycle with a half-sine of 100 N peak, legs staggered.
    With ``float32`` every value is exactly representable in float32, so the same samples give
    bit-identical values whether they travel through a telemetry frame or a bag.
    """
    period_ns = round(NS_PER_S / layout.rate_hz)
    count = int(round(duration_s * layout.rate_hz))
    joints = layout.joint_count
    phases = np.arange(joints, dtype=np.float64)
    cast = (lambda a: a.astype(np.float32).astype(np.float64)) if float32 else (lambda a: a)
    for index in range(count):
        stamp_ns = start_ns + index * period_ns
        t = (stamp_ns - start_ns) / NS_PER_S
        position = 0.3 * np.sin(2 * math.pi * 2.0 * t + phases)
        velocity = 0.3 * 2 * math.pi * 2.0 * np.cos(2 * math.pi * 2.0 * t + phases)
        command = np.full(joints, np.nan)
        index = list(layout.commanded_index)
        command[index] = 0.3 * np.sin(2 * math.pi * 2.0 * t + phases[index] + 0.05)
        current = 1.5 * np.sin(2 * math.pi * 2.0 * t + phases + 0.3)
        force = np.zeros((layout.foot_count, 3))
        for foot in range(layout.foot_count):
            cycle = (t / 0.5 + foot / layout.foot_count) % 1.0
            if cycle < 0.5:
                force[foot, 2] = 100.0 * math.sin(math.pi * cycle / 0.5)
                force[foot, 0] = 0.1 * force[foot, 2]
        yield TelemetrySample(stamp_ns, cast(position), cast(velocity), cast(command),
                              cast(current), cast(force))


def samples_from_bag(path: str | Path, layout: RobotLayout) -> Iterator[TelemetrySample]:
    """Yield one sample per control tick of a bag with the source contract's topics.

    Joins joint_states, joint_commands and every <leg>/foot_wrench on equal header stamps
    (the contract gives every sample of one tick the same stamp); incomplete ticks are skipped.
    A bag without joint_states or joint_commands gives zero joint values and NaN commands.

    Raises:
        ValueError: the bag cannot be read, or lacks a foot_wrench topic of the layout.
    """
    from legged_terrain.bag.bagio import BagReader

    topics = ['joint_states', 'joint_commands'] + [f'{leg}/foot_wrench' for leg in layout.legs]
    wanted = {t.lstrip('/'): t for t in topics}
    pending: dict[int, dict[str, object]] = {}
    with BagReader(path) as reader:
        chosen = [t for t in reader.topics if t.lstrip('/') in wanted]
        present = {t.lstrip('/') for t in chosen}
        missing = [t for t in topics if t.endswith('foot_wrench') and t not in present]
        if missing:
            raise ValueError(f'bag {path} has no {", ".join(missing)} topic')
        for message in reader.messages(topics=chosen, decode=True):
            name = message.topic.lstrip('/')
            stamp = message.decoded.header.stamp
            stamp_ns = int(stamp.sec) * NS_PER_S + int(stamp.nanosec)
            tick = pending.setdefault(stamp_ns, {})
            tick[name] = message.decoded
            if len(tick) == len(chosen):
                del pending[stamp_ns]
                yield _sample_from_tick(stamp_ns, tick, layout)
            # Ticks older than a few periods will never complete.
            if len(pending) > 64:
                del pending[min(pending)]


def _sample_from_tick(stamp_ns: int, tick: dict[str, object],
                      layout: RobotLayout) -> TelemetrySample:
    command = np.full(layout.joint_count, np.nan)
    commands = tick.get('joint_commands')
    if commands is not None:
        order_c = {name: i for i, name in enumerate(commands.name)}
        for j, name in enumerate(layout.joints):
            if name in order_c:
                command[j] = commands.position[order_c[name]]
    states = tick.get('joint_states')
    zeros = np.zeros(layout.joint_count)
    if states is None:
        position, velocity, current = zeros, zeros.copy(), zeros.copy()
    else:
        order_s = {name: i for i, name in enumerate(states.name)}
        index_s = [order_s[j] for j in layout.joints]
        position = np.asarray(states.position, dtype=np.float64)[index_s]
        velocity = np.asarray(states.velocity, dtype=np.float64)[index_s]
        effort = np.asarray(states.effort, dtype=np.float64)
        current = effort[index_s] if effort.size else zeros
    force = np.array([[w.wrench.force.x, w.wrench.force.y, w.wrench.force.z]
                      for w in (tick[f'{leg}/foot_wrench'] for leg in layout.legs)])
    return TelemetrySample(stamp_ns, position, velocity, command, current, force)


SIM_START_NS = {HADE_LAYOUT.name: NS_PER_S, FROG_LAYOUT.name: 0}
"""Message time of each simulator's first tick, ns, as its source node starts."""


def samples_from_simulator(robot: str, duration_s: float, ground: str | None = None,
                           seed: int = 0, start_ns: int | None = None,
                           chunk: int = 500,
                           switches: Sequence[tuple[float, str]] = ()
                           ) -> Iterator[TelemetrySample]:
    """Yield ``duration_s`` of samples from the robot's simulator core, one per control tick.

    ``robot`` (a key of ``telemetry.LAYOUTS``): the HADE layout runs
    ``hade_impedance.simulator.HadeLegSimulator`` on ``ground`` (rigid, box, sand, rocks;
    default rigid); the FROG-I layout runs ``frog_terrain.simulator.FrogSimulator`` on
    one substrate (ESBR, PS1..PS4; default ESBR), and with ``switches``, (time s, substrate)
    pairs in increasing time, walks onto each substrate at its time (a robot crossing ground).
    Stamps are ``start_ns`` (default ``SIM_START_NS[robot]``, as the simulator node) + tick
    period.

    Raises:
        ValueError: unknown robot, ground or substrate, switches for HADE or out of order, or
            the simulator core is not installed.
    """
    layout = layout_for(robot)
    if start_ns is None:
        start_ns = SIM_START_NS[robot]
    period_ns = round(NS_PER_S / layout.rate_hz)
    total = int(round(duration_s * layout.rate_hz))
    if switches and layout.robot != RobotId.FROG:
        raise ValueError('ground switches are for the FROG-I simulator only')
    switch_ticks = [(int(round(t * layout.rate_hz)), name) for t, name in switches]
    if any(b[0] <= a[0] for a, b in itertools.pairwise(switch_ticks)) or any(
            t < 0 for t, _ in switch_ticks):
        raise ValueError(f'switch times must be >= 0 and increasing, got {list(switches)}')
    try:
        if layout.robot == RobotId.HADE:
            from hade_impedance.simulator import HadeLegSimulator

            hade = HadeLegSimulator(ground or 'rigid', seed=seed)
        else:
            from frog_terrain.simulator import FrogSimulator
            from frog_terrain.substrates import get_substrate

            frog = FrogSimulator([ground or 'ESBR'], seed=seed)
            for _, name in switch_ticks:
                get_substrate(name)  # an unknown name fails now, not halfway through
    except ImportError as error:
        raise ValueError(f'the {robot} simulator core is not available: {error}') from None
    tick = 0
    while tick < total:
        n = min(chunk, total - tick)
        while switch_ticks and switch_ticks[0][0] <= tick:
            frog.set_substrates([switch_ticks.pop(0)[1]])
        if switch_ticks:
            n = min(n, switch_ticks[0][0] - tick)
        if layout.robot == RobotId.HADE:
            out = hade.run(n)
            for i in range(n):
                force = np.zeros((1, 3))
                force[0, 2] = out.force[i]
                yield TelemetrySample(start_ns + (tick + i) * period_ns, out.position[i].copy(),
                                      out.velocity[i].copy(), out.command[i].copy(),
                                      out.effort[i].copy(), force)
        else:
            out = frog.run(n)
            for i in range(n):
                force = np.zeros((4, 3))
                force[:, 2] = out.force_n[i, 0]
                yield TelemetrySample(start_ns + (tick + i) * period_ns,
                                      out.position_rad[i, 0].copy(),
                                      out.velocity_rad_s[i, 0].copy(),
                                      out.command_rad[i, 0].copy(), out.current_a[i, 0].copy(),
                                      force)
        tick += n


def main(argv: Sequence[str] | None = None) -> int:
    """Stream frames to a hardware_driver on loopback; return the exit status."""
    parser = argparse.ArgumentParser(prog='python -m legged_terrain.sources.emulator',
                                     description=__doc__.split('\n', 1)[0])
    parser.add_argument('--robot', choices=sorted(LAYOUTS), default=HADE_LAYOUT.name)
    parser.add_argument('--port', type=int, default=15600, help='driver port on 127.0.0.1')
    parser.add_argument('--duration', type=float, default=10.0, help='seconds of telemetry')
    parser.add_argument('--rate-factor', type=float, default=1.0,
                        help='pacing factor (1 = real time, 0 = as fast as possible)')
    parser.add_argument('--source', default='simulator',
                        help="'simulator', 'pattern', or the path of a bag to stream")
    parser.add_argument('--ground', default=None,
                        help='simulator ground (HADE: rigid, box, sand, rocks; FROG-I: ESBR, '
                             'PS1..PS4)')
    parser.add_argument('--seed', type=int, default=0, help='simulator seed')
    args = parser.parse_args(argv)
    layout = layout_for(args.robot)
    try:
        if args.source == 'pattern':
            samples: Iterable[TelemetrySample] = pattern_samples(layout, args.duration)
        elif args.source == 'simulator':
            samples = samples_from_simulator(args.robot, args.duration, args.ground, args.seed)
        else:
            samples = samples_from_bag(args.source, layout)
        with ControllerEmulator(layout, args.port, rate_factor=args.rate_factor) as emulator:
            stats = emulator.run(samples)
    except (ValueError, OSError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    print(f'sent {stats.frames} frames ({stats.bytes} bytes) in {stats.wall_s:.2f} s')
    return 0


__all__ = ['ControllerEmulator', 'EmulatorStats', 'SIM_START_NS', 'check_loopback', 'main',
           'pattern_samples',
           'samples_from_bag', 'samples_from_simulator']

if __name__ == '__main__':
    sys.exit(main())
