#!/usr/bin/env python3
"""Two hosts on one machine: the robot and the planner in two network namespaces.

The robot side (a small node that publishes ``terrain/estimate`` as the substrate classifier
does: ``legged_terrain.ros.qos.LATCHED``, RELIABLE + TRANSIENT_LOCAL + depth 1) runs in one
network namespace, the planner (a subscriber with the same QoS) in another; they are joined
through a switch (a bridge in a third namespace, one veth pair to each host), with TEST-NET-1
addresses (192.0.2.1/24 robot, 192.0.2.2/24 planner) that exist only there. DDS discovery goes
over it (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, multicast), and Fast DDS is held to UDPv4
(FASTDDS_BUILTIN_TRANSPORTS): its shared-memory transport would otherwise carry the data between
the namespaces past the network, since they share /dev/shm.

What it checks, in this order (each with a time limit):

1. late join: the planner starts after the robot has published estimate 1 and gets it;
2. link loss: the link is cut (the switch taken down) and the robot publishes estimate 2 while
   it is cut; a second planner, the joiner, starts during the cut; after ``--outage-s`` (5 s)
   the link is restored; the planner and the joiner get estimate 2, only after the restore (so
   the data went over the network), and the joiner gets estimate 2 only (the latched state,
   not a stale one).

The outage is in the network between the hosts, whose interfaces keep their carrier: so a
network fails between two machines (a switch, a radio link). A cut taken at a host's own
interface (``ip link set ... down`` on the veth) left a planner started during the cut without
the interface, and Fast DDS never discovered the robot over it once it came back.

Discovery: subnet multicast (``--discovery multicast``, default), or with ROS_STATIC_PEERS
(each side's address) besides (``--discovery static``). ``--no-joiner`` leaves the joiner out.

Usage (root, ``ip`` from iproute2; after ``source env.sh``)::

    python scripts/two_hosts.py [--discovery static|multicast] [--outage-s 5] [--timeout-s 30]
        [--prefix NAME] [--no-joiner] [--json]

It prints what happened and the delays, exits 0 when every check passed, 1 when one failed,
and 3 (one line on stderr) when the namespaces cannot be created (not root, no ``ip``, no
network namespaces in this container). The namespaces and the veth pairs are always removed
at the end, also on Ctrl-C or SIGTERM. ``robot`` and ``planner`` are its own modes inside the
namespaces.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time

ROBOT_ADDRESS = '192.0.2.1'
PLANNER_ADDRESS = '192.0.2.2'
PREFIX_LENGTH = 24
MULTICAST_ROUTE = '224.0.0.0/4'
CANNOT_CREATE = 3


# ---------------------------------------------------------------- inside the namespaces

def run_robot() -> int:
    """Publish terrain estimates (latched); one at start, one more per 'publish' on stdin."""
    from legged_terrain_msgs.msg import TerrainEstimate
    import rclpy

    from legged_terrain.ros import qos

    rclpy.init()
    node = rclpy.create_node('two_hosts_robot')
    publisher = node.create_publisher(TerrainEstimate, 'terrain/estimate', qos.LATCHED)
    labels = ('ESBR', 'PS1', 'PS2', 'PS3', 'PS4')

    def publish(index: int) -> None:
        estimate = TerrainEstimate()
        estimate.header.stamp = node.get_clock().now().to_msg()
        estimate.label = labels[index % len(labels)]
        estimate.status = TerrainEstimate.STATUS_OK
        estimate.confidence = 1.0
        estimate.class_names = list(labels)
        estimate.class_scores = [1.0 if name == estimate.label else 0.0 for name in labels]
        estimate.leg = 'rf'
        estimate.step_index = index
        estimate.stiffness_n_per_m = 3000.0
        estimate.damping_n_s_per_m = 50.0
        publisher.publish(estimate)
        print(json.dumps({'event': 'published', 'index': index, 't': time.monotonic()}),
              flush=True)

    published = [1]
    publish(1)

    def on_line(line: str) -> None:
        if line.strip() == 'publish':
            published[0] += 1
            publish(published[0])

    return _spin_until_stdin_closes(node, on_line)


def run_planner() -> int:
    """Subscribe terrain/estimate (latched) and print one JSON line per estimate received."""
    from legged_terrain_msgs.msg import TerrainEstimate
    import rclpy

    from legged_terrain.ros import qos

    rclpy.init()
    node = rclpy.create_node('two_hosts_planner')

    def received(estimate: TerrainEstimate) -> None:
        print(json.dumps({'event': 'estimate', 'index': int(estimate.step_index),
                          'label': estimate.label, 't': time.monotonic()}), flush=True)

    node.create_subscription(TerrainEstimate, 'terrain/estimate', received, qos.LATCHED)
    print(json.dumps({'event': 'started', 't': time.monotonic()}), flush=True)

    return _spin_until_stdin_closes(node, lambda line: None)


def _spin_until_stdin_closes(node, on_line) -> int:
    """Spin ``node`` while a thread hands each stdin line to ``on_line``; stdin closed ends it."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    def read_commands() -> None:
        for line in sys.stdin:
            on_line(line)
        rclpy.try_shutdown()  # stdin closed: the run is over

    threading.Thread(target=read_commands, daemon=True).start()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# ---------------------------------------------------------------- the two hosts

