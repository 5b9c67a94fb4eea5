"""What is read and drawn from a run: the analysis, the post-hoc search
([`lfbd.views.search`][lfbd.views.search]), the figures, the archive views, the
report, the exports and the notebook display. Each takes a
[`RunLike`][lfbd.views.RunLike] (a [`Run`][lfbd.Run] is one).
"""

from typing import TYPE_CHECKING

from lfbd.utils._lazy import lazy_attributes

if TYPE_CHECKING:
    from lfbd.views import search
    from lfbd.views._analysis import analyse, demo_distances
    from lfbd.views._animation import render_elite
    from lfbd.views._archive_views import (
        archive_figure,
        plot_archive,
        plot_growth,
        sweep_metrics,
    )
    from lfbd.views._export import dataset_is_current, load_dataset, write_dataset
    from lfbd.views._minari_export import write_minari
    from lfbd.views._plots import plot_run, trajectory_figure
    from lfbd.views._report import report_data, write_report
    from lfbd.views._run_like import RunLike, resimulate

__all__ = [
    "RunLike",
    "analyse",
    "archive_figure",
    "dataset_is_current",
    "demo_distances",
    "load_dataset",
    "plot_archive",
    "plot_growth",
    "plot_run",
    "render_elite",
    "report_data",
    "resimulate",
    "search",
    "sweep_metrics",
    "trajectory_figure",
    "write_dataset",
    "write_minari",
    "write_report",
]

__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        "search": "search",
        "analyse": "_analysis",
        "demo_distances": "_analysis",
        "render_elite": "_animation",
        "archive_figure": "_archive_views",
        "plot_archive": "_archive_views",
        "plot_growth": "_archive_views",
        "sweep_metrics": "_archive_views",
        "dataset_is_current": "_export",
        "load_dataset": "_export",
        "write_dataset": "_export",
        "write_minari": "_minari_export",
        "plot_run": "_plots",
        "trajectory_figure": "_plots",
        "report_data": "_report",
        "write_report": "_report",
        "RunLike": "_run_like",
        "resimulate": "_run_like",
    },
)
