"""Spectral 6-DoF pose estimation of a chosen object in a scene cloud (the
paper's section "Object 3D pose estimation"), refined and scored.

1. Rotation candidates: local maxima of the SO(3) correlation of the EGIs of
   scene and model (eqs. correlation_so3 to rotation_candidates), thinned so
   that no two are closer than a minimum angle.
2. Translation per candidate: phase correlation of the scene's voxel grid (its
   spectrum computed once) with the grid of the rotated model, ranked by the
   peak height delta_max (eqs. cross_power_spectrum, optimal_transform). This
   runs coarse, over all candidates in parallel, in the Rust core.
3. Beyond the paper: delta_max alone often ranks the right pose below wrong
   ones in clutter, so every candidate is also given a quick fitness (the
   share of the model points the cameras could see, as in step 4, with a scene
   point within a search voxel at the raw pose, in one parallel call), and
   delta_max times its square picks the candidates to refine by point-to-plane
   ICP against the scene, with the model points the cameras could see from
   each start (in a heap the hidden ones pair only with other objects).
4. Each refined pose is scored by the share of the model's visible points
   (facing a camera, not hidden by the model itself or by a nearer scene
   surface in the cameras' depth maps; see ``spectral_core::visibility``) that
   the scene explains: a scene point within
   ``EXPLAINED_DISTANCE`` with an agreeing normal. The share is lowered where
   the scene's surface goes on past the model's edge (the model laid on a
   face of a bigger object; see ``spectral_core::pose_overhang``). The score
   decides presence.
5. The same overhang shows a right pose slid along its own faces, which
   point-to-plane ICP cannot see: the poses that would be found and best but
   for it are moved as far as the overhanging surface says; the moved pose,
   or the moved pose refined again, is kept if it then scores better.
6. Where no refined pose says the object is there, or the best says so
   only weakly, the next raw poses down the ranking are refined too, and
   their best is taken if it scores well above the presence threshold and
   ranks before the first refinement's best.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _core
from ..acquisition.depth_camera import camera_optics, depth_map_pixel
from ..cloud_ops import voxel_downsample
from ..errors import EmptyInputError, NonFiniteError, OutOfRangeError, ShapeError
from ..point_cloud import PointCloud
from ..spectral import egi, rotation_peaks, sh_coefficients, so3_correlation
from ..spectral._common import check_bandwidth

FloatArray = NDArray[np.float64]
IndexArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]

#: A pose scoring at least this is taken as the object being present. Chosen on
#: simulated heaps with benches/pose_accuracy.py (seeds 0-39, 6 objects per heap,
#: both object sets: 479 present and 80 absent objects): the lowest right pose
#: scored 0.744, a YCB bowl (five of the six lowest are bowls: the stereo
#: camera leaves a bowl's inside half unseen), while the best poses of absent
#: objects, with the overhang test and DEFAULT_MAX_RMSE, reached 0.72-0.92 in
#: nine of the eighty (a mustard bottle laid on a bleach bottle among them). At
#: 0.70 those nine were taken as present; at 0.74 six are, with no right pose lost.
DEFAULT_PRESENCE_THRESHOLD = 0.74
#: A right pose fits the scan to its noise; a pose pressed onto another
#: object's surface that still explains what it shows (a bottle laid on a
#: bigger bottle) leaves a larger residual. On the simulated heaps of
#: benches/pose_accuracy.py right poses stayed under 1.3 mm, while a fifth of
#: the wrong poses that scored above the threshold were over 1.5 mm.
DEFAULT_MAX_RMSE = 0.0015
#: A visible model point is explained by a scene point this close (m) with a
#: normal within NORMAL_COS: tight, because a refined right pose lies within the
#: sensor noise and sampling of the scene while a wrong one rarely does.
EXPLAINED_DISTANCE = 0.002
NORMAL_COS = 0.7
#: The default search voxel lets the model's thinnest extent span this many.
SEARCH_VOXELS_ACROSS = 5
#: Candidates refined by default, and for rod-like models (middle extent under
#: ROD_LIKE times the longest, e.g. a screwdriver): a rod's EGI is a band of
#: normals that every cylinder and box side of a heap also holds, so its right
#: rotation ranks lower among the raw candidates (on the simulated heaps of
#: benches/pose_accuracy.py, 24 found the screwdriver in 10 of 20 trials, 8 in 6).
DEFAULT_REFINEMENTS = 8
ROD_LIKE_REFINEMENTS = 24
ROD_LIKE = 0.25
#: A rod's raw pose is often flipped end for end or slid along its axis, which
#: point-to-plane ICP cannot undo (its faces all run along the axis). Each raw
#: pose of a rod-like model is tried flipped and shifted along the axis in
#: steps of ROD_AXIS_STEP search voxels up to ROD_AXIS_REACH of its length
#: each way, and the variant of best quick fitness is refined.
ROD_AXIS_STEP = 2.0
ROD_AXIS_REACH = 0.5
#: Bandwidth of the regions' SO(3) correlations: a region holds one object or
#: two, whose peaks stand out at a coarser grid (ICP takes the last degrees).
REGION_BANDWIDTH = 16
#: Translation peaks kept per rotation are at least this many search voxels apart.
TRANSLATION_PEAK_GAP = 3
#: Normals agree at the raw poses of the quick fitness within this cosine
#: (a raw pose is a search voxel and a few degrees off).
QUICK_NORMAL_COS = 0.5
#: The overhang test at the raw poses (see OVERHANG_BAND), with tolerances in
#: search voxels, and how steeply it lowers a raw pose's rank: a small model
#: laid on a bigger face explains as much of what it shows as the right pose
#: does, but the face goes on past its edge. On the simulated heaps of
#: benches/pose_accuracy.py the right raw pose of a can or a screwdriver often
#: ranked tens to a hundred places down before, among such placements.
QUICK_OVERHANG_BAND = (2.0, 5.0)
QUICK_OVERHANG_NORMAL_COS = 0.9
QUICK_OVERHANG_WEIGHT = 10.0
#: Raw poses given the quick overhang test together, down their rank order
#: before it (see PoseEstimator._rank_raw).
RAW_RANKING_BATCH = 32
#: Variants of each rod-like raw pose given the quick overhang test together
#: (see PoseEstimator._rod_variants).
ROD_VARIANT_BATCH = 4
#: Of the candidates refined, this many are the best by quick fitness alone.
QUICK_ONLY_REFINEMENTS = 2
#: Refined as well: the best raw poses before the quick overhang test. On a
#: heap of benches/pose_accuracy.py (YCB set, seed 16) the five best raw poses
#: of a bowl three quarters seen were right, 12 mm off, and the overhang of
#: its own rim past theirs ranked them 89th and below.
UNPENALISED_REFINEMENTS = 2
#: ICP iterations on every refined candidate (coarse model points), and on the
#: FINE_REFINEMENTS best of them by a score LENIENT_FACTOR times as tolerant.
#: With the default refinements that is all of them: the lenient score after
#: the coarse ICP can rank a right pose fourth (a mug in a simulated heap).
#: ICP stops where it converges; a raw pose a centimetre off in clutter can
#: take more than 8 steps (the YCB bowl of one-view heaps 1 and 3 of
#: benches/pose_accuracy.py stopped 3-8 mm short and went unfound).
COARSE_ICP_ITERATIONS = 30
FINE_ICP_ITERATIONS = 20
FINE_REFINEMENTS = 8
LENIENT_FACTOR = 1.5
#: Scene surface overhangs the posed model when it lies this far (m) past the
#: model (beyond its sampling gaps), within OVERHANG_PLANE_TOLERANCE of the
#: tangent plane of the nearest model point whose normal is within
#: OVERHANG_NORMAL_COS of its own (18 degrees: a neighbour leaning on an edge
#: seldom lines up closer). The same cosine decides which scene points the
#: model explains, the ratio's denominator.
OVERHANG_BAND = (0.005, 0.015)
OVERHANG_PLANE_TOLERANCE = 0.0025
OVERHANG_NORMAL_COS = 0.95
#: Overhanging scene points per explained one that right poses reach (noise,
#: neighbours flush with a face), and how much of the score each unit beyond it
#: takes: chosen on the simulated heaps of benches/pose_accuracy.py, where 95% of
#: right poses stay under 0.005 and a model laid on a bigger object reaches
#: 0.01-0.6 (the tail of right poses are tall ones placed some millimetres off
#: along their walls, whose rims then stand out).
OVERHANG_ALLOWANCE = 0.005
OVERHANG_WEIGHT = 40.0
#: Most rounds of sliding a pose along its faces by its overhang, and the
#: overhang and turn (rad) a pose slid over several rounds must end within to
#: keep the last (see PoseEstimator._refine): right poses slid back along a
#: big face end with none, unturned; on the simulated heaps a wrong small box
#: pressed against a neighbour crept down to 0.0048, and a wrong screwdriver
#: turned 50 degrees over 4 rounds onto a neighbour's edge.
SLIDE_ROUNDS = 6
SLID_HOME = 0.5 * OVERHANG_ALLOWANCE
SLID_TURN = np.radians(5.0)
#: Weight of the explained share of the whole model in the ranking (not in the
#: score): enough to break ties, too small to outvote the visible evidence.
TIE_BREAK_WEIGHT = 0.05
#: A pose that explains less than this share of the whole model (it hides the
#: rest inside the heap) ranks by its score scaled down in proportion: a few
#: dozen explained points are too little evidence to outrank a pose showing
#: a third of the model at a slightly lower score.
MIN_EXPLAINED_SHARE = 0.05
#: Nor does a pose under this share say the object is there, however well it
#: scores: on one-view heaps of benches/pose_accuracy.py two absent objects
#: (a bowl and a screwdriver) were posed almost wholly hidden, explaining 1.2%
#: and 2.8% of the model, while the right poses found there explained 6.4%
#: and more, and a right pose of a pitcher (a big model) in a heap of
#: benches/grasp_success.py 3.7%.
MIN_FOUND_SHARE = 0.03
#: Past a model point's edge, the model must go on flat this far (m) back for
#: its face to count as continued by overhanging scene surface: a thin shaft
#: or a rim has no face a neighbour flush with it could continue.
FACE_DEPTH = 0.008
#: Raw poses refined in a second look when the first refinement finds no pose
#: that says the object is there (see PoseEstimator._second_look), and how much
#: more than the presence threshold its best pose must score to be taken. On
#: the simulated heaps of benches/pose_accuracy.py (seeds 0-19) the second look
#: of 32 found two right poses scoring 0.87 and 0.997, and gave four absent
#: objects wrong poses scoring 0.75-0.84; 64, each with the fine ICP, found
#: two more present objects (YCB pitcher and mustard bottle, scoring 0.855
#: and 0.985) and took no absent object more for present. A rod-like model
#: (each pose also tried flipped and slid) keeps 32 and the fine ICP for the
#: best few: a thin shaft fits along many edges of a heap, and with 64 each
#: finely refined, absent screwdrivers were taken for present at 0.90-0.92
#: (YCB set, seed 38 with four views, seed 0 with one).
SECOND_LOOK = 64
ROD_SECOND_LOOK = 32
SECOND_LOOK_MARGIN = 0.11
#: A found pose scoring under this gets the second look too, and gives way to
#: a pose of it that ranks better. On the simulated heaps of
#: benches/pose_accuracy.py (seeds 0-19) five present objects were found at
#: wrong poses scoring 0.77-0.87, while 9 of 217 right poses scored under 0.9.
CONFIDENT_SCORE = 0.9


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
    explained_share: float = 0.0
    """Share of all the model's points that the scene explains, seen or not."""
    overhang: float = 0.0
    """Scene points going on past the model's edge per scene point it explains
    (see ``OVERHANG_BAND``); beyond ``OVERHANG_ALLOWANCE`` it lowers ``score``."""

    @property
    def rank_key(self) -> float:
        """What candidates are ranked by: the score, scaled down where the pose
        explains under MIN_EXPLAINED_SHARE of the whole model, and between
        near-equal scores the pose that explains more of the model overall (the
        visible side alone can look the same under different poses)."""
        evidence = min(1.0, self.explained_share / MIN_EXPLAINED_SHARE)
        return self.score * evidence + TIE_BREAK_WEIGHT * self.explained_share