class Hosts:
    """Two network namespaces ``<prefix>_robot`` and ``<prefix>_planner`` joined by a switch.

    The switch is a bridge in a third namespace, ``<prefix>_link``, with a veth pair to each
    host. Cutting the link takes the bridge down: the hosts' interfaces keep their carrier, as
    when the network between two machines fails (a switch, a radio link) rather than a cable at
    a host; a participant that starts during the outage then has its interface to discover on.
    """

    def __init__(self, prefix: str) -> None:
        self.robot_ns, self.planner_ns = f'{prefix}_robot', f'{prefix}_planner'
        self.link_ns = f'{prefix}_link'
        self.robot_if, self.planner_if = f'{prefix}r', f'{prefix}p'  # <= 15 characters
        self.bridge = f'{prefix}b'

    def create(self) -> None:
        """Create the namespaces, the switch, its veth pairs, addresses, routes; raise OSError."""
        for ns in (self.robot_ns, self.planner_ns, self.link_ns):
            ip('netns', 'add', ns)
        ip('-n', self.link_ns, 'link', 'add', self.bridge, 'type', 'bridge')
        for ns, interface, address in ((self.robot_ns, self.robot_if, ROBOT_ADDRESS),
                                       (self.planner_ns, self.planner_if, PLANNER_ADDRESS)):
            port = f'{interface}s'
            ip('-n', self.link_ns, 'link', 'add', port, 'type', 'veth', 'peer', 'name',
               interface, 'netns', ns)
            ip('-n', self.link_ns, 'link', 'set', port, 'master', self.bridge)
            ip('-n', self.link_ns, 'link', 'set', port, 'up')
            ip('-n', ns, 'link', 'set', 'lo', 'up')
            ip('-n', ns, 'addr', 'add', f'{address}/{PREFIX_LENGTH}', 'dev', interface)
            ip('-n', ns, 'link', 'set', interface, 'up')
            self._multicast_route(ns, interface)
        ip('-n', self.link_ns, 'link', 'set', self.bridge, 'up')

    @staticmethod
    def _multicast_route(ns: str, interface: str) -> None:
        # No default route in the namespaces: DDS discovery multicast needs one of its own.
        ip('-n', ns, 'route', 'replace', MULTICAST_ROUTE, 'dev', interface)

    def cut(self) -> None:
        """Take the switch down: nothing passes between the hosts, whose links stay up."""
        ip('-n', self.link_ns, 'link', 'set', self.bridge, 'down')

    def restore(self) -> None:
        """Bring the switch up again."""
        ip('-n', self.link_ns, 'link', 'set', self.bridge, 'up')

    def remove(self) -> None:
        """Delete the namespaces (and so the veth pairs); quiet about what is already gone."""
        for ns in (self.robot_ns, self.planner_ns, self.link_ns):
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True, check=False)


