"""What the report's plots share: one colour per ground, the Agg canvas, the leg markers."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from legged_terrain.report.stats import ordered_grounds
from legged_terrain.report.tables import NO_GROUND, ReportData

DPI = 110
LEG_MARKERS = ('o', 's', '^', 'v', 'D', 'P', 'X', '*', 'h', '<', '>')
NO_GROUND_COLOUR = '0.45'


def colours_of(grounds: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    palette = colormaps['tab10']
    colours: dict[str, Any] = {}
    index = 0
    for ground in grounds:
        if ground == NO_GROUND:
            colours[ground] = NO_GROUND_COLOUR
        else:
            colours[ground] = palette(index % 10)
            index += 1
    return colours


def colour_map(data: ReportData) -> dict[str, Any]:
    # One colour per ground for every plot: the grounds in time order, then unused ones.
    grounds = ordered_grounds(data)
    grounds += [g.label for g in data.ground_truth if g.label not in grounds]
    return colours_of(list(dict.fromkeys(grounds)))


def save(figure: Figure, path: Path) -> Path:
    FigureCanvasAgg(figure)
    figure.savefig(path, dpi=DPI)
    return path

