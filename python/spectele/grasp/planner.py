"""``plan_grasps``: SpectGRASP on an object region in its scene."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import real_array
from ..errors import EmptyInputError, NormalError, OutOfRangeError, ShapeError
from ..point_cloud import PointCloud
from .grasp_set import GraspSet
from .gripper import ParallelJawGripper

FloatArray = NDArray[np.float64]


def plan_grasps(
    obj: PointCloud,
    scene: PointCloud | None = None,
    gripper: ParallelJawGripper | None = None,
    *,
    table_height: float | None = None,
    friction: float = 0.5,
    bandwidth: int = 16,
    correlation_threshold: float = 0.5,
    rotations_about_axis: int = 24,
    approach_distance: float = 0.10,
    max_grasps: int = 0,
    reachable_in: Any = None,
    reachable_limit: int = 20,
    occluded: Any = None,
    **options: Any,
) -> GraspSet:
    """All collision-free force-closure grasps of ``obj`` in ``scene``, best first.

    Args:
        obj: the object region cloud (points with outward normals, world frame).
        scene: the whole scene cloud (collisions are checked against all of it
            and against ``obj``, which counts as part of the scene even where
            the scan missed it); None: the object alone.
        gripper: the gripper (default :meth:`ParallelJawGripper.pg70`).
        table_height: height of a table plane ``z = table_height`` (world up
            is ``+z``) that palm and fingers must stay above, also at the
            pre-grasp pose; None: no table.
        friction: Coulomb coefficient of the force-closure test.
        bandwidth: BEGI / SO(3) bandwidth (power of two).
        correlation_threshold: rotations above this fraction of the largest
            correlation name the closing axes (``tc_r``).
        rotations_about_axis: approach directions tried about each closing axis.
        approach_distance: straight approach along the hand's ``z`` (m) that
            must be clear, and the pre-grasp offset for ``reachable_in``.
        max_grasps: keep at most this many (0: all).
        reachable_in: a simulated :class:`~spectele.cell.Cell`: keep only grasps
            whose pre-grasp and grasp poses the arm reaches (see
            :func:`~spectele.grasp.keep_reachable`), checked best first until
            ``reachable_limit`` are found.
        occluded: points (M, 3), world frame, of space that may be occupied
            though the scan shows nothing there, e.g. what no camera saw
            through (:func:`~spectele.grasp.unobserved_space`). Palm, fingers,
            their closing sweeps, the approach corridor and the space between
            the pads keep clear of them as of other objects; they are never
            contacts. None: only scanned points are obstacles.
        options: further planner settings (``slide_step``, ``max_slides``,
            ``max_side_slides``,
            ``pad_margin``, ``palm_clearance``, ``contact_tolerance``,
            ``foreign_clearance`` (room, m, the fingers keep from other objects'
            points across, outwards and beyond the tip: a scanned surface may
            lie about a voxel off; 0.002), ``occluded_clearance`` (the same
            from ``occluded`` points; 0.0045: the foreign clearance plus half
            the 5 mm spacing of :func:`~spectele.grasp.unobserved_space`'s
            grid, each of whose points stands for the cell around it), ``pregrasp_margin``
            (room on each side of the object as the jaws approach, where they open
            that far), ``min_pregrasp_margin`` (the least room: objects up to the
            opening less twice this are grasped),
            ``reject_foreign_between_pads``, ``table_clearance``, ``object_tolerance``,
            ``locomo_radius``, ``locomo_sigma``, ``merge_distance``,
            ``merge_angle``, ``collision_cell``, and the stability factors of the
            score: ``com_sigma`` (m, lever arm of the object's centroid about
            the vertical through the grasp centre; ``inf``: off),
            ``approach_weight`` (preference for approaches from above, with a
            table; 0: off), ``centring_weight`` (contact patches centred on
            the pads; 0: off)), and ``seen_contact`` (m, default 0.004: grasps
            with a contact this near a ``scene`` point rank before the others,
            each part by score: where ``obj`` is a model at an estimated pose,
            a grasp only on parts the scan did not see rests on the pose
            alone, and a pose turned about a symmetry axis puts a handle where
            there is none; None: by score alone).

    Returns:
        A :class:`GraspSet`; when empty, ``reason`` says why (e.g. the object is
        wider than the gripper opens everywhere).

    Raises:
        NormalError: ``obj`` has no normals (a plain array was given).
        EmptyInputError: ``obj`` has no points.
        OutOfRangeError, BandwidthError, ShapeError: on bad settings.
    """
    if not isinstance(obj, PointCloud):
        if isinstance(obj, np.ndarray | list | tuple):
            raise NormalError(
                "plan_grasps needs surface normals: pass a PointCloud(points, normals), "
                "not a bare array of points (estimate normals with "
                "spectele.cloud_ops.estimate_normals if the scan has none)"
            )
        raise NormalError(f"obj must be a PointCloud with normals, got {type(obj).__name__}")
    if len(obj) == 0:
        raise EmptyInputError("the object region is empty")
    if scene is not None and not isinstance(scene, PointCloud):
        raise OutOfRangeError(f"scene must be a PointCloud or None, got {type(scene).__name__}")
    g = gripper if gripper is not None else ParallelJawGripper.pg70()
    if not isinstance(g, ParallelJawGripper):
        raise OutOfRangeError(f"gripper must be a ParallelJawGripper, got {type(g).__name__}")
    table = None
    if table_height is not None:
        if not np.isfinite(table_height):
            raise OutOfRangeError(f"table_height must be finite, got {table_height}")
        table = ((0.0, 0.0, 1.0), float(table_height))
    known = {
        "slide_step",
        "max_slides",
        "max_side_slides",
        "pad_margin",
        "palm_clearance",
        "contact_tolerance",
        "foreign_clearance",
        "occluded_clearance",
        "pregrasp_margin",
        "min_pregrasp_margin",
        "reject_foreign_between_pads",
        "table_clearance",
        "object_tolerance",
        "locomo_radius",
        "locomo_sigma",
        "merge_distance",
        "merge_angle",
        "collision_cell",
        "com_sigma",
        "approach_weight",
        "centring_weight",
        "seen_contact",
    }
    unknown = sorted(set(options) - known)
    if unknown:
        raise OutOfRangeError(
            f"unknown planner options {unknown}; accepted: {', '.join(sorted(known))}"
        )
    for name, value in (
        ("bandwidth", bandwidth),
        ("rotations_about_axis", rotations_about_axis),
        ("max_grasps", max_grasps),
    ):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise OutOfRangeError(f"{name} must be a non-negative integer, got {value!r}")
    obstacles = _obstacles(occluded)
    poses, widths, scores, contacts, normals, reason, stats = _core.plan_grasps(
        obj.points,
        obj.normals,
        None if scene is None else scene.points,
        g.as_tuple(),
        table,
        bandwidth=int(bandwidth),
        correlation_threshold=float(correlation_threshold),
        rotations_about_axis=int(rotations_about_axis),
        friction=float(friction),
        approach_distance=float(approach_distance),
        max_grasps=int(max_grasps),
        obstacle_points=obstacles,
        **options,
    )
    grasps = GraspSet(poses, widths, scores, contacts, normals, reason, stats)
    if reachable_in is not None:
        from .reach import keep_reachable

        grasps = keep_reachable(
            grasps, reachable_in, approach_distance=approach_distance, limit=reachable_limit
        )
    return grasps


def check_grasp(
    scene: PointCloud,
    T_world_tcp: Any,
    width: float,
    gripper: ParallelJawGripper | None = None,
    *,
    table_height: float | None = None,
    approach_distance: float = 0.10,
    contact_tolerance: float = 0.001,
    pregrasp_margin: float = 0.01,
    min_pregrasp_margin: float = 0.002,
    occluded_clearance: float = 0.0045,
    occluded: Any = None,
) -> dict[str, bool]:
    """Which parts of a grasp collide with ``scene`` (brute force over every point):
    ``palm``, ``finger0``, ``finger1``, ``table`` (see the planner's collision model),
    and, given ``occluded`` points as :func:`plan_grasps` takes them,
    ``between_pads`` (an occluded point between the closed pads; occluded
    points count for palm and fingers too; the fingers keep ``occluded_clearance``
    from them, as :func:`plan_grasps` has them do)."""
    g = gripper if gripper is not None else ParallelJawGripper.pg70()
    table = None if table_height is None else ((0.0, 0.0, 1.0), float(table_height))
    T = np.ascontiguousarray(T_world_tcp, dtype=np.float64)
    obstacles = _obstacles(occluded)
    palm, f0, f1, between, on_table = _core.check_grasp(
        scene.points,
        T,
        float(width),
        g.as_tuple(),
        table,
        obstacles,
        contact_tolerance=contact_tolerance,
        pregrasp_margin=pregrasp_margin,
        min_pregrasp_margin=min_pregrasp_margin,
        approach_distance=approach_distance,
        occluded_clearance=occluded_clearance,
    )
    report = {"palm": palm, "finger0": f0, "finger1": f1, "table": on_table}
    if obstacles is not None:
        report["between_pads"] = between
    return report


def _obstacles(occluded: Any) -> FloatArray | None:
    """``occluded`` as the (M, 3) float64 array the core takes (M may be 0)."""
    if occluded is None:
        return None
    array = real_array(occluded, "occluded", 2, "(M, 3)")
    if array.shape[1] != 3:
        raise ShapeError(f"occluded must be points of shape (M, 3), got shape {array.shape}")
    return array


__all__ = ["check_grasp", "plan_grasps"]
