"""Report of a processed bag: plots and a markdown summary; pure Python, no rclpy.

``write_report(bag_path, out_dir)`` reads the derived topics of a rosbag2 bag (written by
``legged-terrain process`` or by the recorder) and writes into ``out_dir``:

- ``stiffness_damping_over_time.png``: k and b of every FINAL estimate per leg against the
  touchdown time, coloured by the ground in force (IDENTIFYING estimates as faint traces);
- ``distributions_per_ground.png``: per ground, the scaled Gaussian bells of k and b (HADE
  paper, eq. 20 and Figs. 10-11) and the histograms they are scaled to;
- ``confusion_matrix.png``: ``terrain/estimate`` labels against the ground truth (FROG-I paper,
  Tab. 3), only when both are in the bag;
- ``gait_parameters_over_time.png``: the ``gait/parameters`` set-points, SAFE_DEFAULT shaded;
- ``summary.md``: the bag's contents, the tables (per ground: mean, std, count of k and b, the
  theoretical values and the errors; the confusion counts, row percentages and recalls; the gait
  per substrate) and the plots embedded.

The modules: ``tables`` (reading the bag), ``stats``, one ``plot_*`` module per plot and
``markdown`` (the summary). A missing topic makes its section say what is missing; a bag that
cannot be read, or holds no message, raises ``bagio.BagError``.
"""

from __future__ import annotations

from pathlib import Path

from legged_terrain.bag.bagio import BagError
from legged_terrain.report.markdown import summary_lines
from legged_terrain.report.plot_confusion import plot_confusion
from legged_terrain.report.plot_distributions import plot_distributions
from legged_terrain.report.plot_gait import plot_gait
from legged_terrain.report.plot_over_time import MAX_TRACES, plot_over_time
from legged_terrain.report.stats import (
    Confusion,
    GroundStatistics,
    confusion_matrix,
    ground_bins,
    ground_statistics,
    ordered_grounds,
    scaled_gaussian_bell,
)
from legged_terrain.report.tables import (
    DERIVED_TYPES,
    NO_GROUND,
    UNKNOWN_LABEL,
    GaitPoint,
    GroundSegment,
    GroundTruthTimeline,
    ImpedanceTrace,
    ReportData,
    StepEstimate,
    TerrainPoint,
    TopicSummary,
    read_report_data,
)

OVER_TIME_PNG = 'stiffness_damping_over_time.png'
DISTRIBUTIONS_PNG = 'distributions_per_ground.png'
CONFUSION_PNG = 'confusion_matrix.png'
GAIT_PNG = 'gait_parameters_over_time.png'
SUMMARY_MD = 'summary.md'
PLOT_FILES = (OVER_TIME_PNG, DISTRIBUTIONS_PNG, CONFUSION_PNG, GAIT_PNG)


def write_report(bag_path: str | Path, out_dir: str | Path) -> Path:
    """Write the plots and ``summary.md`` of the bag at ``bag_path`` into ``out_dir``.

    Returns the path of ``summary.md``. Raises ``BagError`` when the bag cannot be read or holds
    no message. Plots whose data is missing are not written (an older one of the same name in
    ``out_dir`` is removed) and their section of the summary says what is missing.
    """
    data = read_report_data(bag_path)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BagError(f'cannot create the report folder {out}: {error}') from error
    for name in PLOT_FILES:
        (out / name).unlink(missing_ok=True)
    confusion = None
    if data.has_ground_truth_topic and data.estimates:
        confusion = confusion_matrix(data.estimates, ordered_grounds(data))
    written: dict[str, str | None] = dict.fromkeys(PLOT_FILES)
    if data.steps:
        written[OVER_TIME_PNG] = plot_over_time(data, out / OVER_TIME_PNG).name
        written[DISTRIBUTIONS_PNG] = plot_distributions(data, out / DISTRIBUTIONS_PNG).name
    if confusion is not None and confusion.total:
        written[CONFUSION_PNG] = plot_confusion(confusion, out / CONFUSION_PNG).name
    if data.gait:
        written[GAIT_PNG] = plot_gait(data, out / GAIT_PNG).name
    lines = summary_lines(Path(bag_path).name, data, confusion, over_time=written[OVER_TIME_PNG],
                          distributions=written[DISTRIBUTIONS_PNG],
                          confusion_plot=written[CONFUSION_PNG], gait=written[GAIT_PNG])
    summary = out / SUMMARY_MD
    summary.write_text('\n'.join(lines).rstrip('\n') + '\n', encoding='utf-8')
    return summary


__all__ = [
    'CONFUSION_PNG', 'DERIVED_TYPES', 'DISTRIBUTIONS_PNG', 'GAIT_PNG', 'MAX_TRACES', 'NO_GROUND',
    'OVER_TIME_PNG', 'PLOT_FILES', 'SUMMARY_MD', 'UNKNOWN_LABEL', 'Confusion', 'GaitPoint',
    'GroundSegment', 'GroundStatistics', 'GroundTruthTimeline', 'ImpedanceTrace', 'ReportData',
    'StepEstimate', 'TerrainPoint', 'TopicSummary', 'confusion_matrix', 'ground_bins',
    'ground_statistics', 'plot_confusion', 'plot_distributions', 'plot_gait', 'plot_over_time',
    'read_report_data', 'scaled_gaussian_bell', 'write_report',
]
