"""The Open3D baseline the pose-accuracy bench compares against: FPFH features and
RANSAC global registration (mutual filter, edge-length and distance checkers,
100k iterations / 0.999 confidence) refined by point-to-plane ICP.

Open3D is a benchmark-only extra, not a dependency of spectele: ``pip install open3d``
(on Linux its wheel also needs libusb, e.g. ``apt-get install libusb-1.0-0``). It is
imported lazily, so this module imports without it.

Used by ``benches/pose_accuracy.py``. Run on its own to compare a few settings on a
couple of heaps (the settings the bench uses were picked this way)::

    python benches/open3d_baseline.py [--heaps 3] [--objects 6] [--views 4]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

INSTALL_HINT = (
    "Open3D is not installed, so the baseline is skipped. Install it with "
    "`pip install open3d` (benchmark-only; on Linux it also needs libusb: "
    "`apt-get install libusb-1.0-0`)."
)

#: Voxel edge the bench uses for these objects (m); see DEFAULT_SETTINGS.
DEFAULT_VOXEL = 0.005


@dataclass(frozen=True)
class BaselineSettings:
    """Tunable parts of the baseline; radii are multiples of the voxel edge."""

    fpfh_radius: float = 5.0
    """FPFH feature radius / voxel."""
    normal_radius: float = 2.0
    """Radius / voxel of the neighbourhood normals are re-estimated in (0: keep the
    given normals, voxel-averaged)."""
    ransac_distance: float = 1.5
    """RANSAC inlier distance / voxel."""
    icp_distance: float = 1.0
    """Point-to-plane ICP correspondence distance / voxel."""
    max_iterations: int = 100_000
    confidence: float = 0.999
    edge_length: float = 0.9
    """Edge-length checker similarity threshold."""

    def label(self) -> str:
        normals = "given" if self.normal_radius <= 0 else f"{self.normal_radius:g}v"
        return (
            f"FPFH {self.fpfh_radius:g}v, normals {normals}, RANSAC {self.ransac_distance:g}v, "
            f"ICP {self.icp_distance:g}v"
        )


#: The settings the bench uses, chosen with ``python benches/open3d_baseline.py
#: --voxels 0.004 0.005`` on default-set heaps of 6 (seeds 0-2, then the best three
#: again on seeds 3-7; ADD-S successes out of 48, median s on a 16-core CPU):
#: 4 mm FPFH 5v given normals 31 (0.6-0.9 s); 5 mm FPFH 7.5v normals 3v 31
#: (0.3-0.5 s); 4 mm FPFH 5v normals 2v 28 (0.5-0.8 s); the rest of the grid did
#: no better on seeds 0-2. Equal best success: the faster one is kept (fairer to
#: the baseline in the time comparison).
DEFAULT_SETTINGS = BaselineSettings(fpfh_radius=7.5, normal_radius=3.0)

_o3d: ModuleType | None = None
_o3d_error: str | None = None


def load_open3d() -> ModuleType | None:
    """The ``open3d`` module, or None (with :func:`open3d_error` saying why) if it
    cannot be imported."""
    global _o3d, _o3d_error
    if _o3d is None and _o3d_error is None:
        try:
            import open3d

            # Quiet its "too few correspondences after mutual filter" warnings.
            open3d.utility.set_verbosity_level(open3d.utility.VerbosityLevel.Error)
            _o3d = open3d
        except (ImportError, OSError) as e:  # OSError: a shared library is missing
            _o3d_error = f"{type(e).__name__}: {e}"
    return _o3d


def open3d_error() -> str | None:
    """Why Open3D could not be imported (None if it could, or was not tried)."""
    return _o3d_error


def _cloud(o3d: Any, points: ArrayLike, normals: ArrayLike, voxel: float, radius: float) -> Any:
    pcd = o3d.geometry.PointCloud()
    pcd.points = o3d.utility.Vector3dVector(np.array(points, dtype=np.float64))
    pcd.normals = o3d.utility.Vector3dVector(np.array(normals, dtype=np.float64))
    down = pcd.voxel_down_sample(voxel)
    if radius > 0:
        given = np.asarray(down.normals).copy()
        down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=30))
        fresh = np.array(down.normals)
        # Keep the side the given normals face (outward / towards the camera).
        flip = np.einsum("ij,ij->i", fresh, given) < 0
        fresh[flip] *= -1.0
        down.normals = o3d.utility.Vector3dVector(fresh)
    return down


def open3d_pose(
    model_points: ArrayLike,
    model_normals: ArrayLike,
    scene_points: ArrayLike,
    scene_normals: ArrayLike,
    voxel: float = DEFAULT_VOXEL,
    settings: BaselineSettings = DEFAULT_SETTINGS,
    seed: int = 0,
) -> tuple[FloatArray, float]:
    """``(T_scene_model (4, 4), seconds)``: the model registered into the scene.

    Both clouds are voxel-downsampled at ``voxel``, FPFH features computed, RANSAC
    run on mutually best feature matches, then point-to-plane ICP refines the pose.
    The time covers all of it (downsampling, features, RANSAC and ICP). ``seed``
    seeds Open3D's random generator so runs repeat.

    Raises:
        RuntimeError: if Open3D cannot be imported (see :data:`INSTALL_HINT`).
    """
    o3d = load_open3d()
    if o3d is None:
        raise RuntimeError(f"{INSTALL_HINT} ({_o3d_error})")
    reg = o3d.pipelines.registration
    o3d.utility.random.seed(seed)
    start = time.perf_counter()
    normal_radius = settings.normal_radius * voxel
    model = _cloud(o3d, model_points, model_normals, voxel, normal_radius)
    scene = _cloud(o3d, scene_points, scene_normals, voxel, normal_radius)
    feature = o3d.geometry.KDTreeSearchParamHybrid(radius=settings.fpfh_radius * voxel, max_nn=100)
    model_fpfh = reg.compute_fpfh_feature(model, feature)
    scene_fpfh = reg.compute_fpfh_feature(scene, feature)
    distance = settings.ransac_distance * voxel
    ransac = reg.registration_ransac_based_on_feature_matching(
        model,
        scene,
        model_fpfh,
        scene_fpfh,
        True,  # mutual filter
        distance,
        reg.TransformationEstimationPointToPoint(False),
        3,
        [
            reg.CorrespondenceCheckerBasedOnEdgeLength(settings.edge_length),
            reg.CorrespondenceCheckerBasedOnDistance(distance),
        ],
        reg.RANSACConvergenceCriteria(settings.max_iterations, settings.confidence),
    )
    icp = reg.registration_icp(
        model,
        scene,
        settings.icp_distance * voxel,
        ransac.transformation,
        reg.TransformationEstimationPointToPlane(),
        reg.ICPConvergenceCriteria(max_iteration=50),
    )
    seconds = time.perf_counter() - start
    return np.asarray(icp.transformation, dtype=np.float64).copy(), seconds


#: Settings compared by ``main`` at each voxel edge.
CANDIDATE_SETTINGS = (
    BaselineSettings(),
    BaselineSettings(normal_radius=0.0),
    BaselineSettings(fpfh_radius=7.5),
    BaselineSettings(fpfh_radius=7.5, normal_radius=3.0),
)


def main() -> None:
    """Compare :data:`CANDIDATE_SETTINGS` (and voxel edges) on the present objects of a
    few default-set heaps: ADD-S success rate and median time."""
    import statistics

    import pose_accuracy as pa  # the bench's heap, scan and metric helpers
    from spectele.objects import diameter

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--heaps", type=int, default=3, help="heaps (seeds 0..N-1; default 3)")
    parser.add_argument("--objects", type=int, default=6, help="objects per heap (default 6)")
    parser.add_argument("--views", type=int, default=4, help="camera views (default 4)")
    parser.add_argument(
        "--voxels",
        type=float,
        nargs="+",
        default=[0.004, 0.005],
        help="voxel edges to try (m; default 0.004 0.005)",
    )
    args = parser.parse_args()
    if load_open3d() is None:
        print(f"{INSTALL_HINT} ({_o3d_error})")
        return
    objects = pa.object_sets("default")["default"]
    models = {name: pa.model_cloud(obj) for name, obj in objects.items()}
    diameters = {name: diameter(obj) for name, obj in objects.items()}
    scenes = [pa.heap_scene(objects, args.objects, seed, args.views) for seed in range(args.heaps)]
    trials = sum(len(s.truth) for s in scenes)
    print(f"Open3D baseline settings on {args.heaps} heaps of {args.objects} ({trials} objects)")
    print(f"{'voxel':>6s}  {'settings':52s} {'success':>8s} {'median s':>9s}")
    for voxel in args.voxels:
        for settings in CANDIDATE_SETTINGS:
            ok, times = 0, []
            for scene in scenes:
                for name, T_true in scene.truth.items():
                    model = models[name]
                    T, seconds = open3d_pose(
                        model.points,
                        model.normals,
                        scene.cloud.points,
                        scene.cloud.normals,
                        voxel,
                        settings,
                    )
                    times.append(seconds)
                    ok += pa.add_s(model.points, T, T_true) < pa.ADD_S_FRACTION * diameters[name]
            print(
                f"{voxel * 1e3:4.1f}mm  {settings.label():52s} {ok / trials:8.1%} "
                f"{statistics.median(times):9.3f}"
            )


if __name__ == "__main__":
    main()
