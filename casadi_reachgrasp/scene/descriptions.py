"""Scenes from their descriptions: the objects an exported solution's sidecar lists.

``reachgrasp check``, ``animate`` and ``view`` and the grasp replay rebuild the scene
from the sidecar alone, never from the optimiser's model.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ProblemError, TrajectoryFileError
from .arrangements import arrangement
from .objects import from_description


@dataclass
class ExportedScene:
    """The scene of an exported solution: every object, and the one to grasp (if any)."""

    objects: list
    target: object | None

    @property
    def others(self) -> list:
        return [o for o in self.objects if self.target is None or o.name != self.target.name]


def scene_from_meta(meta: dict) -> ExportedScene:
    """The objects of the sidecar (``objects``), or of its reference arrangement
    (``scene``, written by earlier versions), or none."""
    if meta.get("objects") is not None:
        if not isinstance(meta["objects"], list):
            raise TrajectoryFileError("the sidecar's objects must be a list of descriptions")
        try:
            objects = [from_description(d) for d in meta["objects"]]
        except ProblemError as err:
            raise TrajectoryFileError(f"the sidecar's objects: {err}") from err
        name = meta.get("target_object")
        target = next((o for o in objects if o.name == name), None)
        if name is not None and target is None:
            raise TrajectoryFileError(f"the sidecar's target_object {name!r} is not among its objects")
        return ExportedScene(objects, target)
    scene = meta.get("scene")
    if not scene:
        return ExportedScene([], None)
    try:
        position = tuple(float(v) for v in scene["position"])
        yaw = float(scene["yaw"])
        name, prefix = str(scene["arrangement"]), str(scene.get("prefix", ""))
    except (KeyError, TypeError, ValueError) as err:
        raise TrajectoryFileError(f"the sidecar's scene is malformed ({type(err).__name__}: {err}); "
                                  "it needs arrangement, position (3 numbers) and yaw") from err
    if len(position) != 3 or not np.isfinite([*position, yaw]).all():
        raise TrajectoryFileError(f"the sidecar's scene position must be 3 finite numbers and its "
                                  f"yaw finite; got {scene['position']}, {scene['yaw']}")
    obj, fixtures = arrangement(name).placed(position, yaw, prefix)
    return ExportedScene([obj, *fixtures], obj)