def ip(*args: str) -> None:
    """Run ``ip ARGS``; raise OSError with its message when it fails."""
    result = subprocess.run(['ip', *args], capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise OSError(f'ip {" ".join(args)}: {result.stderr.strip() or result.returncode}')


class Child:
    """A process of this script in a namespace, its JSON lines collected by a thread."""

    def __init__(self, ns: str, mode: str, env: dict[str, str], name: str = '') -> None:
        self.name = name or mode
        self.process = subprocess.Popen(
            ['ip', 'netns', 'exec', ns, sys.executable, os.path.abspath(__file__), mode],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env=env)
        self.events: queue.Queue[dict] = queue.Queue()
        self.seen: list[dict] = []
        self.errors: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=self._read_errors, daemon=True).start()

    def _read(self) -> None:
        for line in self.process.stdout:
            try:
                self.events.put(json.loads(line))
            except ValueError:
                self.errors.append(line.rstrip())

    def _read_errors(self) -> None:
        for line in self.process.stderr:
            self.errors.append(line.rstrip())

    def wait_for(self, event: str, timeout_s: float, index: int | None = None) -> dict | None:
        """Return the first event named ``event`` (with ``index``), None after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while True:
            for seen in self.seen:
                if seen['event'] == event and (index is None or seen.get('index') == index):
                    return seen
            left = deadline - time.monotonic()
            if left <= 0 or self.process.poll() is not None and self.events.empty():
                return None
            try:
                self.seen.append(self.events.get(timeout=min(left, 0.2)))
            except queue.Empty:
                continue

    def send(self, line: str) -> None:
        """Write one command line to the process."""
        self.process.stdin.write(line + '\n')
        self.process.stdin.flush()

    def stop(self) -> None:
        """End the process: close its stdin (it shuts down), then SIGINT, then SIGKILL.

        ``ip netns exec`` executes the command in its own place, so the signals reach Python.
        """
        try:
            self.process.stdin.close()
        except OSError:
            pass
        for signum in (None, signal.SIGINT, signal.SIGKILL):
            if signum is not None and self.process.poll() is None:
                self.process.send_signal(signum)
            try:
                self.process.wait(timeout=5.0)
                return
            except subprocess.TimeoutExpired:
                continue


def dds_environment(static_peers: bool) -> dict[str, str]:
    """Return the environment of the two sides: one domain, subnet discovery, UDPv4 only."""
    env = dict(os.environ)
    if 'ROS_DOMAIN_ID' not in env:
        sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        from legged_terrain.ros.domain import claim_domain_id

        claim_domain_id()
        env['ROS_DOMAIN_ID'] = os.environ['ROS_DOMAIN_ID']
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    env.pop('ROS_STATIC_PEERS', None)
    if static_peers:
        env['ROS_STATIC_PEERS'] = f'{ROBOT_ADDRESS};{PLANNER_ADDRESS}'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env['PYTHONUNBUFFERED'] = '1'
    return env


def check_two_hosts(prefix: str, outage_s: float, timeout_s: float,
                    static_peers: bool = False, with_joiner: bool = True) -> dict[str, object]:
    """Run both checks (module docstring); return the report, ``ok`` True when all passed.

    Raises OSError when the namespaces cannot be created (after removing what was made).
    """
    hosts = Hosts(prefix)
    children: list[Child] = []
    report: dict[str, object] = {'ok': False, 'robot': ROBOT_ADDRESS,
                                 'planner': PLANNER_ADDRESS, 'outage_s': outage_s,
                                 'discovery': 'static' if static_peers else 'multicast'}
    try:
        hosts.create()
        env = dds_environment(static_peers)
        report['domain_id'] = int(env['ROS_DOMAIN_ID'])
        robot = Child(hosts.robot_ns, 'robot', env)
        children.append(robot)
        first = robot.wait_for('published', timeout_s, index=1)
        if first is None:
            report['failure'] = 'the robot never published estimate 1'
            return report
        planner = Child(hosts.planner_ns, 'planner', env)
        children.append(planner)
        got = planner.wait_for('estimate', timeout_s, index=1)
        if got is None:
            report['failure'] = 'the late planner never got estimate 1 across the link'
            return report
        report['late_join_s'] = round(got['t'] - first['t'], 3)

        hosts.cut()
        cut_t = time.monotonic()
        robot.send('publish')
        second = robot.wait_for('published', timeout_s, index=2)
        if second is None:
            report['failure'] = 'the robot never published estimate 2'
            return report
        late = [('planner', planner)]
        if with_joiner:
            joiner = Child(hosts.planner_ns, 'planner', env, 'joiner')  # while the link is cut
            children.append(joiner)
            late.append(('joiner', joiner))
        time.sleep(max(0.0, outage_s - (time.monotonic() - cut_t)))
        early = planner.wait_for('estimate', 0.0, index=2)
        hosts.restore()
        restore_t = time.monotonic()
        report['cut_s'] = round(restore_t - cut_t, 3)
        if early is not None:
            report['failure'] = 'estimate 2 arrived while the link was cut: not over the pair'
            return report
        for name, child in late:
            got = child.wait_for('estimate', timeout_s, index=2)
            if got is None:
                report['failure'] = f'the {name} never got estimate 2 after the link came back'
                return report
            report[f'{name}_after_restore_s'] = round(got['t'] - restore_t, 3)
        if with_joiner:
            report['joiner_indexes'] = [e['index'] for e in joiner.seen
                                        if e['event'] == 'estimate']
            if report['joiner_indexes'] != [2]:
                report['failure'] = 'the planner that joined during the cut got an old estimate'
                return report
        report['ok'] = True
        return report
    finally:
        for child in children:
            child.stop()
        if not report['ok']:
            report['stderr'] = {child.name: child.errors[-5:] for child in children}
        hosts.remove()


def _terminate(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)  # unwinds through check_two_hosts' finally


def main(argv: list[str] | None = None) -> int:
    """Run the check (or a side of it, ``robot`` / ``planner``); return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('mode', nargs='?', choices=('check', 'robot', 'planner'),
                        default='check')
    parser.add_argument('--no-joiner', action='store_true',
                        help='no second planner that starts while the link is cut')
    parser.add_argument('--discovery', choices=('static', 'multicast'), default='multicast',
                        help='static peers and multicast, or multicast alone')
    parser.add_argument('--outage-s', type=float, default=5.0, help='link cut, s')
    parser.add_argument('--timeout-s', type=float, default=30.0, help='limit per wait, s')
    parser.add_argument('--prefix', default=f'lt{os.getpid() % 100000}',
                        help='name prefix of the namespaces and interfaces (<= 12 characters)')
    parser.add_argument('--json', action='store_true', help='print the report as JSON')
    args = parser.parse_args(argv)
    if args.mode == 'robot':
        return run_robot()
    if args.mode == 'planner':
        return run_planner()
    if len(args.prefix) > 12 or not args.prefix.isalnum():
        parser.error('--prefix must be at most 12 letters and digits')
    if not 0.0 <= args.outage_s <= 60.0 or not 0.0 < args.timeout_s <= 300.0:
        parser.error('--outage-s must be in 0..60 s and --timeout-s in (0, 300] s')
    if shutil.which('ip') is None:
        print('two_hosts: cannot create network namespaces: no `ip` command (iproute2)',
              file=sys.stderr)
        return CANNOT_CREATE
    if os.geteuid() != 0:
        print('two_hosts: cannot create network namespaces: not root', file=sys.stderr)
        return CANNOT_CREATE
    signal.signal(signal.SIGTERM, _terminate)
    try:
        report = check_two_hosts(args.prefix, args.outage_s, args.timeout_s,
                                 args.discovery == 'static', not args.no_joiner)
    except OSError as error:
        print(f'two_hosts: cannot create network namespaces: {error}', file=sys.stderr)
        return CANNOT_CREATE
    if args.json:
        print(json.dumps(report))
    else:
        print(f"robot {report['robot']} and planner {report['planner']} in two network "
              f"namespaces, ROS domain {report.get('domain_id')}, {report['discovery']} "
              'discovery')
        for key in ('late_join_s', 'cut_s', 'planner_after_restore_s',
                    'joiner_after_restore_s'):
            if key in report:
                print(f'  {key}: {report[key]}')
        print('all checks passed' if report['ok'] else f"FAILED: {report.get('failure')}")
        if not report['ok']:
            print(json.dumps(report.get('stderr'), indent=1))
    return 0 if report['ok'] else 1


if __name__ == '__main__':
    sys.exit(main())
