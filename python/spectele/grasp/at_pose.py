"""Grasps on an object found by the pose estimator: planned on its model's
surface at the estimated pose, against the scan and the space the cameras
did not see through.

A scan shows each object of a heap from one side: the points
``segment_object`` cuts out rarely hold two surfaces that face each other,
so the pads have nothing to pinch. The posed model has the far sides; the
scan and its unobserved space keep the hand clear of the neighbours.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import real_array
from ..errors import EmptyInputError, OutOfRangeError, ShapeError
from ..point_cloud import PointCloud
from .grasp_set import GraspSet
from .gripper import ParallelJawGripper
from .planner import plan_grasps
from .unobserved import unobserved_space

FloatArray = NDArray[np.float64]

#: How far (m) the scan of the object itself may lie from its posed model and
#: still be taken as the object's, not a neighbour's: a pose refined to a
#: millimetre or two, plus the scan's noise (the grasp-success bench's value).
POSED_OBJECT_TOLERANCE = 0.006


@dataclass(frozen=True)
class PosedTarget:
    """What the grasps of an object at an estimated pose are planned on."""

    surface: PointCloud
    """The model's surface at the pose (world frame), above the table margin."""
    occluded: FloatArray | None
    """Space around it that no camera saw through, (M, 3) world frame; None
    without viewpoints (only the scanned points are obstacles)."""
    table_height: float | None
    """The table plane it was cut at (None: no table)."""

    def plan(
        self,
        scene: PointCloud,
        gripper: ParallelJawGripper | None = None,
        *,
        object_tolerance: float = POSED_OBJECT_TOLERANCE,
        **options: Any,
    ) -> GraspSet:
        """:func:`plan_grasps` on the surface, against the whole ``scene``,
        the table and the unobserved space, with the scene points within
        ``object_tolerance`` of the posed model taken as the object's own.
        ``options`` go to :func:`plan_grasps`."""
        return plan_grasps(
            self.surface,
            scene=scene,
            gripper=gripper,
            table_height=self.table_height,
            occluded=self.occluded,
            object_tolerance=object_tolerance,
            **options,
        )


def posed_target(
    scene: PointCloud,
    model: PointCloud,
    T_scene_model: ArrayLike,
    *,
    viewpoints: Any = None,
    table_height: float | None = None,
    table_margin: float = 0.003,
    backdrop: Any = None,
) -> PosedTarget:
    """The surface of ``model`` (its own frame, outward normals; e.g. 6000
    points: the planner's time grows with them) at ``T_scene_model``, less
    what lies within ``table_margin`` above ``table_height`` (the pads cannot
    reach under the object, and a scan crops that band), with the space the
    cameras at ``viewpoints`` (poses ``T_world_camera``, as a scan keeps
    them) did not see through around it (:func:`unobserved_space`, with the
    scan's ``backdrop`` where given: :attr:`~spectele.acquisition.Scan.backdrop`).

    Raises:
        ShapeError: a pose that is not 4x4, a scene or model not a PointCloud.
        EmptyInputError: no model point above the table at that pose.
        OutOfRangeError: a table height or margin that is not finite.
    """
    for name, cloud in (("scene", scene), ("model", model)):
        if not isinstance(cloud, PointCloud):
            raise ShapeError(f"{name} must be a spectele.PointCloud, got {type(cloud).__name__}")
    T = real_array(T_scene_model, "T_scene_model", 2, "(4, 4)")
    if T.shape != (4, 4):
        raise ShapeError(f"T_scene_model must have shape (4, 4), got shape {T.shape}")
    if not np.isfinite(table_margin) or table_margin < 0:
        raise OutOfRangeError(f"table_margin must be a finite length >= 0 (m), got {table_margin}")
    posed = model.transformed(T)
    keep = np.ones(len(posed), dtype=bool)
    if table_height is not None:
        if not np.isfinite(table_height):
            raise OutOfRangeError(f"table_height must be finite or None, got {table_height}")
        keep = posed.points[:, 2] > float(table_height) + table_margin
    if not keep.any():
        raise EmptyInputError(
            "no point of the posed model lies above the table: the pose puts the object under it"
        )
    surface = PointCloud(posed.points[keep], posed.normals[keep])
    occluded = (
        None
        if viewpoints is None
        else unobserved_space(
            scene, viewpoints, surface, table_height=table_height, backdrop=backdrop
        )
    )
    return PosedTarget(surface, occluded, table_height)


def plan_grasps_at_pose(
    scene: PointCloud,
    model: PointCloud,
    T_scene_model: ArrayLike,
    gripper: ParallelJawGripper | None = None,
    *,
    viewpoints: Any = None,
    table_height: float | None = None,
    backdrop: Any = None,
    object_tolerance: float = POSED_OBJECT_TOLERANCE,
    **options: Any,
) -> GraspSet:
    """The grasps of an object found at ``T_scene_model`` in ``scene``:
    :meth:`PosedTarget.plan` on :func:`posed_target`'s surface."""
    target = posed_target(
        scene,
        model,
        T_scene_model,
        viewpoints=viewpoints,
        table_height=table_height,
        backdrop=backdrop,
    )
    return target.plan(scene, gripper, object_tolerance=object_tolerance, **options)


__all__ = ["POSED_OBJECT_TOLERANCE", "PosedTarget", "plan_grasps_at_pose", "posed_target"]
