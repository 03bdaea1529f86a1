"""Type stubs of the native module ``spectele._core`` (the pyo3 layer).

These functions take already-validated, C-contiguous float64/complex128
arrays; the public, documented API is :mod:`spectele.spectral`.
"""

import numpy as np
from numpy.typing import NDArray

_F64 = NDArray[np.float64]
_C128 = NDArray[np.complex128]
_I64 = NDArray[np.int64]
_Vec3 = tuple[float, float, float]
_Idx3 = tuple[int, int, int]
_Peak = tuple[_Vec3, _Vec3, float, _Idx3]

def sh_coefficients(grid: _F64) -> _C128: ...
def sh_synthesis(coefficients: _C128) -> _F64: ...
def so3_correlation(f_lm: _C128, g_lm: _C128) -> _F64: ...
def wigner_d(l: int, beta: float) -> _F64: ...  # noqa: E741
def wigner_d_grid(l: int, bandwidth: int) -> _F64: ...  # noqa: E741
def egi(normals: _F64, bandwidth: int) -> _F64: ...
def begi(normals: _F64, bandwidth: int) -> tuple[_F64, _I64, _I64]: ...
def rotation_peaks(
    correlation: _F64, threshold: float, max_peaks: int, min_separation: float, refine: bool
) -> tuple[_F64, _F64, _F64, _I64]: ...
def voxel_grid_covering(
    points: _F64, resolution: float, padding_voxels: int
) -> tuple[_Vec3, _Idx3]: ...
def voxelize(points: _F64, origin: _Vec3, resolution: float, shape: _Idx3) -> tuple[_F64, int]: ...
def phase_correlation(f: _F64, g: _F64, resolution: float) -> _Peak: ...

class PhaseCorrelator:
    def __init__(self, scene: _F64, resolution: float) -> None: ...
    def correlate(self, model: _F64) -> _Peak: ...
    @property
    def shape(self) -> _Idx3: ...

# Point-cloud operations (crates/spectele_py/src/cloud.rs).
def nearest_distances(query: _F64, reference: _F64) -> _F64: ...
def surface_distances(
    query: _F64, points: _F64, normals: _F64, radius: float | None = None
) -> _F64: ...
def estimate_normals(points: _F64, k: int, viewpoints: _F64, view_index: _I64) -> _F64: ...
def voxel_downsample(
    points: _F64, voxel: float, normals: _F64 | None = None, view_index: _I64 | None = None
) -> tuple[_F64, _F64 | None, _I64 | None]: ...

class TranslationSearch:
    def __init__(self, scene_points: _F64, resolution: float, model_radius: float) -> None: ...
    def place(self, model_points: _F64, rotations: _F64) -> tuple[_F64, _F64]: ...
    def place_peaks(
        self, model_points: _F64, rotations: _F64, peaks: int = 2, min_separation: int = 3
    ) -> tuple[NDArray[np.uintp], _F64, _F64]:
        """(rotation_index, translations, delta_max), up to ``peaks`` per rotation."""
    @property
    def grid(self) -> tuple[_Vec3, float, _Idx3]: ...

# Regional pose candidates (crates/spectele_py/src/pose_regions.rs).
def regional_candidates(
    scene_points: _F64,
    scene_normals: _F64,
    model_lm: NDArray[np.complex128],
    model_points: _F64,
    radius: float,
    search_voxel: float,
    rotations_per_region: int,
    min_separation: float,
) -> tuple[_F64, _F64]:
    """(poses (K, 4, 4) T_scene_model, delta_max (K,)) from scene balls of the model's size."""

# Cameras' depth maps (crates/spectele_py/src/visibility.rs).
class DepthMaps:
    """Per-camera depth maps of a scene cloud, pixels of ``pixel`` radians."""

    def __init__(
        self,
        scene_points: _F64,
        cameras: _F64,
        pixel: float,
        tan_half_fov: tuple[float, float],
        stereo_baseline: float = 0.0,
        crop_band: tuple[float, float] | None = None,
        backdrop_points: _F64 | None = None,
        removed_points: _F64 | None = None,
    ) -> None: ...
    def visible(self, points: _F64, normals: _F64, tolerance: float) -> NDArray[np.bool_]:
        """Which posed model points (world frame) some camera could see."""

