"""Multi-view scene acquisition (step (i) of the paper's pipeline): the arm
moves the wrist camera to viewpoints around the heap, each depth capture is
mapped to the world frame and stitched, the table, bin and robot are cropped
away, the cloud is voxel-downsampled, and normals are estimated and turned
towards the camera that saw each point."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..cell import Cell, solve_ik, viewpoints_around
from ..cell.robot import ROBOT_GROUP
from ..cell.scene import OBJECT_SURFACE_GROUP, STATIC_GROUP
from ..cloud_ops import estimate_normals, voxel_downsample
from ..errors import EmptyInputError
from ..point_cloud import PointCloud
from .depth_camera import DepthCameraModel, DepthFrame, capture

FloatArray = NDArray[np.float64]

#: What the camera sees: the static world, the robot and the objects' surface meshes
#: (not their convex collision pieces).
SEEN_GROUPS = (STATIC_GROUP, ROBOT_GROUP, OBJECT_SURFACE_GROUP)


@dataclass(frozen=True)
class ScanSettings:
    """How to scan: camera model, viewpoints and cloud processing."""

    camera: DepthCameraModel = field(default_factory=DepthCameraModel)
    views: int = 4
    view_radius: float = 0.15
    """Horizontal distance of the viewpoints from the heap centre (m)."""
    view_height: float = 0.50
    """Height of the viewpoints above the heap centre (m)."""
    voxel_size: float = 0.002
    normal_neighbours: int = 16
    table_margin: float = 0.003
    """Points closer than this to the table top are taken as table (m)."""


@dataclass(frozen=True)
class Scan:
    """The stitched cloud and how it was made."""

    cloud: PointCloud
    """World-frame points with normals and the index of the view that saw each."""
    T_world_cameras: list[FloatArray]
    seconds: dict[str, float]
    """Wall time per stage."""
    crop_band: tuple[float, float]
    """World heights (z) ``(lo, hi)`` where the cloud holds no point: from the
    table top to the crop margin above it (the pose estimator's ``crop_band``)."""
    backdrop: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    """(M, 3) world points the cameras saw that the cloud leaves out (the table
    top, anything off the table, the robot), downsampled as the cloud is: they
    end rays as the cloud's points do, so that ``unobserved_space`` can tell a
    pixel where the sensor measured nothing (a surface seen at a grazing angle
    or by one stereo view) from one that saw the table."""


def crop_to_heap(cell: Cell, frame: DepthFrame, table_margin: float) -> NDArray[np.bool_]:
    """Which points of a capture belong to the heap: above the table top, over the
    table, and not on the robot (a self-filter from the robot's known geometry)."""
    p = frame.points_world
    x0, x1, y0, y1 = cell.table_extent
    keep = p[:, 2] > cell.table_top_z + table_margin
    keep &= (p[:, 0] > x0) & (p[:, 0] < x1) & (p[:, 1] > y0) & (p[:, 1] < y1)
    keep &= ~np.isin(frame.geom_ids, cell.robot_geom_ids)
    return keep


def scan_heap(
    cell: Cell,
    settings: ScanSettings | None = None,
    viewpoints: list[FloatArray] | None = None,
    seed: int = 0,
) -> Scan:
    """Scan the objects in ``cell`` from ``viewpoints`` (default: ``settings.views``
    poses around the table centre) and return the stitched, processed cloud."""
    settings = settings or ScanSettings()
    seconds = {"move arm (IK)": 0.0, "capture": 0.0}
    rng = np.random.default_rng(seed)
    if viewpoints is None:
        centre = np.array([*cell.table_centre[:2], cell.table_top_z])
        viewpoints = viewpoints_around(
            centre, settings.view_radius, settings.view_height, settings.views
        )
    points, views, origins, cropped = [], [], [], []
    camera_body = int(cell.model.site("depth_camera").bodyid[0])
    q = None
    for index, T_world_camera in enumerate(viewpoints):
        start = time.perf_counter()
        q = solve_ik(cell, T_world_camera, frame="depth_camera", q_init=q)
        cell.move_arm_to(q)
        seconds["move arm (IK)"] += time.perf_counter() - start
        start = time.perf_counter()
        reached = cell.T_world_camera()
        frame = capture(
            cell.model, cell.data, reached, settings.camera, rng, camera_body, SEEN_GROUPS
        )
        keep = crop_to_heap(cell, frame, settings.table_margin)
        points.append(frame.points_world[keep])
        cropped.append(frame.points_world[~keep])
        views.append(np.full(int(keep.sum()), index))
        origins.append(reached[:3, 3])
        seconds["capture"] += time.perf_counter() - start
    stitched = np.vstack(points)
    if len(stitched) == 0:
        raise EmptyInputError("the scan saw no object: the table is empty or out of view")

    start = time.perf_counter()
    down, _, down_views = voxel_downsample(
        stitched, settings.voxel_size, view_index=np.concatenate(views)
    )
    seconds["downsample"] = time.perf_counter() - start
    start = time.perf_counter()
    assert down_views is not None
    k = min(settings.normal_neighbours, len(down))
    normals = estimate_normals(down, np.array(origins), down_views, k=max(3, k))
    seconds["normals"] = time.perf_counter() - start
    start = time.perf_counter()
    cropped_points = np.vstack(cropped)
    backdrop = (
        voxel_downsample(cropped_points, settings.voxel_size)[0]
        if len(cropped_points)
        else np.zeros((0, 3))
    )
    seconds["downsample"] += time.perf_counter() - start
    band = (cell.table_top_z, cell.table_top_z + settings.table_margin)
    cloud = PointCloud(down, normals, down_views)
    return Scan(cloud, list(viewpoints), seconds, band, backdrop)
