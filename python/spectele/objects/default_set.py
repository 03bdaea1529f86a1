"""The eleven YCB objects of the paper, rebuilt as parametric shapes by our own code.

Each object is a union of simple parts (convex prisms, cylinders, tapers, capsule
chains and hollow solids of revolution) with the real YCB outer dimensions and
masses. The surface mesh is the boolean union of the parts (manifold3d, so it is
watertight); the collision pieces are the parts themselves, with hollow walls
cut into a ring of convex sectors and handles into a chain of capsules.

Object frame: origin at the centre of the base, lowest point at ``z = 0``, z up,
resting upright (the screwdriver rests on its side, along x).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import manifold3d as mf
import numpy as np
from numpy.typing import NDArray

from .model import FloatArray, IndexArray, ObjectModel, ObjectSet

#: Polygon segments of round parts; fine enough that chords sag < 0.1 mm.
ROUND_SEGMENTS = 64
#: Convex sectors a hollow wall of revolution is cut into for collision.
WALL_SECTORS = 16
#: Capsules per handle.
HANDLE_CAPSULES = 8

_MM = 1e-3


@dataclass(frozen=True)
class YcbSpec:
    """What a default object is built to: YCB number, name, size and mass.

    ``extents_mm`` is the axis-aligned size (x, y, z) of the built mesh; for
    bodies with a handle it includes the handle, the YCB figure being the body.
    """

    ycb_id: int
    name: str
    extents_mm: tuple[float, float, float]
    mass_kg: float
    note: str


#: The specifications of the default objects, in id order.
YCB_SPECS: Mapping[str, YcbSpec] = MappingProxyType(
    {
        s.name: s
        for s in (
            YcbSpec(3, "cracker_box", (158.0, 60.0, 210.0), 0.411, "box 60 x 158 x 210 mm"),
            YcbSpec(4, "sugar_box", (89.0, 38.0, 175.0), 0.514, "box 38 x 89 x 175 mm"),
            YcbSpec(5, "tomato_soup_can", (66.0, 66.0, 101.0), 0.349, "can 66 dia x 101 mm"),
            YcbSpec(6, "mustard_bottle", (85.0, 50.0, 175.0), 0.603, "bottle 50 x 85 x 175 mm"),
            YcbSpec(7, "tuna_fish_can", (85.0, 85.0, 33.0), 0.171, "can 85 dia x 33 mm"),
            YcbSpec(10, "potted_meat_can", (97.0, 50.0, 82.0), 0.370, "rounded box 50x97x82"),
            YcbSpec(
                19, "pitcher_base", (149.5, 108.0, 235.0), 0.178, "body 108 dia x 235 mm, handle"
            ),
            YcbSpec(21, "bleach_cleanser", (98.0, 65.0, 250.0), 1.131, "bottle 250 x 98 x 65 mm"),
            YcbSpec(24, "bowl", (159.0, 159.0, 53.0), 0.147, "bowl 159 dia x 53 mm"),
            YcbSpec(25, "mug", (113.0, 80.0, 82.0), 0.118, "mug 80 dia x 82 mm, handle"),
            YcbSpec(
                43, "phillips_screwdriver", (215.0, 31.0, 31.0), 0.097, "215 mm long, 31 mm grip"
            ),
        )
    }
)


@dataclass
class _Shape:
    """Parts under construction: solids to unite and convex collision pieces (mm)."""

    solids: list[mf.Manifold] = field(default_factory=list)
    pieces: list[mf.Manifold] = field(default_factory=list)

    def add_convex(self, points: NDArray[np.float64]) -> None:
        hull = _hull(points)
        self.solids.append(hull)
        self.pieces.append(hull)


def _hull(points: NDArray[np.float64]) -> mf.Manifold:
    hull = mf.Manifold.hull_points(np.ascontiguousarray(points, dtype=np.float64))
    if hull.is_empty():  # only on a bug in a part's parameters
        raise RuntimeError("degenerate convex part in a default object")
    return hull


def _circle(radius: float, z: float, cx: float = 0.0, cy: float = 0.0) -> FloatArray:
    t = np.linspace(0.0, 2.0 * np.pi, ROUND_SEGMENTS, endpoint=False)
    return np.column_stack([cx + radius * np.cos(t), cy + radius * np.sin(t), np.full_like(t, z)])


def _rounded_rect(sx: float, sy: float, corner: float, z: float) -> FloatArray:
    """A rectangle ``sx`` by ``sy`` centred on the axis, corners rounded by ``corner``."""
    quarter = ROUND_SEGMENTS // 4
    pts = []
    for qx, qy, start in ((1, 1, 0.0), (-1, 1, 0.5), (-1, -1, 1.0), (1, -1, 1.5)):
        t = np.linspace(start * np.pi, (start + 0.5) * np.pi, quarter + 1)
        cx, cy = qx * (sx / 2 - corner), qy * (sy / 2 - corner)
        pts.append(np.column_stack([cx + corner * np.cos(t), cy + corner * np.sin(t)]))
    xy = np.concatenate(pts)
    return np.column_stack([xy, np.full(len(xy), z)])


def _box(shape: _Shape, sx: float, sy: float, sz: float) -> None:
    x, y = sx / 2, sy / 2
    corners = [(i, j, k) for i in (-x, x) for j in (-y, y) for k in (0.0, sz)]
    shape.add_convex(np.array(corners, dtype=np.float64))


def _offset_inward(outer: NDArray[np.float64], thickness: float) -> FloatArray:
    """The inner (r, z) line of a wall of ``thickness`` whose outer line is ``outer``.

    ``outer`` runs from the axis outwards and up to the rim; the material lies to
    its left. Corners are mitred; the last point is slid along its segment back to
    the rim height so the rim is flat.
    """
    d = np.diff(outer, axis=0)
    d /= np.linalg.norm(d, axis=1)[:, None]
    n = np.column_stack([-d[:, 1], d[:, 0]])
    inner = np.empty_like(outer)
    inner[0] = outer[0] + thickness * n[0]
    for i in range(1, len(outer) - 1):
        m = n[i - 1] + n[i]
        m /= np.linalg.norm(m)
        inner[i] = outer[i] + m * thickness / float(m @ n[i])
    last = outer[-1] + thickness * n[-1]
    slide = (outer[-1, 1] - last[1]) / d[-1, 1]
    inner[-1] = last + slide * d[-1]
    return inner


def _revolved(profile: NDArray[np.float64], angles: NDArray[np.float64]) -> FloatArray:
    r, z = profile[:, 0], profile[:, 1]
    c, s = np.cos(angles), np.sin(angles)
    return np.column_stack(
        [np.outer(r, c).ravel(), np.outer(r, s).ravel(), np.repeat(z, len(angles))]
    )


def _hollow_revolution(shape: _Shape, outer: Sequence[tuple[float, float]], wall: float) -> None:
    """An open-topped vessel: the outer (r, z) line from the base centre to the rim."""
    out = np.asarray(outer, dtype=np.float64)
    inn = _offset_inward(out, wall)
    polygon = np.concatenate([out, inn[::-1]])
    area = 0.5 * np.sum(
        polygon[:, 0] * np.roll(polygon[:, 1], -1) - np.roll(polygon[:, 0], -1) * polygon[:, 1]
    )
    if area < 0:
        polygon = polygon[::-1]
    section = mf.CrossSection([polygon.tolist()])
    shape.solids.append(mf.Manifold.revolve(section, ROUND_SEGMENTS))
    full = np.linspace(0.0, 2.0 * np.pi, ROUND_SEGMENTS, endpoint=False)
    per_sector = ROUND_SEGMENTS // WALL_SECTORS
    for i in range(len(out) - 1):
        quad = np.array([out[i], out[i + 1], inn[i + 1], inn[i]])
        if quad[0, 0] == 0.0:  # the base disc is convex as a whole
            shape.pieces.append(_hull(_revolved(quad, full)))
            continue
        for k in range(WALL_SECTORS):
            a = 2.0 * np.pi * np.arange(k * per_sector, (k + 1) * per_sector + 1) / ROUND_SEGMENTS
            shape.pieces.append(_hull(_revolved(quad, a)))


def _handle(
    shape: _Shape,
    side: float,
    attach_x: float,
    reach: float,
    z_centre: float,
    half_height: float,
    tube: float,
) -> None:
    """A D-shaped handle in the xz plane on the ``side`` (+1 or -1) of the body.

    A chain of capsules along a half ellipse from ``attach_x`` (where both ends sit
    in the wall) out to ``attach_x + reach``.
    """
    sphere = mf.Manifold.sphere(tube, 16).to_mesh64()
    ball = np.asarray(sphere.vert_properties, dtype=np.float64)[:, :3]
    phi = np.linspace(-0.5 * np.pi, 0.5 * np.pi, HANDLE_CAPSULES + 1)
    centres = np.column_stack(
        [
            side * (attach_x + reach * np.cos(phi)),
            np.zeros_like(phi),
            z_centre + half_height * np.sin(phi),
        ]
    )
    capsules = [
        _hull(np.concatenate([ball + centres[i], ball + centres[i + 1]]))
        for i in range(HANDLE_CAPSULES)
    ]
    shape.solids.append(mf.Manifold.batch_boolean(capsules, mf.OpType.Add))
    shape.pieces.extend(capsules)


def _cylinder_x(radius: float, x: float) -> FloatArray:
    """A circle in the plane ``x = const`` about the x axis at height ``radius``."""
    c = _circle(radius, 0.0)
    return np.column_stack([np.full(len(c), x), c[:, 0], c[:, 1]])


def _build(name: str) -> _Shape:
    s = _Shape()
    if name == "cracker_box":
        _box(s, 158.0, 60.0, 210.0)
    elif name == "sugar_box":
        _box(s, 89.0, 38.0, 175.0)
    elif name == "tomato_soup_can":
        s.add_convex(np.concatenate([_circle(33.0, 0.0), _circle(33.0, 101.0)]))
    elif name == "tuna_fish_can":
        s.add_convex(np.concatenate([_circle(42.5, 0.0), _circle(42.5, 33.0)]))
    elif name == "potted_meat_can":
        s.add_convex(
            np.concatenate([_rounded_rect(97, 50, 12, 0.0), _rounded_rect(97, 50, 12, 82)])
        )
    elif name == "mustard_bottle":
        s.add_convex(
            np.concatenate([_rounded_rect(85, 50, 22, 0.0), _rounded_rect(85, 50, 22, 130)])
        )
        s.add_convex(np.concatenate([_rounded_rect(85, 50, 22, 130), _circle(14.0, 150.0)]))
        s.add_convex(np.concatenate([_circle(14.0, 149.0), _circle(14.0, 162.0)]))
        s.add_convex(np.concatenate([_circle(8.0, 161.0), _circle(3.0, 175.0)]))
    elif name == "bleach_cleanser":
        s.add_convex(
            np.concatenate([_rounded_rect(98, 65, 18, 0.0), _rounded_rect(98, 65, 18, 180)])
        )
        s.add_convex(
            np.concatenate([_rounded_rect(98, 65, 18, 180), _circle(17.0, 215.0, cx=18.0)])
        )
        s.add_convex(np.concatenate([_circle(17.0, 214.0, cx=18.0), _circle(17.0, 250.0, cx=18.0)]))
    elif name == "bowl":
        _hollow_revolution(s, [(0.0, 0.0), (38.0, 0.0), (66.0, 22.0), (79.5, 53.0)], wall=3.5)
    elif name == "mug":
        _hollow_revolution(s, [(0.0, 0.0), (37.0, 0.0), (40.0, 3.0), (40.0, 82.0)], wall=4.0)
        # Ends centred so the tube reaches mid-wall, not into the cup.
        _handle(s, +1.0, attach_x=43.0, reach=25.0, z_centre=42.0, half_height=26.0, tube=5.0)
    elif name == "pitcher_base":
        _hollow_revolution(s, [(0.0, 0.0), (51.0, 0.0), (54.0, 5.0), (54.0, 235.0)], wall=3.0)
        _handle(s, -1.0, attach_x=61.5, reach=25.0, z_centre=140.0, half_height=65.0, tube=9.0)
    elif name == "phillips_screwdriver":
        # Lying on its side along x: grip, shaft, tapered tip; axis at the grip radius.
        s.add_convex(
            np.concatenate(
                [
                    _cylinder_x(13.0, 0.0),
                    _cylinder_x(15.5, 4.0),
                    _cylinder_x(15.5, 91.0),
                    _cylinder_x(12.0, 95.0),
                ]
            )
        )
        s.add_convex(np.concatenate([_cylinder_x(3.0, 94.0), _cylinder_x(3.0, 195.0)]))
        s.add_convex(np.concatenate([_cylinder_x(3.0, 195.0), _cylinder_x(0.8, 215.0)]))
    else:  # pragma: no cover - YCB_SPECS and this table are edited together
        raise AssertionError(name)
    return s


def _frozen(a: NDArray[np.float64] | NDArray[np.int64]) -> None:
    a.flags.writeable = False


def _arrays(m: mf.Manifold, shift: FloatArray) -> tuple[FloatArray, IndexArray]:
    mesh = m.to_mesh64()
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3] * _MM - shift
    f = np.asarray(mesh.tri_verts, dtype=np.int64)
    _frozen(v)
    _frozen(f)
    return v, f


def _make(spec: YcbSpec) -> ObjectModel:
    shape = _build(spec.name)
    union = mf.Manifold.batch_boolean(shape.solids, mf.OpType.Add)
    lo, hi = (np.asarray(b) for b in _bbox(union))
    has_axis = spec.name in ("mug", "pitcher_base")
    # Vessels with a handle keep the body axis as origin: that is the base centre.
    centre = np.zeros(2) if has_axis else 0.5 * (lo[:2] + hi[:2])
    shift = np.array([centre[0], centre[1], lo[2]]) * _MM
    vertices, faces = _arrays(union, shift)
    pieces = tuple(_arrays(p, shift) for p in shape.pieces)
    return ObjectModel(spec.name, spec.ycb_id, vertices, faces, pieces, spec.mass_kg)


def _bbox(m: mf.Manifold) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    b = m.bounding_box()
    return (b[0], b[1], b[2]), (b[3], b[4], b[5])


@functools.lru_cache(maxsize=1)
def default_objects() -> ObjectSet:
    """The eleven YCB objects of the paper, built once and cached (arrays are read-only).

    Names and ids (the YCB numbers) are stable: cracker_box 3, sugar_box 4,
    tomato_soup_can 5, mustard_bottle 6, tuna_fish_can 7, potted_meat_can 10,
    pitcher_base 19, bleach_cleanser 21, bowl 24, mug 25, phillips_screwdriver 43.
    Sizes and masses are in :data:`YCB_SPECS`.
    """
    return ObjectSet([_make(spec) for spec in YCB_SPECS.values()])


__all__ = ["YCB_SPECS", "YcbSpec", "default_objects"]