@dataclass(frozen=True)
class RawCandidates:
    """The poses the translation search placed, before any refinement: what
    the refinement had to choose from (for tracing why a pose was missed)."""

    poses: FloatArray
    """(N, 4, 4) raw ``T_scene_model``: the global search's, then the regions'."""
    ranking: IndexArray
    """Indices into ``poses``, best first by the ranking that picks what to refine."""
    refined: IndexArray
    """Indices into ``poses`` of those refined (a rod-like model's each as its best
    flipped or slid variant)."""


@dataclass(frozen=True)
class PoseResult:
    """Best-first pose candidates and the presence decision."""

    candidates: list[PoseCandidate]
    found: bool
    threshold: float
    warning: str | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    raw: RawCandidates | None = None
    """With ``estimate(..., keep_raw=True)``: the raw poses and what was refined."""

    @property
    def best(self) -> PoseCandidate:
        return self.candidates[0]


class PoseEstimator:
    """Finds one object model in scene clouds. Build it once per model: the
    model's harmonic coefficients and subsampled clouds are computed here.

    ``model`` is a :class:`PointCloud` in the object's own frame. ``bandwidth``
    is that of the SO(3) correlation, ``voxel_size`` the fine resolution (ICP,
    scoring). The translation search runs at ``search_voxel`` (default: a
    fifth of the model's thinnest extent, within 1 to 2.5 x ``voxel_size``)
    over ``rotation_candidates`` rotations of the whole-scene correlation,
    keeping ``translation_peaks`` translations for each, and over
    ``region_rotations`` rotations from each scene region the size of the
    object (0 turns regions off; see ``spectral_core::pose_regions``); ``refine`` of the
    candidates are refined by ICP (default ``DEFAULT_REFINEMENTS``, or
    ``ROD_LIKE_REFINEMENTS`` for rod-like models), and the best
    ``UNPENALISED_REFINEMENTS`` before the overhang test where they are not
    among them. ``field_of_view_deg`` (horizontal,
    vertical) is that of the cameras whose poses :meth:`estimate` is given,
    ``stereo_baseline`` the distance (m) from each such camera to the second
    view of its stereo pair along its x axis (0: single-view cameras); both
    default to the cell's depth camera. The object is found where the best
    pose's score reaches ``presence_threshold`` and its ICP residual is at
    most ``max_rmse`` (m).
    """

    def __init__(
        self,
        model: PointCloud,
        bandwidth: int = 32,
        voxel_size: float = 0.004,
        *,
        search_voxel: float | None = None,
        rotation_candidates: int = 120,
        min_separation_deg: float = 8.0,
        refine: int | None = None,
        translation_peaks: int = 1,
        region_rotations: int = 5,
        field_of_view_deg: tuple[float, float] | None = None,
        stereo_baseline: float | None = None,
        presence_threshold: float = DEFAULT_PRESENCE_THRESHOLD,
        max_rmse: float = DEFAULT_MAX_RMSE,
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
        centre, axes, along_axes = _principal_axes(model)
        extents = np.sort(along_axes)
        rod_like = extents[1] < ROD_LIKE * extents[2]
        # The rod's axis (the first principal one), centroid and length along it.
        self._rod = (axes[0], centre, float(along_axes[0])) if rod_like else None
        if refine is None:
            refine = ROD_LIKE_REFINEMENTS if rod_like else DEFAULT_REFINEMENTS
        if rotation_candidates < 1 or refine < 1 or translation_peaks < 1:
            raise OutOfRangeError(
                "rotation_candidates, translation_peaks and refine must be at least 1"
            )
        self.bandwidth = bandwidth
        self.voxel_size = float(voxel_size)
        self.search_voxel = float(search_voxel or self._search_voxel_for(extents, voxel_size))
        self.rotation_candidates = rotation_candidates
        self.min_separation = np.radians(min_separation_deg)
        self.refine = refine
        self.translation_peaks = translation_peaks
        if region_rotations < 0:
            raise OutOfRangeError(f"region_rotations must be >= 0, got {region_rotations}")
        self.region_rotations = region_rotations
        self._tan_half_fov, self.stereo_baseline = camera_optics(field_of_view_deg, stereo_baseline)
        self.presence_threshold = presence_threshold
        if not (np.isfinite(max_rmse) and max_rmse > 0):
            raise OutOfRangeError(f"max_rmse must be a length > 0 (m), got {max_rmse}")
        self.max_rmse = float(max_rmse)
        self._g_lm = sh_coefficients(egi(model.normals, bandwidth))
        self.region_bandwidth = min(bandwidth, REGION_BANDWIDTH)
        self._region_g_lm = sh_coefficients(egi(model.normals, self.region_bandwidth))
        search_points, search_normals, _ = voxel_downsample(
            model.points, self.search_voxel, normals=model.normals
        )
        fine_points, fine_normals, _ = voxel_downsample(
            model.points, self.voxel_size, normals=model.normals
        )
        coarse_points, coarse_normals, _ = voxel_downsample(
            model.points, 1.5 * self.voxel_size, normals=model.normals
        )
        assert fine_normals is not None and coarse_normals is not None
        assert search_normals is not None
        self._search_points, self._search_normals = search_points, search_normals
        self._fine_points, self._fine_normals = fine_points, fine_normals
        self._coarse_points, self._coarse_normals = coarse_points, coarse_normals
        self._surface = _core.ModelSurface(model.points, model.normals)
        self._search_surface = _core.ModelSurface(search_points, search_normals)
        # About the centre of the model's bounding box, where the translation
        # search centres the model (a rod's centroid can lie far off its middle).
        centre = 0.5 * (model.points.min(axis=0) + model.points.max(axis=0))
        self.radius = float(np.linalg.norm(model.points - centre, axis=1).max())

    def estimate(
        self,
        scene: PointCloud,
        top_k: int = 5,
        viewpoints: ArrayLike | None = None,
        keep_raw: bool = False,
        crop_band: tuple[float, float] | None = None,
    ) -> PoseResult:
        """Poses of the model in ``scene`` (world frame), best first.

        ``viewpoints`` tell which parts of the model the cameras could have
        seen: the poses (V, 4, 4) ``T_world_camera`` of the cameras' optical
        frames (z forward, x right, y down; their field of view is the
        estimator's ``field_of_view_deg``), or only their positions (V, 3), then
        with an unlimited field of view. Without them one camera above the scene
        is assumed. ``keep_raw`` keeps the raw poses in the result
        (:class:`RawCandidates`). ``crop_band``: the world heights (z) ``(lo,
        hi)`` where the scan kept no point, as a scan that crops the table
        drops what lies just above it: from the table top to the crop height
        (:attr:`spectele.acquisition.Scan.crop_band`). The model's surface
        there is not expected in the scene (nor, within the inlier distance,
        below it); deeper, in the table, all of it counts against the pose.
        Without it the whole surface the cameras face is expected.
        """
        import time

        if not isinstance(scene, PointCloud):
            raise ShapeError(f"scene must be a spectele.PointCloud, got {type(scene).__name__}")
        if top_k < 1:
            raise OutOfRangeError(f"top_k must be at least 1, got {top_k}")
        band = None
        if crop_band is not None:
            lo, hi = (float(v) for v in crop_band)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
                raise OutOfRangeError(
                    f"crop_band must be finite heights (lo, hi) with lo <= hi (m), got {crop_band}"
                )
            band = (lo - EXPLAINED_DISTANCE, hi)
        if np.ptp(scene.points, axis=0).max() < self.search_voxel:
            raise EmptyInputError(
                f"the scene spans less than one search voxel ({self.search_voxel} m)"
            )
        views = self._viewpoints(scene, viewpoints)
        cameras = views[:, :3, 3] if views.ndim == 3 else views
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
        # The scene at the search resolution: the translation search's grid and
        # the quick fitness's evidence (a tenth of the points).
        coarse_scene, coarse_normals, _ = voxel_downsample(
            scene.points, self.search_voxel, normals=scene.normals
        )
        assert coarse_normals is not None
        search = _core.TranslationSearch(coarse_scene, self.search_voxel, self.radius)
        which, translations, deltas = search.place_peaks(
            self._search_points, peaks.rotations, self.translation_peaks, TRANSLATION_PEAK_GAP
        )
        placed = np.repeat(np.eye(4)[None], len(deltas), axis=0)
        placed[:, :3, :3] = peaks.rotations[which]
        placed[:, :3, 3] = translations
        # delta_max is relative to its grid: the whole scene's for the global
        # candidates, a region's for the regional ones; each set is scaled to its best.
        deltas = deltas / max(float(deltas.max()), 1e-12)
        if self.region_rotations:
            # Balls of scene points the model's size, each correlated alone
            # (see spectral_core::pose_regions), all in one parallel call.
            local, local_deltas = _core.regional_candidates(
                scene.points,
                scene.normals,
                self._region_g_lm,
                self._search_points,
                self.radius,
                self.search_voxel,
                self.region_rotations,
                self.min_separation,
            )
            if len(local_deltas):
                placed = np.concatenate([placed, local])
                deltas = np.concatenate([deltas, local_deltas / max(local_deltas.max(), 1e-12)])
        seconds["translations"] = time.perf_counter() - start

        start = time.perf_counter()
        maps = _core.DepthMaps(
            scene.points,
            views,
            depth_map_pixel(scene.points, cameras, self.voxel_size),
            self._tan_half_fov,
            self.stereo_baseline,
            band,
        )
        # The quick fitness is the score at the raw pose, against the scene at
        # the search resolution. It judges only what the cameras could see: in
        # a heap, neighbours hide half of the right pose's facing surface, none
        # of a wrong pose laid on a bare face.
        # Without known cameras every side of the model may have been seen.
        quick_maps = maps
        if viewpoints is None:
            around = self._all_around(scene)
            pixel = depth_map_pixel(scene.points, around, self.voxel_size)
            quick_maps = _core.DepthMaps(scene.points, around, pixel, self._tan_half_fov, 0.0, band)
        coarse_index = _core.SceneIndex(coarse_scene, coarse_normals)
        quick = self._quick_score(coarse_index, quick_maps, placed)
        # The refined are the first of by_both, with the best by fitness alone
        # among them: at most `refine` of by_both are needed.
        unpenalised = quick * quick * deltas
        by_both = self._rank_raw(
            coarse_index, placed, unpenalised, len(placed) if keep_raw else self.refine
        )
        # The best few by fitness alone join in: delta_max favours clutter that
        # happens to correlate, fitness alone favours the object's own shape.
        by_fitness = np.argsort(-quick, kind="stable")[:QUICK_ONLY_REFINEMENTS]
        keep = max(self.refine - QUICK_ONLY_REFINEMENTS, 1)
        order = list(dict.fromkeys([*by_both[:keep], *by_fitness, *by_both[keep:]]))
        order = order[: self.refine]
        # And the best few before the overhang test: a right raw pose a search
        # voxel or two off can overhang its own object, whose surface goes on
        # past the model's misplaced edge (a bowl's rim).
        by_unpenalised = np.argsort(-unpenalised, kind="stable")[:UNPENALISED_REFINEMENTS]
        chosen = set(order)
        order += [i for i in by_unpenalised if i not in chosen]
        raw = placed[order]
        if self._rod is not None:
            raw = self._rod_variants(coarse_index, quick_maps, raw)
        seconds["ranking"] = time.perf_counter() - start

        start = time.perf_counter()
        index = _core.SceneIndex(scene.points, scene.normals)
        candidates = self._refine(index, maps, raw, np.asarray(order), deltas)
        looked: list[int] = []
        if not self._found(candidates[0]) or candidates[0].score < CONFIDENT_SCORE:
            second, looked = self._second_look(
                (coarse_index, quick_maps),
                (index, maps),
                placed,
                unpenalised,
                deltas,
                order,
            )
            # Lower in the raw ranking, a pose is less likely right a priori,
            # so it must explain more of what the cameras saw.
            if (
                second
                and self._found(second[0])
                and second[0].score >= self.presence_threshold + SECOND_LOOK_MARGIN
            ):
                candidates = sorted(candidates + second, key=self._rank, reverse=True)
        seconds["refinement"] = time.perf_counter() - start
        best = candidates[0]
        found = self._found(best)
        warning = None if found else self._not_found_warning(best)
        kept_raw = (
            RawCandidates(placed, by_both, np.asarray([*order, *looked], dtype=np.intp))
            if keep_raw
            else None
        )
        return PoseResult(
            candidates[:top_k], found, self.presence_threshold, warning, seconds, kept_raw
        )

    def _second_look(
        self,
        coarse: tuple[_core.SceneIndex, _core.DepthMaps],
        fine: tuple[_core.SceneIndex, _core.DepthMaps],
        placed: FloatArray,
        unpenalised: FloatArray,
        deltas: FloatArray,
        refined: list[int],
    ) -> tuple[list[PoseCandidate], list[int]]:
        """The next SECOND_LOOK raw poses (ROD_SECOND_LOOK for a rod-like
        model) down the ranking after those ``refined``, refined, best first,
        with their indices in ``placed``.

        For when the first refinement finds no pose that says the object is
        there, or one scoring under CONFIDENT_SCORE: in clutter the right raw
        pose can rank a few tens down (on the simulated heaps of
        benches/pose_accuracy.py, 8th to 35th for most of those missed). Only
        estimates that find nothing, or little, pay for it."""
        coarse_index, quick_maps = coarse
        look = SECOND_LOOK if self._rod is None else ROD_SECOND_LOOK
        wanted = len(refined) + look
        ranked = self._rank_raw(coarse_index, placed, unpenalised, wanted)
        done = set(refined)
        more = [int(i) for i in ranked[:wanted] if i not in done][:look]
        if not more:
            return [], []
        raw = placed[more]
        # Every pose gets the fine ICP: a right raw pose a centimetre off can
        # end the coarse ICP 8 mm off, explaining too little at the lenient
        # tolerance to rank among the best few (a YCB mustard bottle, seed 17).
        fine_count = len(raw)
        if self._rod is not None:
            raw = self._rod_variants(coarse_index, quick_maps, raw)
            fine_count = FINE_REFINEMENTS
        return self._refine(*fine, raw, np.asarray(more), deltas, fine_count), more

    def _refine(
        self,
        index: _core.SceneIndex,
        maps: _core.DepthMaps,
        raw: FloatArray,
        kept: IndexArray,
        deltas: FloatArray,
        fine_count: int = FINE_REFINEMENTS,
    ) -> list[PoseCandidate]:
        """The raw poses ``raw`` (K, 4, 4; the ``kept`` of the placed ones,
        whose ``deltas`` they carry) refined, scored and ranked best first;
        the ``fine_count`` best after the coarse ICP get the fine ICP too."""
        coarse = self._coarse_points, self._coarse_normals
        fine = self._fine_points, self._fine_normals
        tolerance = 2.0 * self.voxel_size
        # Coarse ICP on every kept candidate, scored leniently (they are still a
        # millimetre or two off); fine ICP on the best few; all scored strictly.
        # Each step runs over the candidates in parallel.
        T, rmse = self._icp_seen(
            index, maps, coarse, raw, COARSE_ICP_ITERATIONS, 2.0 * self.search_voxel
        )
        lenient, _ = index.scores(
            *coarse, T, maps, LENIENT_FACTOR * EXPLAINED_DISTANCE, NORMAL_COS, tolerance
        )
        ranked = np.argsort(-lenient, kind="stable")
        T, rmse, kept = T[ranked], rmse[ranked], kept[ranked]
        T[:fine_count], rmse[:fine_count] = self._icp_seen(
            index, maps, fine, T[:fine_count], FINE_ICP_ITERATIONS, 2.0 * self.voxel_size
        )
        score, share = index.scores(*fine, T, maps, EXPLAINED_DISTANCE, NORMAL_COS, tolerance)
        overhang, reach = self._overhang(index, T)
        # Point-to-plane ICP cannot see a pose slid along the model's own faces;
        # the scene's faces going on past its edge do. The poses that would be
        # found and best but for their overhang are moved as far as the scene
        # says, and kept where they then score better. A move goes at most the
        # overhang band's width, and ICP pulls it partly back, so the moves go
        # on while they score better or, scoring the same, overhang less: a
        # pose slid centimetres along a big face takes several (its score stays
        # penalised to nothing until the last). Only a pose so brought home
        # (within SLID_HOME of overhang, turned at most SLID_TURN) keeps the
        # last move: the others keep the first where it scores better, as a
        # wrong pose pressed against a neighbour creeps to just under the
        # allowance, or turns on its way to a place no ranking chose.
        penalised = _penalised(score, overhang)
        to_slide = np.flatnonzero(
            (score >= max(self.presence_threshold, float(penalised.max())))
            & (overhang > OVERHANG_ALLOWANCE)
        )
        if len(to_slide):
            start = _Slid(*(v[to_slide] for v in (T, rmse, score, share, overhang, reach)))
            last = start
            first: _Slid | None = None
            # Only the poses still making progress move on.
            moving = np.arange(len(to_slide))
            for _ in range(SLIDE_ROUNDS):
                current = last.take(moving)
                moved = self._slid(index, maps, fine, current)
                gain = moved.penalised() - current.penalised()
                if first is None:
                    first = moved.where(gain > 0, start)
                progress = (gain > 0) | ((gain == 0) & (moved.overhang < current.overhang))
                last = last.put(moving[progress], moved.take(progress))
                moving = moving[progress]
                if not len(moving):
                    break
            assert first is not None
            turned = _angle_between(last.T[:, :3, :3], start.T[:, :3, :3])
            settled = (
                (last.overhang <= SLID_HOME)
                & (turned <= SLID_TURN)
                & (last.penalised() > start.penalised())
            )
            chosen = last.where(settled, first)
            T[to_slide], rmse[to_slide], score[to_slide] = chosen.T, chosen.rmse, chosen.score
            share[to_slide], overhang[to_slide] = chosen.share, chosen.overhang
        score = _penalised(score, overhang)
        candidates = [
            PoseCandidate(
                T[i].copy(),
                float(score[i]),
                float(deltas[k]),
                float(rmse[i]),
                float(share[i]),
                float(overhang[i]),
            )
            for i, k in enumerate(kept)
        ]
        candidates.sort(key=self._rank, reverse=True)
        return candidates

    def _slid(
        self,
        index: _core.SceneIndex,
        maps: _core.DepthMaps,
        fine: tuple[FloatArray, FloatArray],
        poses: _Slid,
    ) -> _Slid:
        """``poses`` moved as far as their overhang's reach says, each either
        as moved or refined again after, whichever scores better, then
        overhangs less: where the faces that fix the slide are hidden, ICP can
        pull it back to a neighbour flush with the model's end (a can lying
        against a bowl)."""
        tolerance = 2.0 * self.voxel_size
        slid = poses.T.copy()
        slid[:, :3, 3] += _slide(poses.reach)
        refined, refined_rmse = self._icp_seen(
            index, maps, fine, slid, FINE_ICP_ITERATIONS, 2.0 * self.voxel_size
        )
        T = np.concatenate([slid, refined])
        score, share = index.scores(*fine, T, maps, EXPLAINED_DISTANCE, NORMAL_COS, tolerance)
        overhang, reach = self._overhang(index, T)
        # A slide along the model's own faces keeps the residual it had.
        both = _Slid(T, np.concatenate([poses.rmse, refined_rmse]), score, share, overhang, reach)
        count = len(poses.T)
        as_moved = _Slid(*(v[:count] for v in both))
        again = _Slid(*(v[count:] for v in both))
        gain = again.penalised() - as_moved.penalised()
        return again.where(
            (gain > 0) | ((gain == 0) & (again.overhang < as_moved.overhang)), as_moved
        )

    def _rank(self, candidate: PoseCandidate) -> tuple[bool, float]:
        """What refined poses sort by: poses that fit the scan loosely (or
        found nothing to pair with) last, then by their rank key."""
        return (candidate.rmse <= self.max_rmse, candidate.rank_key)

    def _not_found_warning(self, best: PoseCandidate) -> str:
        """Why ``best`` does not say the object is there, for the operator:
        the first of the tests of ``_found`` it fails."""
        explains = (
            f"object not found: the best pose explains {100 * best.score:.0f}% of the "
            f"model's visible surface"
        )
        if best.score < self.presence_threshold:
            return f"{explains} (at least {100 * self.presence_threshold:.0f}% needed)"
        if best.rmse > self.max_rmse:
            return (
                f"{explains}, but fits the scan with a residual of {1e3 * best.rmse:.1f} mm "
                f"(at most {1e3 * self.max_rmse:.1f} mm for a right pose)"
            )
        return (
            f"{explains}, but that is {100 * best.explained_share:.1f}% of the whole model, "
            f"the rest hidden in the heap (at least {100 * MIN_FOUND_SHARE:.0f}% needed)"
        )

    def _found(self, candidate: PoseCandidate) -> bool:
        """Whether a pose says the object is there."""
        return (
            candidate.score >= self.presence_threshold
            and candidate.rmse <= self.max_rmse
            and candidate.explained_share >= MIN_FOUND_SHARE
        )

    def _rod_variants(
        self, coarse_index: _core.SceneIndex, maps: _core.DepthMaps, T: FloatArray
    ) -> FloatArray:
        """Each raw pose (K, 4, 4) of a rod-like model replaced by the best by
        quick fitness of itself, flipped end for end, and both shifted along
        the rod's axis (see ROD_AXIS_STEP)."""
        assert self._rod is not None
        axis, centre, length = self._rod
        step = ROD_AXIS_STEP * self.search_voxel
        reach = int(ROD_AXIS_REACH * length / step)
        shifts = step * np.arange(-reach, reach + 1)
        flipped = T @ _half_turn_across(axis, centre)
        variants = []
        for base in (T, flipped):
            along = base[:, :3, :3] @ axis
            moved = np.repeat(base[:, None], len(shifts), axis=1)
            moved[:, :, :3, 3] += shifts[None, :, None] * along[:, None, :]
            variants.append(moved)
        every = np.concatenate(variants, axis=1)
        count, per_pose = every.shape[:2]
        quick = self._quick_score(coarse_index, maps, every.reshape(-1, 4, 4))
        quick = quick.reshape(count, per_pose)
        # As in _rank_raw, the overhang factor only lowers a variant's value:
        # each pose's variants are tested down their quick order, a few at a
        # time, until the best value beats every variant not yet tested.
        by_quick = np.argsort(-quick, axis=1, kind="stable")
        value = np.full((count, per_pose), -np.inf)
        rows = np.arange(count)
        tested = 0
        while len(rows) and tested < per_pose:
            cols = by_quick[rows, tested : tested + ROD_VARIANT_BATCH]
            picked = every[rows[:, None], cols]
            factor = self._quick_factor(coarse_index, picked.reshape(-1, 4, 4))
            value[rows[:, None], cols] = quick[rows[:, None], cols] * factor.reshape(cols.shape)
            tested += cols.shape[1]
            if tested < per_pose:
                untested = quick[rows, by_quick[rows, tested]]
                rows = rows[value[rows].max(axis=1) <= untested]
        # Ties go to the first variant, as np.argmax over all of them would.
        best = np.argmax(value, axis=1)
        chosen: FloatArray = every[np.arange(count), best]
        return chosen

    def _icp_seen(
        self,
        index: _core.SceneIndex,
        maps: _core.DepthMaps,
        cloud: tuple[FloatArray, FloatArray],
        T: FloatArray,
        iterations: int,
        distance: float,
    ) -> tuple[FloatArray, FloatArray]:
        """ICP from each of ``T`` with the model points the cameras could see
        there: the hidden ones pair only with other objects' surfaces."""
        return index.icp_batch_seen(
            *cloud, T, maps, 2.0 * self.voxel_size, iterations, distance, True
        )

    def _overhang(self, index: _core.SceneIndex, T: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Overhanging per explained scene point of each pose, and the mean
        reach (K, 3) of the overhanging points past the model's edge."""
        overhanging, explained, reach = self._surface.overhang(
            index,
            T,
            EXPLAINED_DISTANCE,
            OVERHANG_BAND,
            OVERHANG_PLANE_TOLERANCE,
            OVERHANG_NORMAL_COS,
            FACE_DEPTH,
        )
        return overhanging / np.maximum(explained, 1), reach

    def _rank_raw(
        self, coarse_index: _core.SceneIndex, T: FloatArray, unpenalised: FloatArray, needed: int
    ) -> IndexArray:
        """Raw poses (K, 4, 4) best first by their ``unpenalised`` rank value
        times their quick overhang factor, exact for the first ``needed``.

        The factor only lowers a value, so the overhang test (the dear part)
        runs in batches down the unpenalised order and stops once the
        ``needed``-th best penalised value beats every pose not yet tested;
        those follow in their unpenalised order."""
        by_bound = np.argsort(-unpenalised, kind="stable")
        value = np.full(len(T), -np.inf)
        batch = max(2 * needed, RAW_RANKING_BATCH)
        tested = 0
        while tested < len(T):
            chunk = by_bound[tested : tested + batch]
            value[chunk] = unpenalised[chunk] * self._quick_factor(coarse_index, T[chunk])
            tested += len(chunk)
            if needed <= tested < len(T):
                best = np.sort(value[by_bound[:tested]])[::-1]
                if best[needed - 1] > unpenalised[by_bound[tested]]:
                    break
        # Equal values in the order of the pose indices, as one stable sort would.
        done = by_bound[:tested]
        ranked: IndexArray = np.concatenate(
            [done[np.lexsort((done, -value[done]))], by_bound[tested:]]
        )
        return ranked

    def _quick_score(
        self, coarse_index: _core.SceneIndex, maps: _core.DepthMaps, T: FloatArray
    ) -> FloatArray:
        """The quick fitness of raw poses (K, 4, 4): their score with model and
        scene at the search resolution."""
        sv = self.search_voxel
        quick, _ = coarse_index.scores(
            self._search_points, self._search_normals, T, maps, sv, QUICK_NORMAL_COS, 2.0 * sv
        )
        return quick

    def _quick_factor(self, coarse_index: _core.SceneIndex, T: FloatArray) -> FloatArray:
        """The factor (K,) by which the overhang of raw poses lowers their rank."""
        factor: FloatArray = np.exp(-QUICK_OVERHANG_WEIGHT * self._quick_overhang(coarse_index, T))
        return factor

    def _quick_overhang(self, coarse_index: _core.SceneIndex, T: FloatArray) -> FloatArray:
        """Overhanging per explained scene point of raw poses (a search voxel
        and a few degrees off), model and scene at the search resolution."""
        sv = self.search_voxel
        inner, outer = QUICK_OVERHANG_BAND
        overhanging, explained, _ = self._search_surface.overhang(
            coarse_index, T, sv, (inner * sv, outer * sv), sv, QUICK_OVERHANG_NORMAL_COS, FACE_DEPTH
        )
        fraction: FloatArray = overhanging / np.maximum(explained, 1)
        return fraction

    @staticmethod
    def _search_voxel_for(extents: FloatArray, voxel_size: float) -> float:
        # Coarse enough to be fast, fine enough that the model's thinnest
        # extent spans SEARCH_VOXELS_ACROSS voxels (a tuna can, a screwdriver).
        thinnest = float(extents[0])
        return float(np.clip(thinnest / SEARCH_VOXELS_ACROSS, voxel_size, 2.5 * voxel_size))

    @staticmethod
    def _all_around(scene: PointCloud) -> FloatArray:
        centre = scene.points.mean(axis=0)
        reach = 10.0 * float(np.ptp(scene.points, axis=0).max())
        around: FloatArray = centre + reach * np.vstack([np.eye(3), -np.eye(3)])
        return around

    @staticmethod
    def _viewpoints(scene: PointCloud, viewpoints: ArrayLike | None) -> FloatArray:
        if viewpoints is None:
            return np.asarray([scene.points.mean(axis=0) + [0.0, 0.0, 1.0]])
        v = np.asarray(viewpoints, dtype=np.float64)
        if v.ndim == 1:
            v = v[None, :]
        if v.ndim == 2 and v.shape == (4, 4):
            v = v[None]
        poses = v.ndim == 3 and v.shape[1:] == (4, 4)
        if not (poses or (v.ndim == 2 and v.shape[1] == 3)) or len(v) == 0:
            raise ShapeError(
                "viewpoints must be camera poses (V, 4, 4) or positions (V, 3), "
                f"got shape {v.shape}"
            )
        if not np.isfinite(v).all():
            raise NonFiniteError("viewpoints contain NaN or infinite values")
        return v


def _half_turn_across(axis: FloatArray, centre: FloatArray) -> FloatArray:
    """The 4x4 half turn about a line through ``centre`` square to ``axis``
    (model frame): the model flipped end for end in place."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    across = np.cross(axis, helper)
    across /= np.linalg.norm(across)
    turn = np.eye(4)
    turn[:3, :3] = 2.0 * np.outer(across, across) - np.eye(3)
    turn[:3, 3] = centre - turn[:3, :3] @ centre
    return turn


def _principal_axes(model: PointCloud) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The model's centroid, its principal axes (rows, largest variance first)
    and its extents (m) along them."""
    centre: FloatArray = model.points.mean(axis=0)
    centred = model.points - centre
    axes: FloatArray = np.linalg.svd(centred, full_matrices=False)[2]
    extents: FloatArray = np.ptp(centred @ axes.T, axis=0)
    return centre, axes, extents


def _slide(reach: FloatArray) -> FloatArray:
    """How far to move poses (K, 3) whose overhanging points have the mean
    ``reach`` past the model's edge: those points spread from the band's inner
    distance to the slide, so the slide is about twice the mean less that."""
    length = np.linalg.norm(reach, axis=1, keepdims=True)
    inner, outer = OVERHANG_BAND
    wanted = np.clip(2.0 * length - inner, length, outer)
    slide: FloatArray = reach * np.divide(
        wanted, length, out=np.ones_like(length), where=length > 0
    )
    return slide


class _Slid(NamedTuple):
    """Poses being slid by their overhang (K of each): poses, ICP residuals,
    scores, explained shares, overhangs and their mean reaches (K, 3)."""

    T: FloatArray
    rmse: FloatArray
    score: FloatArray
    share: FloatArray
    overhang: FloatArray
    reach: FloatArray

    def penalised(self) -> FloatArray:
        """Their scores lowered by their overhang (see :func:`_penalised`)."""
        return _penalised(self.score, self.overhang)

    def take(self, which: IndexArray | BoolArray) -> _Slid:
        """The poses ``which`` selects."""
        return _Slid(*(v[which] for v in self))

    def put(self, which: IndexArray, poses: _Slid) -> _Slid:
        """These poses with those at ``which`` replaced by ``poses``."""
        replaced = _Slid(*(v.copy() for v in self))
        for values, new in zip(replaced, poses, strict=True):
            values[which] = new
        return replaced

    def where(self, mask: BoolArray, other: _Slid) -> _Slid:
        """These poses where ``mask`` holds, ``other`` elsewhere."""
        return _Slid(
            *(
                np.where(mask.reshape(-1, *[1] * (a.ndim - 1)), a, b)
                for a, b in zip(self, other, strict=True)
            )
        )


def _angle_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Rotation angles (rad) between the rotations (K, 3, 3) ``a`` and ``b``."""
    cos = (np.einsum("kij,kij->k", a, b) - 1.0) / 2.0
    angle: FloatArray = np.arccos(np.clip(cos, -1.0, 1.0))
    return angle


def _penalised(score: FloatArray, overhang: FloatArray) -> FloatArray:
    """The visible-surface score lowered by the overhang beyond its allowance."""
    factor = np.clip(1.0 - OVERHANG_WEIGHT * (overhang - OVERHANG_ALLOWANCE), 0.0, 1.0)
    penalised: FloatArray = score * factor
    return penalised


def viewpoints_of(T_world_cameras: Sequence[FloatArray]) -> FloatArray:
    """Camera poses (V, 4, 4) as :meth:`PoseEstimator.estimate` takes them."""
    return np.array([np.asarray(T, dtype=np.float64) for T in T_world_cameras])
