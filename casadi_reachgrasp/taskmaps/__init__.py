"""Task maps: sets of valid grasps (their file format), and the grasp families that
parameterise them. Numpy only: shared by the optimiser and the learner.
"""

from .families import GraspFamily, MeshGraspFamily, grasp_family
from .task_map import MapError, TaskMap, load_map, maps_dir

__all__ = ["GraspFamily", "MapError", "MeshGraspFamily", "TaskMap", "grasp_family", "load_map", "maps_dir"]
