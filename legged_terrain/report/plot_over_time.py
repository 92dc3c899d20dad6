"""Plot k and b of every FINAL step per leg against its touchdown time, by ground."""

from __future__ import annotations

from collections.abc import Sequence
import math
from pathlib import Path
from typing import Any

from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
import numpy as np

from legged_terrain.report.plotting import LEG_MARKERS, colour_map, save
from legged_terrain.report.stats import ordered_grounds
from legged_terrain.report.tables import ReportData

MAX_TRACES = 150
"""Contacts above which the IDENTIFYING traces are not drawn (they would hide the points)."""


def _shade_grounds(ax: Any, data: ReportData, colours: dict[str, Any], end_s: float) -> None:
    segments = data.ground_truth
    for i, segment in enumerate(segments):
        start = data.seconds(segment.start_ns)
        stop = data.seconds(segments[i + 1].start_ns) if i + 1 < len(segments) else end_s
        if stop > start and segment.label in colours:
            ax.axvspan(start, stop, color=colours[segment.label], alpha=0.08, lw=0)


def _limit_to_finals(ax: Any, values: Sequence[float]) -> None:
    # The provisional estimates of a contact start far from its final value; keep the axis on
    # the FINAL points (and the theoretical values) so that they stay readable.
    v = np.array([x for x in values if math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return
    low, high = float(np.min(v)), float(np.max(v))
    pad = 0.08 * (high - low) if high > low else max(abs(high) * 0.1, 1.0)
    ax.set_ylim(low - pad, high + pad)


def plot_over_time(data: ReportData, path: Path) -> Path:
    """Plot k and b of every FINAL step per leg against its touchdown time, by ground."""
    colours = colour_map(data)
    shown = {s.ground for s in data.steps} | {g.label for g in data.ground_truth}
    grounds = [g for g in ordered_grounds(data) if g in shown]
    legs = sorted({s.leg for s in data.steps} | set(data.legs))
    markers = {leg: LEG_MARKERS[i % len(LEG_MARKERS)] for i, leg in enumerate(legs)}
    figure = Figure(figsize=(11, 7.5), layout='constrained')
    ax_k, ax_b = figure.subplots(2, 1, sharex=True)
    times = [data.seconds(s.touchdown_ns) for s in data.steps]
    times += [data.seconds(t) for trace in data.traces for t in trace.stamps_ns]
    end_s = max(times) if times else 1.0
    for ax in (ax_k, ax_b):
        _shade_grounds(ax, data, colours, end_s)
    draw_traces = 0 < len(data.traces) <= MAX_TRACES
    if draw_traces:
        for ax, attribute in ((ax_k, 'stiffness_n_per_m'), (ax_b, 'damping_n_s_per_m')):
            lines = [np.column_stack(([data.seconds(s) for s in trace.stamps_ns],
                                      getattr(trace, attribute))) for trace in data.traces]
            ax.add_collection(LineCollection(lines, colors='0.6', linewidths=0.7, alpha=0.6,
                                             zorder=1))
    for ground in grounds:
        for leg in legs:
            chosen = [s for s in data.steps if s.ground == ground and s.leg == leg]
            if not chosen:
                continue
            t = [data.seconds(s.touchdown_ns) for s in chosen]
            style = {'color': colours[ground], 'marker': markers[leg], 's': 28,
                     'edgecolors': 'black', 'linewidths': 0.4, 'zorder': 3}
            ax_k.scatter(t, [s.stiffness_n_per_m for s in chosen], **style)
            ax_b.scatter(t, [s.damping_n_s_per_m for s in chosen], **style)
    for i, segment in enumerate(data.ground_truth):
        start = data.seconds(segment.start_ns)
        stop = (data.seconds(data.ground_truth[i + 1].start_ns)
                if i + 1 < len(data.ground_truth) else end_s)
        for ax, value in ((ax_k, segment.stiffness_n_per_m),
                          (ax_b, segment.damping_n_s_per_m)):
            if math.isfinite(value) and stop > start:
                ax.hlines(value, start, stop, colors=colours.get(segment.label, 'black'),
                          linestyles='--', lw=1.2, zorder=2)
    ax_k.set_ylabel('stiffness k (N/m)')
    ax_b.set_ylabel('damping b (N s/m)')
    ax_b.set_xlabel(f'touchdown time since the first message (s; t0 = {data.t0_ns / 1e9:.3f} s)')
    ax_k.set_title('Combined ground-robot stiffness k per step (FINAL estimates)')
    ax_b.set_title('Combined ground-robot damping b per step (FINAL estimates)')
    handles: list[Any] = [Patch(color=colours[g], label=g) for g in grounds]
    handles += [Line2D([], [], ls='', marker=markers[leg], color='white',
                       markeredgecolor='black', label=f'leg {leg}') for leg in legs]
    if any(math.isfinite(g.stiffness_n_per_m) or math.isfinite(g.damping_n_s_per_m)
           for g in data.ground_truth):
        handles.append(Line2D([], [], color='black', ls='--', label='theoretical'))
    if draw_traces:
        handles.append(Line2D([], [], color='0.6', lw=0.7, label='during contact (IDENTIFYING)'))
    elif data.traces:
        handles.append(Line2D([], [], ls='', label=f'{len(data.traces)} contacts: traces '
                              f'during contact not drawn (> {MAX_TRACES})'))
    _limit_to_finals(ax_k, [s.stiffness_n_per_m for s in data.steps]
                     + [g.stiffness_n_per_m for g in data.ground_truth])
    _limit_to_finals(ax_b, [s.damping_n_s_per_m for s in data.steps]
                     + [g.damping_n_s_per_m for g in data.ground_truth])
    ax_k.set_xlim(-0.02 * end_s, end_s * 1.02 if end_s > 0 else 1.0)
    for ax in (ax_k, ax_b):
        ax.grid(True, alpha=0.3)
    ax_k.legend(handles=handles, loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8,
                title='ground / leg', title_fontsize=8)
    return save(figure, path)

