"""Pictures: matplotlib plots, the GIF animation and the browser viewer."""

from .animation import RobotMeshes, animate, decimated, shaded
from .plots import (
    capsule_surface,
    draw_posture,
    draw_ssv,
    plot_cost_history,
    plot_exact_vs_map,
    plot_posture,
    plot_posture_snapshots,
    plot_postures,
    plot_pregrasp_travel,
    plot_stances,
    plot_task_map,
    plot_tracking,
)
from .viewer import serve, viewer_data, viewer_page, write_page

__all__ = [
    "RobotMeshes",
    "animate",
    "capsule_surface",
    "decimated",
    "draw_posture",
    "draw_ssv",
    "plot_cost_history",
    "plot_exact_vs_map",
    "plot_posture",
    "plot_posture_snapshots",
    "plot_postures",
    "plot_pregrasp_travel",
    "plot_stances",
    "plot_task_map",
    "plot_tracking",
    "serve",
    "shaded",
    "viewer_data",
    "viewer_page",
    "write_page",
]
