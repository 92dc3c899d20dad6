"""Plot the classifier's confusion matrix (FROG-I paper, Tab. 3)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from legged_terrain.report.plotting import save
from legged_terrain.report.stats import Confusion


def plot_confusion(confusion: Confusion, path: Path) -> Path:
    """Plot the confusion matrix: row percentages as colours, counts and % as text."""
    rows, columns = len(confusion.truth), len(confusion.predicted)
    figure = Figure(figsize=(max(5.5, 1.3 * columns + 2.5), max(4.5, 0.9 * rows + 2.5)),
                    layout='constrained')
    ax = figure.subplots()
    percent = confusion.row_percent
    image = ax.imshow(percent, cmap='Blues', vmin=0.0, vmax=100.0, aspect='auto')
    for i in range(rows):
        for j in range(columns):
            colour = 'white' if percent[i, j] > 60.0 else 'black'
            ax.text(j, i, f'{confusion.counts[i, j]}\n{percent[i, j]:.1f} %', ha='center',
                    va='center', color=colour, fontsize=9)
    ax.set_xticks(range(columns), confusion.predicted, rotation=30, ha='right')
    ax.set_yticks(range(rows), [f'{t}\n(recall {100 * r:.1f} %)' for t, r in
                                zip(confusion.truth, confusion.recall, strict=True)])
    ax.set_xlabel('estimated label (terrain/estimate)')
    ax.set_ylabel('true ground (ground_truth/terrain)')
    ax.set_title(f'Classifier confusion matrix, {confusion.total} estimates\n'
                 f'mean recall {100 * confusion.mean_recall:.1f} %')
    colourbar = figure.colorbar(image, ax=ax)
    colourbar.set_label('share of the true ground (%)')
    return save(figure, path)

