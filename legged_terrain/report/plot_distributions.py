"""Plot per ground the scaled Gaussian bells (HADE paper, eq. 20) and histograms of k and b."""

from __future__ import annotations

from collections.abc import Sequence
import math
from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.lines import Line2D
import numpy as np

from legged_terrain.report.plotting import colour_map, save
from legged_terrain.report.stats import (
    FloatArray,
    ground_bins,
    ordered_grounds,
    scaled_gaussian_bell,
)
from legged_terrain.report.tables import ReportData


def _use_log_axis(groups: Sequence[FloatArray]) -> bool:
    # Grounds a decade or more apart (e.g. damping of rigid ground vs sand, Tables 3-4 of the
    # HADE paper) are unreadable on one linear axis.
    means = [float(np.mean(v)) for v in groups if v.size]
    lows = [float(np.min(v)) for v in groups if v.size]
    return bool(means) and min(lows) > 0.0 and max(means) / min(means) >= 10.0


def plot_distributions(data: ReportData, path: Path) -> Path:
    """Plot per ground the scaled Gaussian bells (eq. 20) and the histograms of k and b.

    Each ground has its own bins (see ``ground_bins``) and its bell is scaled to its own
    histogram, so the y unit is steps per bin of that ground's histogram. The x axis turns
    logarithmic when the grounds' means are a decade or more apart.
    """
    grounds = [g for g in ordered_grounds(data) if any(s.ground == g for s in data.steps)]
    colours = colour_map(data)
    styles = ('-', '--', '-.', ':')
    figure = Figure(figsize=(12, 8), layout='constrained')
    axes = figure.subplots(2, 2, sharex='col')
    quantities = (('stiffness_n_per_m', 'theoretical_stiffness_n_per_m', 'stiffness k', 'N/m'),
                  ('damping_n_s_per_m', 'theoretical_damping_n_s_per_m', 'damping b',
                   'N s/m'))
    for column, (attribute, theory, name, unit) in enumerate(quantities):
        bell_ax, hist_ax = axes[0, column], axes[1, column]
        groups = []
        for ground in grounds:
            v = np.array([getattr(s, attribute) for s in data.steps if s.ground == ground],
                         dtype=np.float64)
            groups.append(v[np.isfinite(v)])
        log_axis = _use_log_axis(groups)
        has_theory = False
        for i, (ground, v) in enumerate(zip(grounds, groups, strict=True)):
            if v.size == 0:
                continue
            colour, style = colours[ground], styles[i % len(styles)]
            edges = ground_bins(v)
            mean = float(np.mean(v))
            spread = float(np.std(v, ddof=1)) if v.size > 1 else 0.0
            low, high = min(edges[0], mean - 4 * spread), max(edges[-1], mean + 4 * spread)
            if log_axis:
                low = max(low, edges[0] / 2.0)
                x = np.geomspace(low, high, 400)
            else:
                x = np.linspace(low, high, 400)
            bell = scaled_gaussian_bell(v, edges, x)
            label = f'{ground} (n={v.size})'
            if np.any(bell > 0):
                bell_ax.plot(x, bell, color=colour, ls=style, lw=2, label=label)
                hist_ax.plot(x, bell, color=colour, ls=style, lw=1)
            else:
                bell_ax.vlines(mean, 0, v.size, color=colour, ls=style, lw=2,
                               label=f'{label}, no spread')
            hist_ax.hist(v, bins=edges, color=colour, alpha=0.45, edgecolor=colour, label=label)
            reference = [getattr(s, theory) for s in data.steps
                         if s.ground == ground and math.isfinite(getattr(s, theory))]
            if reference:
                has_theory = True
                for ax in (bell_ax, hist_ax):
                    ax.axvline(float(np.mean(reference)), color=colour, ls=':', lw=1.5)
        bell_ax.set_title(f'Scaled Gaussian bells of {name} per ground (HADE eq. 20)')
        hist_ax.set_title(f'Histograms of {name} per ground')
        hist_ax.set_xlabel(f'{name} ({unit}){", log scale" if log_axis else ""}')
        for ax in (bell_ax, hist_ax):
            ax.set_ylabel('steps per bin')
            ax.grid(True, alpha=0.3)
            if log_axis:
                ax.set_xscale('log')
        handles, _ = bell_ax.get_legend_handles_labels()
        if has_theory:
            handles.append(Line2D([], [], color='black', ls=':', label='theoretical'))
        if handles:
            bell_ax.legend(handles=handles, fontsize=8)
            hist_ax.legend(fontsize=8)
    figure.suptitle('Distributions of the FINAL estimates per ground '
                    '(cf. Figs. 10-11 of Arevalo et al. 2015)')
    return save(figure, path)

