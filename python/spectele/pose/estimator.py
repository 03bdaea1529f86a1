"""Spectral 6-DoF pose estimation of a chosen object in a scene cloud (the
paper's section "Object 3D pose estimation"), refined and scored.

1. Rotation candidates: local maxima of the SO(3) correlation of the EGIs of
   scene and model (eqs. correlation_so3 to rotation_candidates), thinned so
   that no two are closer than a minimum angle.
2. Translation per candidate: phase correlation of the scene's voxel grid (its
   spectrum computed once) with the grid of the rotated model, ranked by the
   peak height delta_max (eqs. cross_power_spectrum, optimal_transform). This
   runs coarse, over all candidates in parallel, in the Rust core.
3. Beyond the paper: the best candidates are refined by point-to-plane ICP
   against the scene, and each final pose is scored by the fraction of the
   model's camera-facing surface that the scene explains (a scene point within
   a few millimetres with an agreeing normal). The score decides presence.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _core
from ..cloud_ops import voxel_downsample
from ..errors import EmptyInputError, OutOfRangeError, ShapeError
from ..point_cloud import PointCloud
from ..spectral import egi, rotation_peaks, sh_coefficients, so3_correlation
from ..spectral._common import check_bandwidth
from .visibility import DepthMaps

FloatArray = NDArray[np.float64]

#: A pose scoring at least this is taken as the object being present. Chosen on
#: simulated heaps with benches/pose_accuracy.py, where the scores of right poses
#: and of absent objects still overlap: any threshold trades one error for the other.
DEFAULT_PRESENCE_THRESHOLD = 0.5
#: ICP iterations on every refined candidate (coarse model points), and on the
#: FINE_REFINEMENTS best of them afterwards (fine model points).
COARSE_ICP_ITERATIONS = 8
FINE_ICP_ITERATIONS = 20
FINE_REFINEMENTS = 2


@dataclass(frozen=True)
class PoseCandidate:
    """One pose hypothesis of the model in the scene."""

    T_scene_model: FloatArray
    """4x4 pose mapping model coordinates into the scene frame."""
    score: float
    """Fraction of the model's camera-facing surface explained by the scene, in [0, 1]."""
    delta_max: float
    """Phase-correlation peak height of the candidate's rotation (before refinement)."""
    rmse: float
    """Point-to-plane ICP residual of the refined pose (m)."""


@dataclass(frozen=True)
class PoseResult:
    """Best-first pose candidates and the presence decision."""

    candidates: list[PoseCandidate]
    found: bool
    threshold: float
    warning: str | None = None
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def best(self) -> PoseCandidate:
        return self.candidates[0]


