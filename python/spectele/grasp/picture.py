"""The grasp figure of the paper: the object's points, the top-ranked grasp as
a solid red gripper and the next nine as wireframes (matplotlib, headless)."""

from __future__ import annotations

from itertools import product
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: draw to files only

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from ..point_cloud import PointCloud  # noqa: E402
from .grasp_set import GraspSet  # noqa: E402
from .gripper import ParallelJawGripper  # noqa: E402

FloatArray = NDArray[np.float64]

#: Corner index pairs of a box's twelve edges and its six faces.
_EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
_FACES = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]


def gripper_boxes(gripper: ParallelJawGripper, width: float) -> list[tuple[FloatArray, FloatArray]]:
    """Palm and the two fingers closed to ``width``: (lo, hi) corners in the hand frame."""
    px, py, pz = gripper.palm_size
    half_l, half_w = gripper.pad_length / 2, gripper.pad_width / 2
    opening = width if np.isfinite(width) else gripper.max_opening
    inner, outer = opening / 2, opening / 2 + gripper.pad_thickness
    return [
        (np.array([-px / 2, -py / 2, -half_l - pz]), np.array([px / 2, py / 2, -half_l])),
        (np.array([-half_w, inner, -half_l]), np.array([half_w, outer, half_l])),
        (np.array([-half_w, -outer, -half_l]), np.array([half_w, -inner, half_l])),
    ]


def _corners(lo: FloatArray, hi: FloatArray, T: FloatArray) -> FloatArray:
    local = np.array(
        [
            [(hi if bit else lo)[i] for i, bit in enumerate(bits)]
            for bits in product((0, 1), repeat=3)
        ]
    )
    corners: FloatArray = local @ T[:3, :3].T + T[:3, 3]
    return corners


def save_grasp_picture(
    path: Path,
    obj: PointCloud,
    grasps: GraspSet,
    gripper: ParallelJawGripper | None = None,
    label: str = "",
) -> None:
    """One PNG: the object in grey, grasp 1 solid red, grasps 2-10 as wireframes."""
    g = gripper if gripper is not None else ParallelJawGripper.pg70()
    figure = plt.figure(figsize=(7, 6), dpi=110)
    ax = figure.add_subplot(1, 1, 1, projection="3d")
    p = obj.points[:: max(1, len(obj) // 20000)]
    ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=0.4, c="0.55", depthshade=False)
    extent = [p]
    for rank in range(min(10, len(grasps))):
        T, width = grasps.poses[rank], float(grasps.widths[rank])
        for lo, hi in gripper_boxes(g, width):
            c = _corners(lo, hi, T)
            extent.append(c)
            if rank == 0:
                ax.add_collection3d(
                    Poly3DCollection(
                        [c[f] for f in _FACES], facecolor="red", edgecolor="darkred", alpha=0.85
                    )
                )
            else:
                for a, b in _EDGES:
                    ax.plot(*zip(c[a], c[b], strict=True), color="tab:blue", linewidth=0.6)
    points = np.vstack(extent)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    best = f", best score {grasps.scores[0]:.2f}" if len(grasps) else ""
    ax.set_title(f"{label}{': ' if label else ''}{len(grasps)} grasps{best} (red: rank 1)")
    ax.view_init(elev=30, azim=-60)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


__all__ = ["gripper_boxes", "save_grasp_picture"]
