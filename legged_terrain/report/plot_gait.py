"""Plot the ``gait/parameters`` set-points over message time, SAFE_DEFAULT shaded."""

from __future__ import annotations

from collections.abc import Sequence
import math
from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.patches import Patch

from legged_terrain.report.plotting import save
from legged_terrain.report.tables import MODE_SAFE_DEFAULT, ReportData


def plot_gait(data: ReportData, path: Path) -> Path:
    """Plot the gait set-points over message time; SAFE_DEFAULT periods are shaded."""
    points = data.gait
    figure = Figure(figsize=(11, 12), layout='constrained')
    axes = figure.subplots(5, 1, sharex=True)
    t = [data.seconds(p.stamp_ns) for p in points]
    span = (t[-1] - t[0]) if len(t) > 1 else 1.0
    end = max(data.seconds(data.end_ns), t[-1] + 0.02 * span)
    # A latched set-point holds until the next one: draw steps that extend to the last time.
    times = t + [end]

    def series(values: Sequence[float]) -> list[float]:
        return list(values) + [values[-1]]

    safe = False
    for i, p in enumerate(points):
        if p.mode == MODE_SAFE_DEFAULT:
            safe = True
            for ax in axes:
                ax.axvspan(times[i], times[i + 1], color='tab:red', alpha=0.12, lw=0)
    step = {'where': 'post', 'lw': 1.8}
    degrees = 180.0 / math.pi
    angles = axes[0]
    angles.step(times, series([p.touchdown_angle_rad * degrees for p in points]),
                label='touchdown angle (shank to vertical)', **step)
    angles.step(times, series([p.hip_initial_angle_rad * degrees for p in points]),
                label='initial hip angle', **step)
    angles.step(times, series([p.knee_initial_angle_rad * degrees for p in points]),
                label='initial knee angle', **step)
    angles.set_ylabel('angle (deg)')
    angles.set_title('Swing angles')
    rates = axes[1]
    rates.step(times, series([p.lift_rate_m_per_s for p in points]), label='lift rate', **step)
    rates.step(times, series([p.drop_rate_m_per_s for p in points]), label='drop rate', **step)
    rates.set_ylabel('foot speed (m/s)')
    rates.set_title('Vertical foot speed while lifting and dropping')
    height = axes[2]
    height.step(times, series([p.lift_height_m * 1000.0 for p in points]), label='lift height',
                color='tab:green', **step)
    height.set_ylabel('lift height (mm)')
    height.set_title('Vertical lift distance of the foot')
    softness = axes[3]
    softness.step(times, series([p.softness_index for p in points]), label='softness index',
                  color='tab:purple', **step)
    softness.set_ylim(-0.05, 1.05)
    softness.set_ylabel('softness index (0 firm .. 1 soft)')
    softness.set_title('Ground on the FROG-I scale (ESBR = 0 .. PS4 = 1)')
    previous = ''
    for i, p in enumerate(points):
        if p.substrate != previous:
            softness.annotate(p.substrate or '?', (times[i], 1.0), fontsize=8, va='top',
                              xytext=(3, -2), textcoords='offset points')
            previous = p.substrate
    stiffness = axes[4]
    legs = sorted({leg for p in points for leg in p.leg_stiffness_n_per_m})
    for leg in legs:
        stiffness.step(times, series([p.leg_stiffness_n_per_m.get(leg, math.nan)
                                      for p in points]), label=f'leg {leg} set-point', **step)
    stiffness.step(times, series([p.target_total_stiffness_n_per_m for p in points]),
                   label='target total stiffness', color='black', ls='--', where='post', lw=1.2)
    stiffness.set_ylabel('stiffness (N/m)')
    stiffness.set_title('Leg stiffness set-points (springs in series: '
                        '1/K_total = 1/k_leg + 1/k_ground)')
    stiffness.set_xlabel(f'time since the first message (s; t0 = {data.t0_ns / 1e9:.3f} s)')
    for ax in axes:
        ax.grid(True, alpha=0.3)
        handles, _ = ax.get_legend_handles_labels()
        if safe:
            handles.append(Patch(color='tab:red', alpha=0.25, label='SAFE_DEFAULT mode'))
        ax.legend(handles=handles, loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8)
    figure.suptitle('Gait parameters over time (gait/parameters)')
    return save(figure, path)

