"""``unobserved_space``: the space around an object that the cameras looked
at but did not see through, as obstacle points for :func:`~spectele.plan_grasps`.

A scan shows surfaces only where rays hit them; behind and under them may be
more of the objects (the hidden side of a neighbour, the part of it below an
overhang). A planner that checks the hand against the scanned points alone
sends fingers into that space. Space in the cameras' views is taken as free
only where some view's ray passed through it before meeting a scanned surface.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import real_array
from ..acquisition.depth_camera import camera_optics, depth_map_pixel
from ..errors import EmptyInputError, OutOfRangeError, ShapeError
from ..point_cloud import PointCloud
from .gripper import ParallelJawGripper

FloatArray = NDArray[np.float64]


def gripper_reach(gripper: ParallelJawGripper, approach_distance: float) -> float:
    """How far (m) from a grasped surface any part of the hand or its
    approach can be: the palm's half diagonal, half a pad, the palm depth,
    the approach and half the widest opening (the planner's own bound)."""
    px, py, pz = (float(v) for v in gripper.palm_size)
    return float(
        np.hypot(px, py) / 2
        + gripper.pad_length / 2
        + pz
        + approach_distance
        + gripper.max_opening / 2
    )


def unobserved_space(
    scene: PointCloud,
    viewpoints: Any,
    target: PointCloud | None = None,
    *,
    gripper: ParallelJawGripper | None = None,
    approach_distance: float = 0.10,
    table_height: float | None = None,
    spacing: float = 0.005,
    tolerance: float = 0.003,
    target_margin: float = 0.003,
    target_shadow: float = 0.03,
    neighbour_clearance: float | None = 0.05,
    front_reach: float | None = 0.03,
    support_gap: float | None = 0.005,
    point_spacing: float = 0.002,
    field_of_view_deg: tuple[float, float] | None = None,
    stereo_baseline: float | None = None,
    backdrop: Any = None,
) -> FloatArray:
    """Grid points (M, 3), world frame, around ``target`` hidden from the
    cameras: pass them as ``plan_grasps(..., occluded=...)`` (or to
    :func:`~spectele.grasp.check_grasp`) so that palm, fingers, their closing
    sweeps and the approach corridor keep out of space the scan could not see.

    A grid point (every ``spacing`` m) is hidden when it lies in some camera
    view's field of view (either view of a stereo camera) and no view that
    has it in view is nearer to it, by more than ``tolerance``, than the
    scanned surface around its pixel (the nearest over a pixel and its
    neighbours, pixels of about ``1.5 point_spacing`` at the scene's range).
    Space outside every field of view is outside the scan, not hidden in it:
    the viewpoints are meant to cover the heap. The region is the target's
    bounding box grown by the hand's reach (:func:`gripper_reach` with
    ``approach_distance``), from ``table_height`` (if given) up to the
    highest scanned point: objects rest on the table, nothing hangs above
    the highest surface the cameras saw. Points inside the ``target`` surface
    (its model at the estimated pose, outward normals) or within
    ``target_margin`` of it are left out: its unseen back is part of it, not
    an obstacle. So is its own shadow within ``target_shadow`` of its surface
    (under a bowl's rim, beside a box's far side: where the fingers wrap it):
    there a point counts as free unless it would be hidden without the
    scanned points within ``target_margin`` of the target. That
    trusts the target's posed model and assumes that no neighbour hides
    behind the target alone that close to it (0: the target's shadow is an
    obstacle too). Farther out, its shadow counts as free where no scanned
    point of a neighbour is within ``neighbour_clearance``: a neighbour behind
    the target is seen in part, and its hidden part adjoins the part seen (in
    the grasp-success bench the space in front of the mouth of a pitcher on
    its side, in the pitcher's shadow alone, blocked every grasp on its rim;
    None: the shadow beyond ``target_shadow`` is an obstacle). Neither rule
    frees the space beneath the underside (the points facing down) of a
    target that does not rest on the table alone, one whose centroid is not
    over its points within ``support_gap`` of ``table_height``, within 6 cm
    of a neighbour's scanned point (all of it where no neighbour was seen):
    a neighbour holds it up there, seen in part beside it (in the
    grasp-success bench a finger hit a tuna can under a tilted sugar box and
    a mug under a bottle lying on it, a palm the bottle a screwdriver leaned
    on; None, or no ``table_height``: off). Farther from every neighbour the
    shadow rules decide there too: kept whole, the underside of boxes lying
    on the heap left them only grasps that failed. Within ``front_reach`` of
    the target, beneath it too, a point counts as free when it lies in front
    of each of the eight seen neighbour points nearest to it (on the side
    their outward normals point to, by more than 6 mm) and no farther from
    the nearest than twice its least height over them: what is
    hidden of a neighbour lies behind what was seen of it, so the crevice
    between the target and a neighbour's seen side is empty, while off to
    the side of what was seen lies the face's unseen part, where another
    object may rest on it (in the grasp-success bench that crevice, beside
    the faces the pads press on, blocked the top grasps of sugar boxes and
    bottles that lift; None: off).
    Without ``target`` the region is around the whole scene.

    A pixel where the sensor measured nothing sees through, as the table a
    scan crops away needs, unless ``backdrop`` (what the cameras saw that
    the scene leaves out: :attr:`~spectele.acquisition.Scan.backdrop`) is
    given: then every pixel over the table holds a return, and one that
    holds none is a surface the sensor could not measure (seen at a grazing
    angle, or by one stereo view only), which hides what lies along its ray
    (a hole among returns on five or more of its eight neighbours is a gap
    between the scan's points instead). In the grasp-success bench a palm
    met a bleach bottle whose side, seen edge-on by one camera and hidden
    from the others, was neither scanned nor unobserved without it.

    Args:
        scene: the scanned cloud (world frame) the cameras saw.
        viewpoints: the camera poses ``T_world_camera`` (V, 4, 4), optical
            frames (z forward, x right, y down), as a scan keeps them.
        target: the object to grasp (points with outward normals), or None.
        gripper: sets the reach (default :meth:`ParallelJawGripper.pg70`).
        target_margin: how far (m) the target's posed model may be off its
            scanned surface: scanned points this close to it (to the surface
            its samples cover, not to the samples) are its own.
            Larger margins let neighbours that touch the target slip through
            (in the grasp-success bench 0.004 and more did).
        field_of_view_deg, stereo_baseline: of the cameras (default: the
            cell's depth camera); 0 baseline: single-view cameras.
        backdrop: (M, 3) points the cameras saw that the scene leaves out, or None.

    Raises:
        ShapeError: viewpoints not (V, 4, 4), a backdrop not (M, 3), or scene
            or target not a PointCloud.
        EmptyInputError: an empty scene, target or list of viewpoints.
        OutOfRangeError: a spacing, tolerance or margin that is not a finite
            length (spacing > 0), a grid of more than 2e8 points.
    """
    if not isinstance(scene, PointCloud):
        raise ShapeError(f"scene must be a spectele.PointCloud, got {type(scene).__name__}")
    if len(scene) == 0:
        raise EmptyInputError("the scene is empty: nothing was seen")
    if target is not None and not isinstance(target, PointCloud):
        kind = type(target).__name__
        raise ShapeError(f"target must be a spectele.PointCloud with normals or None, got {kind}")
    if target is not None and len(target) == 0:
        raise EmptyInputError("the target is empty")
    cameras = real_array(viewpoints, "viewpoints", 3, "(V, 4, 4)")
    if cameras.shape[1:] != (4, 4):
        raise ShapeError(f"viewpoints must be camera poses (V, 4, 4), got shape {cameras.shape}")
    if len(cameras) == 0:
        raise EmptyInputError("viewpoints is empty; at least one camera pose is needed")
    for name, value, lowest in (
        ("spacing", spacing, 0.0),
        ("tolerance", tolerance, 0.0),
        ("target_margin", target_margin, 0.0),
        ("target_shadow", target_shadow, 0.0),
        ("neighbour_clearance", 0.0 if neighbour_clearance is None else neighbour_clearance, 0.0),
        ("front_reach", 0.0 if front_reach is None else front_reach, 0.0),
        ("support_gap", 0.0 if support_gap is None else support_gap, 0.0),
        ("point_spacing", point_spacing, 0.0),
        ("approach_distance", approach_distance, 0.0),
    ):
        positive = name in ("spacing", "point_spacing")
        if not (np.isfinite(value) and (value > lowest if positive else value >= lowest)):
            rule = "> 0" if positive else ">= 0"
            raise OutOfRangeError(f"{name} must be a finite length {rule} (m), got {value}")
    if table_height is not None and not np.isfinite(table_height):
        raise OutOfRangeError(f"table_height must be finite or None, got {table_height}")
    g = gripper if gripper is not None else ParallelJawGripper.pg70()
    tan_half_fov, baseline = camera_optics(field_of_view_deg, stereo_baseline)
    pixel = depth_map_pixel(scene.points, cameras[:, :3, 3], point_spacing)
    behind = None if backdrop is None else real_array(backdrop, "backdrop", 2, "(M, 3)")
    if behind is not None and behind.shape[1] != 3:
        raise ShapeError(f"backdrop must be points (M, 3), got shape {behind.shape}")
    maps = _core.DepthMaps(
        scene.points, cameras, pixel, tan_half_fov, baseline, backdrop_points=behind
    )
    others = None
    rest = None
    wants_neighbours = neighbour_clearance is not None or front_reach is not None
    if target is not None and (target_shadow > 0 or wants_neighbours):
        # Distance to the posed model's surface, not to its samples: random
        # samples leave gaps wider than the margin, and the target's own scan
        # points in them would cast shadows on it as if they were a neighbour's.
        rest = _core.surface_distances(scene.points, target.points, target.normals) > target_margin
        if rest.any():
            # The target's own points are left out, not unmeasured: their
            # pixels see through.
            others = _core.DepthMaps(
                scene.points[rest],
                cameras,
                pixel,
                tan_half_fov,
                baseline,
                backdrop_points=behind,
                removed_points=None if behind is None else scene.points[~rest],
            )
    around = scene.points if target is None else target.points
    reach = gripper_reach(g, approach_distance)
    lo = around.min(axis=0) - reach
    hi = around.max(axis=0) + reach
    if table_height is not None:
        lo[2] = max(lo[2], float(table_height) + spacing / 2)
    hi[2] = min(hi[2], float(scene.points[:, 2].max()))
    if hi[2] < lo[2]:
        return np.zeros((0, 3))
    points: FloatArray = _core.unobserved_points(
        maps,
        (float(lo[0]), float(lo[1]), float(lo[2])),
        (float(hi[0]), float(hi[1]), float(hi[2])),
        float(spacing),
        float(tolerance),
        None if target is None else target.points,
        None if target is None else target.normals,
        float(target_margin),
        0.0 if target is None else float(target_shadow),
        others,
        None if rest is None else scene.points[rest],
        None if neighbour_clearance is None else float(neighbour_clearance),
        None if table_height is None else float(table_height),
        None if support_gap is None else float(support_gap),
        None if rest is None else scene.normals[rest],
        None if front_reach is None or target is None else float(front_reach),
    )
    return points


__all__ = ["gripper_reach", "unobserved_space"]
