"""``legged-terrain demo``: the whole graph on the embedded default, the two simulators.

The graph's real nodes (``legged_terrain.graph``: contact detector, impedance estimator, feature
extractor, substrate classifier, gait adapter) run in this process on an in-process bus
(``legged_terrain.offline.bus``), fed by the simulator nodes, as fast as the machine allows and
deterministically: every computation is on message time, so the results are those the graph
gives live over DDS at real time (``terrain_graph``, the launch file).

1. The HADE leg (seed 000): the protocol of Sec. 4 on each of the four grounds of the realistic
   world (``--hade-world ideal``: the linear chain); per contact the
   identified k and b, and the leg stiffness set-point that keeps the total leg-ground stiffness
   at the target.
2. FROG-I (seed 001): the crawl gait on each of the five substrates; per step the classified
   substrate and the adapted gait, per contact the identified impedance.
3. A summary against the simulators' ground truth.

With both robots (the default) the FROG-I half runs in a second process at the same time, and
its lines follow the HADE leg's.
"""

import argparse
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
import itertools
import math
import statistics
import sys
import time
from typing import Any

GROUNDS = ('rigid', 'box', 'sand', 'rocks')
SUBSTRATES = ('ESBR', 'PS1', 'PS2', 'PS3', 'PS4')


@dataclass
class _Record:
    """What the monitor saw of the graph's outputs."""

    impedance: list[tuple[str, Any]] = field(default_factory=list)   # (ground, msg)
    terrain: list[tuple[str, Any]] = field(default_factory=list)     # (substrate, msg)
    gait: list[Any] = field(default_factory=list)
    messages: int = 0
    walks: list[Any] = field(default_factory=list)  # FROG-I walks (live_training.Walk)
    frog_windows: list[tuple[int, float, str, str]] = field(default_factory=list)
    # (walk, touchdown s from the walk's start, truth or '' across a change, label published)
    frog_impedance: list[tuple[str, Any]] = field(default_factory=list)
    # (truth or '' across a change, the estimator's last message of a FROG-I contact)
    hade_steps: dict[str, tuple[float, tuple]] = field(default_factory=dict)
    # ground -> (message time of the simulator's start, its realistic world's step draws)


def _deg(rad: float) -> float:
    return math.degrees(rad)


def _gait_text(gait: Any) -> str:
    if gait is None:
        return 'gait: none yet'
    mode = 'adapted' if gait.mode == gait.MODE_ADAPTED else 'SAFE DEFAULT'
    legs = ', '.join(f'{leg} {k:.0f}' for leg, k in zip(gait.legs, gait.leg_stiffness_n_per_m,
                                                          strict=True))
    if math.isnan(gait.touchdown_angle_rad):  # no gait profile (gait.profile: none)
        return f'gait ({mode}, {gait.substrate}): leg stiffness set-point {legs} N/m'
    return (f'gait ({mode}, {gait.substrate}): touchdown {_deg(gait.touchdown_angle_rad):.1f} '
            f'deg, hip {_deg(gait.hip_initial_angle_rad):.1f} deg, knee '
            f'{_deg(gait.knee_initial_angle_rad):.1f} deg, lift {gait.lift_height_m * 1000:.0f} '
            f'mm; leg stiffness set-point {legs} N/m')


