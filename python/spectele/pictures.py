"""Pictures people would rather look at than read: heaps and point clouds,
drawn headless with matplotlib (no display or OpenGL needed)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: draw to files only

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
from mpl_toolkits.mplot3d.axes3d import Axes3D  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from .objects.model import ObjectModel  # noqa: E402
from .point_cloud import PointCloud  # noqa: E402

FloatArray = NDArray[np.float64]

#: Faces drawn per object at most: enough to read the shape, few enough to draw fast.
MAX_FACES = 1500


def _equal_axes(ax: Axes3D, points: FloatArray) -> None:
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def draw_heap(
    objects: Mapping[str, ObjectModel], poses: Mapping[str, FloatArray], ax: Axes3D
) -> None:
    """The objects' meshes at their poses ``T_world_object``, one colour each, labelled."""
    colours = plt.get_cmap("tab20")
    corners = []
    for i, (name, T) in enumerate(sorted(poses.items())):
        obj = objects[name]
        vertices = obj.vertices @ T[:3, :3].T + T[:3, 3]
        faces = obj.faces[:: max(1, len(obj.faces) // MAX_FACES)]
        ax.add_collection3d(
            Poly3DCollection(
                vertices[faces], facecolor=colours(i % 20), edgecolor="none", alpha=0.9
            )
        )
        top = vertices[np.argmax(vertices[:, 2])]
        ax.text(top[0], top[1], top[2] + 0.01, f"{obj.id} {name}", fontsize=6)
        corners.append(vertices)
    if corners:
        _equal_axes(ax, np.vstack(corners))


def draw_cloud(cloud: PointCloud, ax: Axes3D, max_points: int = 30000) -> None:
    """The cloud's points coloured by the view that saw them (grey without views)."""
    step = max(1, len(cloud) // max_points)
    p = cloud.points[::step]
    views = cloud.view_index
    colour = (
        "0.4" if views is None else plt.get_cmap("viridis")(views[::step] / max(1, views.max()))
    )
    ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=0.3, c=colour, depthshade=False)
    _equal_axes(ax, p)


def save_heap_and_cloud(
    path: Path,
    objects: Mapping[str, ObjectModel],
    poses: Mapping[str, FloatArray],
    cloud: PointCloud,
) -> None:
    """One PNG: the heap (ground truth) beside the stitched cloud."""
    figure = plt.figure(figsize=(12, 6), dpi=110)
    heap_ax = figure.add_subplot(1, 2, 1, projection="3d")
    draw_heap(objects, poses, heap_ax)
    heap_ax.set_title("heap (ground truth)")
    cloud_ax = figure.add_subplot(1, 2, 2, projection="3d")
    draw_cloud(cloud, cloud_ax)
    cloud_ax.set_title(f"stitched cloud, {len(cloud)} points (colour: view)")
    for ax in (heap_ax, cloud_ax):
        ax.view_init(elev=35, azim=-60)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def save_pose_overlay(
    path: Path, scene: PointCloud, model: PointCloud, T_scene_model: FloatArray, label: str
) -> None:
    """The scene in grey with the model at ``T_scene_model`` in red (the paper's pose figure)."""
    figure = plt.figure(figsize=(7, 6), dpi=110)
    ax = figure.add_subplot(1, 1, 1, projection="3d")
    step = max(1, len(scene) // 30000)
    s = scene.points[::step]
    ax.scatter(s[:, 0], s[:, 1], s[:, 2], s=0.3, c="0.6", depthshade=False)
    posed = model.transformed(T_scene_model).points[:: max(1, len(model) // 5000)]
    ax.scatter(posed[:, 0], posed[:, 1], posed[:, 2], s=0.6, c="red", depthshade=False)
    _equal_axes(ax, s)
    ax.set_title(f"{label}: posed model (red) on the scene (grey)")
    ax.view_init(elev=35, azim=-60)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