class PoseEstimator:
    """Finds one object model in scene clouds. Build it once per model: the
    model's harmonic coefficients and subsampled clouds are computed here.

    ``model`` is a :class:`PointCloud` in the object's own frame. ``bandwidth``
    is that of the SO(3) correlation, ``voxel_size`` the fine resolution (ICP,
    scoring); the translation search runs at ``search_voxel`` (default 2.5 x
    ``voxel_size``) over ``rotation_candidates`` rotations, and ``refine`` of
    them are refined by ICP.
    """

    def __init__(
        self,
        model: PointCloud,
        bandwidth: int = 32,
        voxel_size: float = 0.004,
        *,
        search_voxel: float | None = None,
        rotation_candidates: int = 250,
        min_separation_deg: float = 8.0,
        refine: int = 8,
        presence_threshold: float = DEFAULT_PRESENCE_THRESHOLD,
    ) -> None:
        if not isinstance(model, PointCloud):
            raise ShapeError(f"model must be a spectele.PointCloud, got {type(model).__name__}")
        check_bandwidth(bandwidth)
        if not (np.isfinite(voxel_size) and voxel_size > 0):
            raise OutOfRangeError(f"voxel_size must be a length > 0 (m), got {voxel_size}")
        extent = np.ptp(model.points, axis=0).max()
        if extent < 2 * voxel_size:
            raise OutOfRangeError(
                f"the model spans {extent:.4f} m, less than two voxels of {voxel_size} m: "
                "give a finer voxel_size or a larger model"
            )
        if rotation_candidates < 1 or refine < 1:
            raise OutOfRangeError("rotation_candidates and refine must be at least 1")
        self.bandwidth = bandwidth
        self.voxel_size = float(voxel_size)
        self.search_voxel = float(search_voxel or 2.5 * voxel_size)
        self.rotation_candidates = rotation_candidates
        self.min_separation = np.radians(min_separation_deg)
        self.refine = refine
        self.presence_threshold = presence_threshold
        self._g_lm = sh_coefficients(egi(model.normals, bandwidth))
        self._search_points, _, _ = voxel_downsample(model.points, self.search_voxel)
        fine_points, fine_normals, _ = voxel_downsample(
            model.points, self.voxel_size, normals=model.normals
        )
        coarse_points, coarse_normals, _ = voxel_downsample(
            model.points, 1.5 * self.voxel_size, normals=model.normals
        )
        assert fine_normals is not None and coarse_normals is not None
        self._fine_points, self._fine_normals = fine_points, fine_normals
        self._coarse_points, self._coarse_normals = coarse_points, coarse_normals
        centre = model.points.mean(axis=0)
        self.radius = float(np.linalg.norm(model.points - centre, axis=1).max())

    def estimate(
        self,
        scene: PointCloud,
        top_k: int = 5,
        viewpoints: ArrayLike | None = None,
    ) -> PoseResult:
        """Poses of the model in ``scene`` (world frame), best first.

        ``viewpoints`` are the positions (V, 3) of the cameras that saw the scene,
        used to tell which side of the model should be visible; without them one
        camera above the scene is assumed.
        """
        import time

        if not isinstance(scene, PointCloud):
            raise ShapeError(f"scene must be a spectele.PointCloud, got {type(scene).__name__}")
        if top_k < 1:
            raise OutOfRangeError(f"top_k must be at least 1, got {top_k}")
        if np.ptp(scene.points, axis=0).max() < self.search_voxel:
            raise EmptyInputError(
                f"the scene spans less than one search voxel ({self.search_voxel} m)"
            )
        cameras = self._viewpoints(scene, viewpoints)
        seconds: dict[str, float] = {}
        start = time.perf_counter()
        f_lm = sh_coefficients(egi(scene.normals, self.bandwidth))
        peaks = rotation_peaks(
            so3_correlation(f_lm, self._g_lm),
            max_peaks=self.rotation_candidates,
            min_separation=self.min_separation,
        )
        seconds["rotations"] = time.perf_counter() - start

        start = time.perf_counter()
        search_points, _, _ = voxel_downsample(scene.points, self.search_voxel)
        search = _core.TranslationSearch(search_points, self.search_voxel, self.radius)
        translations, deltas = search.place(self._search_points, peaks.rotations)
        seconds["translations"] = time.perf_counter() - start

        order = np.argsort(-deltas, kind="stable")[: self.refine]

        start = time.perf_counter()
        index = _core.SceneIndex(scene.points, scene.normals)
        ranges = np.linalg.norm(scene.points[:, None, :] - cameras[None], axis=2).min(axis=1)
        maps = DepthMaps(scene.points, cameras, 1.5 * self.voxel_size / float(np.median(ranges)))
        # Coarse ICP on every kept candidate, then fine ICP on the best few.
        coarse = []
        for k in order:
            initial = np.eye(4)
            initial[:3, :3] = peaks.rotations[k]
            initial[:3, 3] = translations[k]
            T, rmse, _, _ = index.icp(
                self._coarse_points,
                self._coarse_normals,
                initial,
                COARSE_ICP_ITERATIONS,
                2.0 * self.search_voxel,
                True,
            )
            score = self._score(index, maps, T, cameras)
            coarse.append((score, k, T))
        coarse.sort(key=lambda item: -item[0])
        candidates = []
        for rank, (score, k, T) in enumerate(coarse):
            rmse = float("nan")
            if rank < FINE_REFINEMENTS:
                T, rmse, _, _ = index.icp(
                    self._fine_points,
                    self._fine_normals,
                    T,
                    FINE_ICP_ITERATIONS,
                    2.0 * self.voxel_size,
                    True,
                )
                score = self._score(index, maps, T, cameras)
            candidates.append(
                PoseCandidate(np.asarray(T), float(score), float(deltas[k]), float(rmse))
            )
        candidates.sort(key=lambda c: -c.score)
        seconds["refinement"] = time.perf_counter() - start
        best = candidates[0]
        found = best.score >= self.presence_threshold
        warning = None
        if not found:
            warning = (
                f"object not found: the best pose explains {100 * best.score:.0f}% of the "
                f"model's visible surface (at least {100 * self.presence_threshold:.0f}% needed)"
            )
        return PoseResult(candidates[:top_k], found, self.presence_threshold, warning, seconds)

    def _score(
        self, index: _core.SceneIndex, maps: DepthMaps, T: FloatArray, cameras: FloatArray
    ) -> float:
        # Explained share of the camera-facing surface, discounted by the share
        # the cameras saw through (free space where the surface would be).
        fitness, _, _ = index.fitness(
            self._fine_points, self._fine_normals, T, cameras, 1.5 * self.voxel_size, 0.7
        )
        R, t = T[:3, :3], T[:3, 3]
        seen_through = maps.contradiction(
            self._fine_points @ R.T + t, self._fine_normals @ R.T, 2.0 * self.voxel_size
        )
        return float(fitness) * (1.0 - seen_through)

    @staticmethod
    def _viewpoints(scene: PointCloud, viewpoints: ArrayLike | None) -> FloatArray:
        if viewpoints is None:
            return np.asarray([scene.points.mean(axis=0) + [0.0, 0.0, 1.0]])
        v = np.asarray(viewpoints, dtype=np.float64)
        if v.ndim == 1:
            v = v[None, :]
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0 or not np.isfinite(v).all():
            raise ShapeError(f"viewpoints must be finite (V, 3) positions, got shape {v.shape}")
        return v


def viewpoints_of(T_world_cameras: Sequence[FloatArray]) -> FloatArray:
    """Camera positions from camera poses, for :meth:`PoseEstimator.estimate`."""
    return np.array([np.asarray(T)[:3, 3] for T in T_world_cameras])