def _stamp_s(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _run_hade(args: argparse.Namespace, context: Any, record: _Record, out,
              robot: Any) -> None:
    from hade_impedance.simulator import LegConfig
    from legged_terrain import graph
    from legged_terrain.offline.bus import InProcessBus

    state = {'ground': None, 'gait': None}
    duration_s = args.hade_experiments * LegConfig().protocol_duration_s

    def on_publish(published) -> None:
        record.messages += 1
        message = published.message
        if published.topic.endswith('/impedance') and message.status != 0:
            record.impedance.append((state['ground'], message))
            if message.status == message.STATUS_FINAL:
                conv = (f'converged in {message.convergence_time_s:.3f} s' if message.converged
                        else 'not converged')
                print(f'  [hade] {state["ground"]:<6} contact {message.step_index:>2}  '
                      f'{_stamp_s(message.touchdown_stamp):6.2f} s + '
                      f'{message.contact_duration_s:.2f} s  k = '
                      f'{message.stiffness_n_per_m:7.1f} +/- {message.stiffness_std_n_per_m:5.1f}'
                      f' N/m  b = {message.damping_n_s_per_m:7.2f} N s/m  {conv}', file=out)
            else:
                print(f'  [hade] {state["ground"]:<6} contact {message.step_index:>2}  '
                      f'rejected: {message.reason}', file=out)
        elif published.topic == '/gait/parameters':
            record.gait.append(message)
            state['gait'] = message

    bus = InProcessBus(on_publish=on_publish)
    with bus.capturing():
        gait = graph.build_node(robot, 'gait_adapter', context=context)
    bus.attach(gait)
    start_s = 1.0
    for index, ground in enumerate(args.grounds):
        state['ground'] = ground
        nodes = graph.build_processing(robot, context=context,
                                       only=('contact_detector', 'impedance_estimator'))
        simulator = graph.build_node(robot, 'hade_simulator', context=context, overrides={
            'ground': ground, 'seed': args.seed + index, 'start_time_s': start_s,
            'duration_s': duration_s, 'publish_clock': False, 'world': args.hade_world})
        for node in nodes + [simulator]:
            bus.attach(node)
        print(f'[hade] ground {ground}: {args.hade_experiments} experiment(s) of Sec. 4 on the '
              f'{args.hade_world} world ({duration_s:.1f} s from {start_s:.1f} s)', file=out)
        before = len(record.gait)
        while not simulator.finished:
            simulator.publish_ticks(200)
        record.hade_steps[ground] = (start_s, tuple(simulator.sim.steps)
                                     if hasattr(simulator.sim, 'steps') else ())
        if len(record.gait) > before:
            print(f'  [hade] {_gait_text(record.gait[-1])}', file=out)
        for node in nodes + [simulator]:
            bus.detach(node)
        graph.destroy([simulator] + nodes)
        start_s += duration_s + 0.5
    gait.destroy_node()


def _run_frog(args: argparse.Namespace, context: Any, record: _Record, out,
              robot: Any) -> None:
    from rclpy.parameter import Parameter

    from frog_terrain.live_training import demo_walks
    from legged_terrain import graph
    from legged_terrain.offline.bus import InProcessBus

    # Fresh walks as the live graph runs them: each walk is a new simulated robot (and contact
    # detector and feature extractor) that stands, walks on its first substrate and is switched
    # mid-walk by the simulator's 'substrate' parameter; over the walks every ordered pair of
    # substrates is one change. The classifier and the gait adapter live on; message time runs.
    walks = demo_walks(args.substrates, args.frog_duration_s)
    record.walks = walks
    state: dict[str, Any] = {'walk': 0, 'start_s': 0.0, 'window_s': 2.2, 'gait_text': ''}

    def on_publish(published) -> None:
        record.messages += 1
        if published.topic == '/terrain/estimate':
            message = published.message
            if message.status == message.STATUS_UNKNOWN and not message.leg:
                return  # the classifier's initial 'unknown': no step classified yet
            walk = walks[state['walk']]
            touchdown_s = _stamp_s(message.header.stamp) - state['window_s'] - state['start_s']
            truth = walk.label_of(touchdown_s, touchdown_s + state['window_s'])
            record.frog_windows.append((state['walk'], touchdown_s, truth, message.label))
            if not truth:
                print(f'  [frog] ----  step {message.step_index:>3} ({message.leg})  '
                      f'estimate {message.label:<7} confidence {message.confidence:.2f}  '
                      '(window spans a change of substrate: not scored)', file=out)
                return
            record.terrain.append((truth, message))
            mark = 'ok' if message.label == truth else f'MISSED (truth {truth})'
            print(f'  [frog] {truth:<4}  step {message.step_index:>3} ({message.leg})  '
                  f'estimate {message.label:<7} confidence {message.confidence:.2f}  {mark}',
                  file=out)
        elif published.topic == '/gait/parameters':
            record.gait.append(published.message)
            text = _gait_text(published.message)
            if record.terrain and text != state.get('gait_text'):  # each change, once
                print(f'         {text}', file=out)
                state['gait_text'] = text
        elif published.topic.endswith('/impedance') and published.message.status != 0:
            message = published.message  # a contact's last estimate (not IDENTIFYING)
            touchdown_s = _stamp_s(message.touchdown_stamp) - state['start_s']
            truth = walks[state['walk']].label_of(touchdown_s,
                                                  touchdown_s + message.contact_duration_s)
            record.frog_impedance.append((truth, message))

    bus = InProcessBus(on_publish=on_publish)
    with bus.capturing():
        lasting = graph.build_processing(robot, context=context,
                                         only=('substrate_classifier', 'gait_adapter'))
    for node in lasting:
        bus.attach(node)
    start_s = 0.0
    for index, walk in enumerate(walks):
        first = walk.segments[0][0]
        with bus.capturing():
            nodes = graph.build_processing(robot, context=context, only=(
                'contact_detector', 'impedance_estimator', 'feature_extractor'))
            simulator = graph.build_node(robot, 'frog_simulator', context=context, overrides={
                'seed': args.seed + index, 'publish_clock': False, 'substrate': first,
                'start_time_s': start_s})
        extractor = next(n for n in nodes if n.has_parameter('window_s'))
        state.update(walk=index, start_s=start_s,
                     window_s=float(extractor.get_parameter('window_s').value))
        for node in nodes + [simulator]:
            bus.attach(node)
        rate = simulator.sim.config.sample_rate_hz
        print(f'[frog] walk {index + 1}: ' + ' -> '.join(
            f'{name} from {t:.1f} s' for name, t in walk.segments) + f' (of {walk.duration_s:.0f}'
            f' s, from message time {start_s:.1f} s)', file=out)
        cuts = [int(round(t * rate)) for _, t in walk.segments[1:]]
        done = 0
        for segment, cut in enumerate(cuts + [int(round(walk.duration_s * rate))]):
            while done < cut:
                done += simulator.publish_ticks(min(250, cut - done))
            if segment < len(cuts):
                simulator.set_parameters([Parameter('substrate', Parameter.Type.STRING,
                                                    walk.segments[segment + 1][0])])
        for node in nodes + [simulator]:
            bus.detach(node)
        graph.destroy(nodes + [simulator])
        start_s += walk.duration_s + 1.0
    graph.destroy(lasting)


def _hade_references(args: argparse.Namespace, record: _Record, ground: str, index: int,
                     finals: list) -> tuple[float, float]:
    """Return the paper's truth and the world's small-signal stiffness under the contacts, N/m.

    In the realistic world the world's stiffness is measured under each FINAL contact, on the
    step it stood on (``small_signal_impedance(step=)``), and averaged over them; in the ideal
    world it is the chain's theoretical stiffness (NaN on sand and rocks).
    """
    from hade_impedance.simulator import paper_truth, small_signal_impedance, step_at

    world = getattr(args, 'hade_world', 'realistic')
    if world == 'ideal' and ground in ('sand', 'rocks'):
        return paper_truth(ground), math.nan
    seed = args.seed + index
    start_s, steps = record.hade_steps.get(ground, (0.0, ()))
    if not steps:
        return paper_truth(ground), small_signal_impedance(ground, world, seed=seed).stiffness
    ks = []
    for message in finals:
        t = _stamp_s(message.touchdown_stamp) - start_s
        ks.append(small_signal_impedance(ground, world, seed=seed,
                                         step=step_at(steps, t)).stiffness)
    return paper_truth(ground), sum(ks) / len(ks)


def frog_scores(record: '_Record') -> dict[str, object]:
    """Return the FROG-I figures of the demo (``live_training.live_scores``)."""
    from frog_terrain.live_training import live_scores
    rows = record.frog_windows
    scores = live_scores(record.walks, [r[0] for r in rows], [r[1] for r in rows],
                         [r[2] for r in rows], [r[3] for r in rows])
    return {key: scores[key] for key in ('per_substrate', 'mean_accuracy', 'switch_windows')}


def _summary(args: argparse.Namespace, record: _Record, out) -> int:
    robots = ' and '.join(name for name, seen in (('HADE leg', record.impedance),
                                                  ('FROG-I', record.terrain)) if seen)
    print(f'\nSummary against ground truth ({robots or "no estimate"})', file=out)
    if record.impedance:
        print('  HADE leg: combined ground-robot stiffness per ground (FINAL estimates, '
              f'{getattr(args, "hade_world", "realistic")} world); truth as the paper defines '
              "it (the manufacturer's springs), world: the simulated run's small-signal "
              'stiffness under the same contacts', file=out)
        print(f'    {"ground":<7}{"contacts":>9}{"k mean N/m":>12}{"k std":>8}'
              f'{"truth":>8}{"error":>9}{"world":>8}{"error":>9}{"b mean N s/m":>14}'
              f'{"converged in":>14}', file=out)
        by_ground: dict[str, list] = defaultdict(list)
        for ground, message in record.impedance:
            if message.status == message.STATUS_FINAL:
                by_ground[ground].append(message)
        for index, ground in enumerate(args.grounds):
            finals = by_ground.get(ground, [])
            if not finals:
                print(f'    {ground:<7}{0:>9}  no final estimate', file=out)
                continue
            ks = [m.stiffness_n_per_m for m in finals]
            bs = [m.damping_n_s_per_m for m in finals]
            mean_k = sum(ks) / len(ks)
            std_k = math.sqrt(sum((k - mean_k) ** 2 for k in ks) / max(len(ks) - 1, 1))
            cells = []
            for reference in _hade_references(args, record, ground, index, finals):
                if math.isfinite(reference):
                    error = 100 * (mean_k - reference) / reference
                    cells.append(f'{reference:8.0f}{error:+8.2f}%')
                else:
                    cells.append(f'{"-":>8}{"-":>9}')
            conv = [m.convergence_time_s for m in finals if m.converged]
            conv_text = f'{max(conv):.3f} s max' if conv else 'never'
            print(f'    {ground:<7}{len(finals):>9}{mean_k:12.1f}{std_k:8.1f}{"".join(cells)}'
                  f'{sum(bs) / len(bs):14.2f}{conv_text:>14}', file=out)
    status = 0
    if record.terrain:
        scores = frog_scores(record)
        print('  FROG-I: substrate classified per window of fresh walks (first windows and '
              'changes of substrate mid-walk included)', file=out)
        per_class: dict[str, list[bool]] = defaultdict(list)
        for truth, message in record.terrain:
            per_class[truth].append(message.label == truth)
        for substrate in args.substrates:
            hits = per_class.get(substrate, [])
            recall = sum(hits) / len(hits) if hits else float('nan')
            print(f'    {substrate:<5} {sum(hits):>3} of {len(hits):>3} steps right  '
                  f'({100 * recall:5.1f} %)', file=out)
        if math.isfinite(scores['mean_accuracy']):
            print(f'    mean accuracy over the substrates: {100 * scores["mean_accuracy"]:.1f} %',
                  file=out)
        ranks = scores['switch_windows']
        if ranks:
            seen = [r for r in ranks.values() if r is not None]
            print(f'    changes of substrate: {len(ranks)}; recognised at window '
                  + ', '.join(f'{pair} {r if r is not None else "never"}'
                              for pair, r in ranks.items()), file=out)
            print(f'    recognised within 2 windows: {sum(1 for r in seen if r <= 2)} of '
                  f'{len(ranks)}', file=out)
    if record.frog_impedance:
        _frog_impedance_summary(args, record, out)
    if record.gait:
        last = record.gait[-1]
        print(f'  last gait parameters: {_gait_text(last)}', file=out)
    if not record.impedance and not record.terrain:
        print('  nothing was estimated', file=out)
        status = 1
    return status


def _frog_impedance_summary(args: argparse.Namespace, record: _Record, out) -> None:
    """Print the impedance the graph identified on FROG-I's steps, per substrate."""
    from frog_terrain.substrates import SUBSTRATES

    print('  FROG-I: impedance identified per contact by the impedance estimator (penetration '
          "= the leg's hip-to-foot extension from its joint angles; FINAL estimates fill the "
          "terrain estimate's stiffness fields); toe+ground: the series stiffness of the "
          "simulator's toe spring and the substrate, for scale (the extension also holds the "
          "body's motion)", file=out)
    print(f'    {"substrate":<10}{"contacts":>9}{"final":>7}{"unreliable":>11}{"other":>7}'
          f'{"k median N/m":>14}{"b median N s/m":>16}{"toe+ground N/m":>16}', file=out)
    toe = _frog_toe_stiffness()
    for substrate in args.substrates:
        messages = [m for truth, m in record.frog_impedance if truth == substrate]
        finals = [m for m in messages if m.status == m.STATUS_FINAL]
        unreliable = sum(1 for m in messages if m.status == m.STATUS_UNRELIABLE)
        k_text = b_text = '-'
        if finals:
            k_text = f'{statistics.median(m.stiffness_n_per_m for m in finals):.0f}'
            b_text = f'{statistics.median(m.damping_n_s_per_m for m in finals):.0f}'
        ground = SUBSTRATES[substrate].stiffness_n_per_m
        series = 1.0 / (1.0 / toe + 1.0 / ground)
        print(f'    {substrate:<10}{len(messages):>9}{len(finals):>7}{unreliable:>11}'
              f'{len(messages) - len(finals) - unreliable:>7}{k_text:>14}{b_text:>16}'
              f'{series:16.0f}', file=out)
    ranked = frog_stiffness_ranking(record, args.substrates)
    if ranked is not None:
        print(f'    the median stiffness {"falls" if ranked else "does not fall"} from the '
              'firmest substrate to the softest', file=out)


def _frog_toe_stiffness() -> float:
    from frog_terrain.simulator import FrogConfig
    return FrogConfig().toe_stiffness_n_per_m


def frog_stiffness_ranking(record: _Record, substrates: Sequence[str]) -> bool | None:
    """Return whether the median FINAL stiffness falls from ESBR to PS4 (None: too few)."""
    from frog_terrain.substrates import SUBSTRATE_NAMES

    medians = []
    for substrate in sorted(substrates, key=SUBSTRATE_NAMES.index):
        ks = [m.stiffness_n_per_m for truth, m in record.frog_impedance
              if truth == substrate and m.status == m.STATUS_FINAL]
        if ks:
            medians.append(statistics.median(ks))
    if len(medians) < 2:
        return None
    return all(a > b for a, b in itertools.pairwise(medians))


def _frog_child(args: argparse.Namespace):
    """Start the FROG-I half of the demo in a process of its own (the second core)."""
    import subprocess

    command = [sys.executable, '-m', 'legged_terrain.cli.main', 'demo', '--robot',
               _shipped_with('frog_simulator').robot,
               '--substrates', *args.substrates, '--frog-duration-s', str(args.frog_duration_s),
               '--seed', str(args.seed)] + (['--verbose'] if args.verbose else [])
    return subprocess.Popen(command, stdout=subprocess.PIPE, text=True)


def _shipped_with(simulator: str) -> Any:
    """Return the graph of the shipped robot whose description names ``simulator``."""
    from legged_terrain import graph
    return next(spec for spec in graph.ROBOTS.values() if spec.simulator == simulator)


DEMOS = {'hade_simulator': _run_hade, 'frog_simulator': _run_frog}


def _robot(text: str) -> Any:
    """Return the graph of ``--robot`` (not 'both'); ValueError if no demo has its simulator."""
    from legged_terrain.cli.checks import load_robot
    spec = load_robot(text, 'legged-terrain demo')
    if spec.simulator not in DEMOS:
        raise ValueError(f'robot {spec.robot} has no simulator, so no demo: run its graph on '
                         'a bag (legged-terrain process BAG --robot ...)')
    # What each demo reports on: the HADE leg's impedance, FROG-I's classified substrates.
    needs = {'hade_simulator': ('impedance_estimator',),
             'frog_simulator': ('feature_extractor', 'substrate_classifier')}[spec.simulator]
    missing = [node for node in needs if node not in spec.processing]
    if missing:
        raise ValueError(f'robot {spec.robot} has no {", ".join(missing)} in its graph (see its '
                         f'description: impedance, classifier.model), which the demo of '
                         f'{spec.simulator} reports on')
    return spec


MAX_HADE_EXPERIMENTS = 100
MAX_FROG_DURATION_S = 3600.0
MAX_SEED = 2**31 - 1


def _check(args: argparse.Namespace) -> str:
    """Return what is wrong with the numeric options, or ''."""
    if not 1 <= args.hade_experiments <= MAX_HADE_EXPERIMENTS:
        return (f'--hade-experiments must be in 1..{MAX_HADE_EXPERIMENTS}, got '
                f'{args.hade_experiments}')
    if not (math.isfinite(args.frog_duration_s) and 0 < args.frog_duration_s
            <= MAX_FROG_DURATION_S):
        return (f'--frog-duration-s must be in (0, {MAX_FROG_DURATION_S:g}] s, got '
                f'{args.frog_duration_s}')
    if not 0 <= args.seed <= MAX_SEED - len(GROUNDS) - len(SUBSTRATES):
        return f'--seed must be in 0..{MAX_SEED - len(GROUNDS) - len(SUBSTRATES)}, got {args.seed}'
    return ''


def _run(args: argparse.Namespace) -> int:
    problem = _check(args)
    if problem:
        print(f'legged-terrain demo: error: {problem}', file=sys.stderr)
        return 2
    import io
    import json

    import rclpy
    from rclpy.context import Context

    both = args.robot == 'both'
    try:
        spec = _shipped_with('hade_simulator') if both else _robot(args.robot)
    except ValueError as error:
        print(f'legged-terrain demo: error: {error}', file=sys.stderr)
        return 1
    # A robot's own options only: --grounds for the HADE leg, --substrates for FROG-I.
    for flag, given, simulator in (('--grounds', args.grounds, 'hade_simulator'),
                                   ('--substrates', args.substrates, 'frog_simulator')):
        if given is not None and not both and spec.simulator != simulator:
            print(f'legged-terrain demo: error: {flag} is for a robot with the {simulator} '
                  f'(robot {spec.robot} runs the {spec.simulator})', file=sys.stderr)
            return 2
    args.grounds = list(args.grounds or GROUNDS)
    args.substrates = list(args.substrates or SUBSTRATES)
    if args.format == 'json' and (both or spec.simulator != 'frog_simulator'):
        print('legged-terrain demo: error: --format json is given for one robot with the FROG-I '
              'simulator only (--robot frog)', file=sys.stderr)
        return 2
    out = io.StringIO() if args.format == 'json' else sys.stdout
    started = time.monotonic()
    # Both robots: FROG-I runs in a second process meanwhile, and its lines follow HADE's.
    child = _frog_child(args) if both else None
    context = Context()
    rclpy.init(context=context, args=['--ros-args', '--log-level',
                                      'info' if args.verbose else 'warn'])
    record = _Record()
    try:
        DEMOS[spec.simulator](args, context, record, out, spec)
    except ValueError as error:
        print(f'legged-terrain demo: error: {error}', file=sys.stderr)
        if child is not None:
            child.kill()
        return 1
    finally:
        rclpy.try_shutdown(context=context)
    status = _summary(args, record, out)
    if args.format == 'json':
        print(json.dumps(frog_scores(record), indent=2))
        return status
    print(f'\n{record.messages} messages published by the graph in '
          f'{time.monotonic() - started:.1f} s of wall time', file=out)
    if child is not None:
        out.flush()
        for line in child.stdout:
            out.write(line)
            out.flush()
        child_status = child.wait()
        status = status or child_status
    return status


def register(subparsers: Any) -> None:
    """Add the ``demo`` subcommand."""
    parser = subparsers.add_parser(
        'demo', help='run the whole graph on the simulators and compare with ground truth',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--robot', default='both', metavar='both|NAME|PATH.yaml',
                        help='both simulated robots (default), or one robot with a simulator: '
                             'a shipped name or a description file naming its simulator')
    parser.add_argument('--grounds', nargs='+', choices=GROUNDS, default=None,
                        help='HADE grounds, in order (default: all four)')
    parser.add_argument('--substrates', nargs='+', choices=SUBSTRATES, default=None,
                        help='FROG-I substrates, in order (default: all five)')
    parser.add_argument('--hade-experiments', type=int, default=1,
                        help='HADE experiments of Sec. 4 per ground (two contacts each; '
                             'default 1)')
    parser.add_argument('--hade-world', choices=('realistic', 'ideal'), default='realistic',
                        help='HADE simulated world: realistic (default; friction, lever arm, '
                             'tolerances, foot, motor tracking) or ideal (the linear chain)')
    parser.add_argument('--frog-duration-s', type=float, default=4.0,
                        help='message time on each substrate of a FROG-I walk, s (default 4: '
                             'two windows after each change; the first segment adds the '
                             "robot's 2 s of standing)")
    parser.add_argument('--format', choices=('text', 'json'), default='text',
                        help='json (with --robot frog): print only {"per_substrate", '
                             '"mean_accuracy", "switch_windows"}')
    parser.add_argument('--seed', type=int, default=7, help='simulators seed (default 7)')
    parser.add_argument('--verbose', action='store_true', help="show the nodes' info logs")
    parser.set_defaults(func=_run)
