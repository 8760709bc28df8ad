"""Evaluation: trajectory error (evo) and plots."""

from semnav.eval.trajectory import TrajectoryMetrics, evaluate_trajectory, plot_top_view

__all__ = ["TrajectoryMetrics", "evaluate_trajectory", "plot_top_view"]