# Pose refinement and scoring (crates/spectele_py/src/pose.rs).
class SceneIndex:
    """A scene's points, unit normals and kd-tree, shared by many ICP runs and scores."""

    def __init__(self, points: _F64, normals: _F64) -> None: ...
    def icp(
        self,
        model_points: _F64,
        model_normals: _F64,
        initial: _F64,
        max_iterations: int = 30,
        max_distance: float = 0.01,
        shrink: bool = False,
        convergence_translation: float = 1e-5,
        convergence_rotation: float = 1e-5,
    ) -> tuple[_F64, float, float, int]:
        """Point-to-plane ICP from ``initial`` (T_scene_model).

        Returns (T, rmse, inlier_fraction, iterations).
        """
    def fitness(
        self,
        model_points: _F64,
        model_normals: _F64,
        transform: _F64,
        viewpoints: _F64,
        inlier_distance: float = 0.005,
        normal_cos: float = 0.7,
    ) -> tuple[float, int, int]:
        """Visible-surface fitness of ``transform``: (fitness, facing, explained)."""
    def fitness_batch(
        self,
        model_points: _F64,
        model_normals: _F64,
        transforms: _F64,
        viewpoints: _F64,
        inlier_distance: float = 0.005,
        normal_cos: float = 0.7,
    ) -> _F64:
        """Visible-surface fitness of each of ``transforms`` (K, 4, 4): (K,) values."""
    def icp_batch(
        self,
        model_points: _F64,
        model_normals: _F64,
        initials: _F64,
        max_iterations: int = 30,
        max_distance: float = 0.01,
        shrink: bool = False,
    ) -> tuple[_F64, _F64]:
        """ICP from each of ``initials`` (K, 4, 4) in parallel: (T (K, 4, 4), rmse (K,))."""
    def icp_batch_seen(
        self,
        model_points: _F64,
        model_normals: _F64,
        initials: _F64,
        maps: DepthMaps,
        depth_tolerance: float,
        max_iterations: int = 30,
        max_distance: float = 0.01,
        shrink: bool = False,
    ) -> tuple[_F64, _F64]:
        """As ``icp_batch``, each run with only the model points ``maps`` say the
        cameras could see from its start."""
    def scores(
        self,
        model_points: _F64,
        model_normals: _F64,
        transforms: _F64,
        maps: DepthMaps,
        inlier_distance: float,
        normal_cos: float,
        depth_tolerance: float,
    ) -> tuple[_F64, _F64]:
        """(score (K,), explained share (K,)) of each pose: the explained share of the
        points ``maps`` say were seen or that are explained, and of all points."""
    def explained(
        self,
        model_points: _F64,
        model_normals: _F64,
        transform: _F64,
        inlier_distance: float = 0.005,
        normal_cos: float = 0.7,
    ) -> NDArray[np.bool_]:
        """Per model point: a scene point within ``inlier_distance`` agrees with it."""
    def __len__(self) -> int: ...

# Reverse evidence against a pose (crates/spectele_py/src/overhang.rs).
class ModelSurface:
    """A model's surface indexed once in its own frame."""

    def __init__(self, points: _F64, normals: _F64) -> None: ...
    def overhang(
        self,
        scene: SceneIndex,
        transforms: _F64,
        explained_distance: float,
        band: tuple[float, float],
        plane_tolerance: float,
        normal_cos: float,
        face_depth: float,
    ) -> tuple[NDArray[np.uint64], NDArray[np.uint64], _F64]:
        """Per pose: scene points going on past the model's edge (where the
        model goes on flat ``face_depth`` behind it), those it explains, and the
        mean offset (K, 3; scene frame, m; zero where nothing overhangs) of the
        former past the edge, along the model's faces."""
    def __len__(self) -> int: ...

# The haptic loop (crates/spectele_py/src/haptic.rs).
class GraspIndex:
    """Grasp poses (N, 4, 4) and scores (N,) indexed by position."""

    def __init__(self, poses: _F64, scores: _F64) -> None: ...
    def rerank(self, T_world_hand: _F64, k: int) -> tuple[_I64, _F64, _F64]:
        """(indices, r_i', d_r) of the k nearest grasps, best first."""
    def __len__(self) -> int: ...

