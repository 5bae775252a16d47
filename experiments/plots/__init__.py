"""Figures of ckik-qp runs and sweeps (matplotlib, headless Agg canvas).

* :mod:`.trajectories` — configuration variables over time with their limits;
* :mod:`.errors` — position and orientation error over time, thresholds and rises;
* :mod:`.manipulator` — 3-D drawings of the manipulator from the model;
* :mod:`.case` — the paper's Fig. 5 / 6 layout for one case, and file writing;
* :mod:`.sweep` — convergence rates, iterations CDF, final errors, outcomes of a sweep;
* :mod:`.style` — colours, labels, saving.
"""

# ruff: noqa: E402 - the imports below come after the check of the extra
from ckik_qp.extras import require

require("matplotlib", "plots", "figures")  # before the modules below import it

from experiments.plots.case import KINDS, CaseOverview, plot_case_overview, write_case_figures
from experiments.plots.errors import ErrorPlot, ErrorSeries, Rise, largest_rise_of, plot_errors
from experiments.plots.manipulator import ManipulatorDrawing, PosePlot, draw_manipulator, plot_poses
from experiments.plots.style import FORMATS, save
from experiments.plots.sweep import (
    SweepFrame,
    plot_convergence,
    plot_final_errors,
    plot_iteration_cdf,
    plot_outcomes,
    plot_sweep_overview,
    sweep_frame,
    write_sweep_figures,
)
from experiments.plots.trajectories import TrajectoryPlot, VariableSeries, plot_trajectories

__all__ = [
    "FORMATS",
    "KINDS",
    "CaseOverview",
    "ErrorPlot",
    "ErrorSeries",
    "ManipulatorDrawing",
    "PosePlot",
    "Rise",
    "SweepFrame",
    "TrajectoryPlot",
    "VariableSeries",
    "draw_manipulator",
    "largest_rise_of",
    "plot_case_overview",
    "plot_convergence",
    "plot_errors",
    "plot_final_errors",
    "plot_iteration_cdf",
    "plot_outcomes",
    "plot_poses",
    "plot_sweep_overview",
    "plot_trajectories",
    "save",
    "sweep_frame",
    "write_case_figures",
    "write_sweep_figures",
]
