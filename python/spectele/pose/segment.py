"""Cutting a posed object's points out of the scene: the input of grasp planning."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validate import real_array
from ..errors import EmptyInputError, OutOfRangeError, ShapeError
from ..point_cloud import PointCloud


def segment_object(
    scene: PointCloud, model: PointCloud, T_scene_model: ArrayLike, margin: float = 0.01
) -> PointCloud:
    """The scene points inside the oriented bounding box of the posed model,
    grown by ``margin`` metres on every side.

    The box is the model's principal-axes box in its own frame, so it hugs
    elongated objects whatever their pose.
    """
    T = real_array(T_scene_model, "T_scene_model", 2, "(4, 4)")
    if T.shape != (4, 4):
        raise ShapeError(f"T_scene_model must have shape (4, 4), got shape {T.shape}")
    if not (np.isfinite(margin) and margin >= 0):
        raise OutOfRangeError(f"margin must be a length >= 0 (m), got {margin}")
    centre = model.points.mean(axis=0)
    _, _, axes = np.linalg.svd(model.points - centre, full_matrices=False)
    local = (model.points - centre) @ axes.T
    lo, hi = local.min(axis=0) - margin, local.max(axis=0) + margin
    # Scene points into the model frame, then into the box frame.
    in_model = (scene.points - T[:3, 3]) @ T[:3, :3]
    in_box = (in_model - centre) @ axes.T
    inside = np.all((in_box >= lo) & (in_box <= hi), axis=1)
    if not inside.any():
        raise EmptyInputError("no scene point lies inside the posed model's bounding box")
    views = None if scene.view_index is None else scene.view_index[inside]
    return PointCloud(scene.points[inside], scene.normals[inside], views)