class HapticController:
    def __init__(self, config_json: str) -> None: ...
    def set_grasps(self, index: GraspIndex) -> None: ...
    def clear_grasps(self) -> None: ...
    def set_path(self, waypoints: _F64) -> None: ...
    def clear_path(self) -> None: ...
    guidance: bool
    @property
    def passivity_energy(self) -> float | None: ...
    def step(
        self, T_base_handle: _F64, device_twist: _F64, T_world_ee: _F64, robot_twist: _F64
    ) -> tuple[_F64, _F64, str, int, float, float]:
        """(device wrench, robot wrench, mode, best grasp or -1, its score, path s or NaN)."""

class HapticLoop:
    def __init__(self, config_json: str) -> None: ...
    def start(self) -> None: ...
    def stop(self) -> str: ...
    @property
    def running(self) -> bool: ...
    guidance: bool
    def set_grasps(self, index: GraspIndex) -> None: ...
    def clear_grasps(self) -> None: ...
    def set_path(self, waypoints: _F64) -> None: ...
    def clear_path(self) -> None: ...
    def statistics(self) -> tuple[str, str, int, float, float]:
        """(summary JSON, mode, best grasp or -1, its score, path s or NaN)."""

# Grasp planning (crates/spectele_py/src/grasp.rs).
_Gripper = tuple[float, float, float, float, float, tuple[float, float, float]]
_Table = tuple[tuple[float, float, float], float]

def plan_grasps(
    object_points: _F64,
    object_normals: _F64,
    scene_points: _F64 | None,
    gripper: _Gripper,
    table: _Table | None = None,
    *,
    bandwidth: int = 16,
    correlation_threshold: float = 0.5,
    rotations_about_axis: int = 24,
    friction: float = 0.5,
    slide_step: float = 0.002,
    max_slides: int = 20,
    max_side_slides: int = 3,
    pad_margin: float = 0.002,
    palm_clearance: float = 0.005,
    contact_tolerance: float = 0.001,
    pregrasp_margin: float = 0.01,
    min_pregrasp_margin: float = 0.002,
    approach_distance: float = 0.1,
    foreign_clearance: float = 0.002,
    occluded_clearance: float = 0.0045,
    table_clearance: float = 0.005,
    reject_foreign_between_pads: bool = True,
    object_tolerance: float = 0.002,
    locomo_radius: float = 0.008,
    locomo_sigma: float = 0.3,
    merge_distance: float = 0.002,
    merge_angle: float = 0.08726646259971647,
    collision_cell: float = 0.004,
    com_sigma: float = 0.05,
    approach_weight: float = 1.0,
    centring_weight: float = 1.0,
    seen_contact: float | None = 0.004,
    max_grasps: int = 0,
    obstacle_points: _F64 | None = None,
) -> tuple[_F64, _F64, _F64, _F64, _F64, str | None, dict[str, int]]:
    """(poses, widths, scores, contacts, normals, reason, stats) of the planned grasps."""

def unobserved_points(
    maps: DepthMaps,
    lo: tuple[float, float, float],
    hi: tuple[float, float, float],
    spacing: float,
    tolerance: float,
    target_points: _F64 | None = None,
    target_normals: _F64 | None = None,
    target_margin: float = 0.0,
    shadow_reach: float = 0.0,
    others: DepthMaps | None = None,
    other_points: _F64 | None = None,
    neighbour_clearance: float | None = None,
    table_height: float | None = None,
    support_gap: float | None = None,
    other_normals: _F64 | None = None,
    front_reach: float | None = None,
) -> _F64:
    """Grid points (M, 3) of the box hidden in the views of ``maps``, less the target's,
    those within ``front_reach`` of it in front of the nearest ``other_points`` (their
    outward ``other_normals``), and, within ``shadow_reach`` of it, those not hidden in
    ``others``, and beyond it those not hidden in ``others`` farther than
    ``neighbour_clearance`` from ``other_points``; by the shadow rules none beneath the
    underside of a target that does not rest on the table alone (its centroid not over
    its points within ``support_gap`` of ``table_height``)."""

def check_grasp(
    scene_points: _F64,
    pose: _F64,
    width: float,
    gripper: _Gripper,
    table: _Table | None = None,
    occluded_points: _F64 | None = None,
    *,
    contact_tolerance: float = 0.001,
    pregrasp_margin: float = 0.01,
    min_pregrasp_margin: float = 0.002,
    approach_distance: float = 0.1,
    occluded_clearance: float = 0.0045,
) -> tuple[bool, bool, bool, bool, bool]:
    """(palm, finger 0, finger 1, foreign between pads, table) collisions of one grasp."""
