"""Checks shared by the subcommands: outputs that would overwrite inputs, numeric options.

Every check raises ``CliError`` (a ``ValueError``) with a one-line message; ``main`` prints it
as ``legged-terrain: error: ...`` and exits with status 1. The argparse types raise
``argparse.ArgumentTypeError``, so that argparse reports them (status 2) before anything runs.
"""

import argparse
from collections.abc import Callable, Iterable
import math
import os
from pathlib import Path
from typing import Any

__all__ = ['CliError', 'bounded_float', 'bounded_int', 'load_robot', 'one_line',
           'refuse_overwrite', 'same_path']


class CliError(ValueError):
    """A command-line request that cannot be done; the message says what and why."""


def one_line(error: BaseException) -> str:
    """Return an exception's message on one line (an OSError with its path)."""
    if isinstance(error, OSError) and error.strerror:
        text = f'{error.filename}: {error.strerror}' if error.filename else error.strerror
    else:
        text = str(error) or type(error).__name__
    return ' '.join(text.split())


def same_path(out: str | os.PathLike[str], given: str | os.PathLike[str]) -> bool:
    """Return whether an output path is the input path (or would be, once created).

    ``os.path.samefile`` when both exist (hard links, symlinks, ``./x`` and ``x``), else the
    resolved absolute paths are compared. An output inside the input also counts (a file
    written into an input bag folder).
    """
    pa, pb = Path(out), Path(given)
    try:
        if pa.exists() and pb.exists() and os.path.samefile(pa, pb):
            return True
    except OSError:
        pass
    ra, rb = pa.resolve(), pb.resolve()
    return ra == rb or ra.is_relative_to(rb)


def refuse_overwrite(outputs: Iterable[tuple[str, str | os.PathLike[str] | None]],
                     inputs: Iterable[str | os.PathLike[str]]) -> None:
    """Raise ``CliError`` when an output path (option name, path) is one of the inputs.

    ``'-'`` (standard output) and ``None`` (no output asked for) are never refused.
    """
    inputs = [i for i in inputs if i not in (None, '-')]
    for option, out in outputs:
        if out is None or str(out) == '-':
            continue
        for given in inputs:
            if same_path(out, given):
                raise CliError(f'{option} {out} is the input {given}: refusing to overwrite '
                               'an input; choose another output path')


def bounded_float(low: float | None = None, high: float | None = None, *,
                  low_open: bool = False) -> Callable[[str], float]:
    """Return an argparse type: a finite float in [low, high] (``(low, high]`` if low_open)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
        below = low is not None and (value <= low if low_open else value < low)
        if not math.isfinite(value) or below or (high is not None and value > high):
            raise argparse.ArgumentTypeError(
                f'must be a finite number in {_range(low, high, low_open)}, got {text}')
        return value
    return parse


def bounded_int(low: int | None = None, high: int | None = None) -> Callable[[str], int]:
    """Return an argparse type: an integer in [low, high]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
        if (low is not None and value < low) or (high is not None and value > high):
            raise argparse.ArgumentTypeError(
                f'must be an integer in {_range(low, high, False)}, got {value}')
        return value
    return parse


def _range(low: float | None, high: float | None, low_open: bool) -> str:
    left = '(' if low_open or low is None else '['
    right = ']' if high is not None else ')'
    return (f'{left}{"-inf" if low is None else f"{low:g}"}, '
            f'{"inf" if high is None else f"{high:g}"}{right}')


def load_robot(robot: str, prog: str) -> Any:
    """Return the graph (``legged_terrain.graph.RobotGraph``) of ``--robot NAME|PATH.yaml``.

    What the description asks that this version's nodes do not apply is printed to stderr,
    one line each (``prog: warning: ...``).

    Raises:
        ValueError: (DescriptionError) an unknown robot or a bad description, in one line.
    """
    import sys

    from legged_terrain import description, graph

    spec = graph.robot_graph(robot)
    if spec.description is not None:
        for note in description.not_applied(spec.description):
            print(f'{prog}: warning: robot {spec.robot}: {note}', file=sys.stderr)
    return spec
