"""Pose candidates from scene regions the size of the object.

The EGI of a whole heap is a sum over every object in it, so the model's true
rotation is often no peak of the whole-scene correlation at all (on dense
heaps the nearest peak can be tens of degrees off). Around the object itself
the object's surface dominates: the same correlation (eqs. correlation_so3 to
rotation_candidates) on the EGI of a ball of scene points about the model's
size puts a peak within a degree or two of the truth. So the scene is covered
with such balls; each gives its best rotations, and the phase correlation of
the rotated model with that ball alone gives their translations (small grids,
so cheap).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ..cloud_ops import voxel_downsample
from ..spectral import egi, rotation_peaks, sh_coefficients, so3_correlation

FloatArray = NDArray[np.float64]

#: Balls of REGION_RADIUS model radii, centred REGION_SPACING radii apart.
REGION_RADIUS = 1.2
REGION_SPACING = 1.0
#: Regions with fewer scene points than this are skipped (nothing to match).
MIN_REGION_POINTS = 60


def regional_candidates(
    points: FloatArray,
    normals: FloatArray,
    model_lm: NDArray[np.complex128],
    model_points: FloatArray,
    *,
    bandwidth: int,
    radius: float,
    search_voxel: float,
    rotations_per_region: int,
    min_separation: float,
) -> tuple[FloatArray, FloatArray]:
    """Candidate poses (K, 4, 4) ``T_scene_model`` and their delta_max (K,).

    ``model_lm`` are the harmonic coefficients of the model's EGI at
    ``bandwidth``, ``model_points`` the model at the search resolution,
    ``radius`` its bounding radius about its centroid.
    """
    centres, _, _ = voxel_downsample(points, REGION_SPACING * radius)
    reach = REGION_RADIUS * radius
    poses: list[FloatArray] = []
    deltas: list[FloatArray] = []
    for centre in centres:
        inside = np.einsum("ij,ij->i", points - centre, points - centre) < reach * reach
        if np.count_nonzero(inside) < MIN_REGION_POINTS:
            continue
        f_lm = sh_coefficients(egi(normals[inside], bandwidth))
        peaks = rotation_peaks(
            so3_correlation(f_lm, model_lm),
            max_peaks=rotations_per_region,
            min_separation=min_separation,
        )
        region, _, _ = voxel_downsample(points[inside], search_voxel)
        search = _core.TranslationSearch(region, search_voxel, radius)
        translations, delta = search.place(model_points, peaks.rotations)
        T = np.repeat(np.eye(4)[None], len(delta), axis=0)
        T[:, :3, :3] = peaks.rotations
        T[:, :3, 3] = translations
        poses.append(T)
        deltas.append(delta)
    if not poses:
        return np.empty((0, 4, 4)), np.empty(0)
    return np.concatenate(poses), np.concatenate(deltas)
