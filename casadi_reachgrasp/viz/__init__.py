"""Pictures: matplotlib plots, the GIF animation and the browser viewer."""

from .animation import RobotMeshes, animate
from .plots import plot_cost_history, plot_posture, plot_task_map
from .viewer import serve, write_page

__all__ = [
    "RobotMeshes",
    "animate",
    "plot_cost_history",
    "plot_posture",
    "plot_task_map",
    "serve",
    "write_page",
]
