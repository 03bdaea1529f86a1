"""Procedural object surfaces, sampled as point clouds with outward normals.

Objects are unions of simple solids (boxes and capped cylinders). Each solid
is sampled uniformly over its surface, and samples that lie inside another
solid of the union are dropped, so that what remains is the union's outer
surface with exact normals. The shapes here are stand-ins made by spectele's
own code; no mesh files are needed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from .point_cloud import PointCloud
from .spectral.so3 import euler_zyz_to_matrix

FloatArray = NDArray[np.float64]


class Solid(Protocol):
    """A solid that can sample its own surface and tell points inside it."""

    def area(self) -> float: ...

    def sample(self, count: int, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]: ...

    def contains(self, points: FloatArray, margin: float) -> NDArray[np.bool_]: ...


@dataclass(frozen=True)
class Box:
    """A box with half extents ``half`` (local x, y, z), posed by ``T_object_box``."""

    half: tuple[float, float, float]
    T_object_box: FloatArray = field(default_factory=lambda: np.eye(4))

    def area(self) -> float:
        a, b, c = self.half
        return 8.0 * (a * b + b * c + a * c)

    def sample(self, count: int, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        h = np.asarray(self.half)
        face_areas = np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]]).repeat(2)
        face = rng.choice(6, size=count, p=face_areas / face_areas.sum())
        axis, sign = face // 2, np.where(face % 2 == 0, 1.0, -1.0)
        local = rng.uniform(-1, 1, size=(count, 3)) * h
        local[np.arange(count), axis] = sign * h[axis]
        normals = np.zeros((count, 3))
        normals[np.arange(count), axis] = sign
        return _to_object(self.T_object_box, local, normals)

    def contains(self, points: FloatArray, margin: float) -> NDArray[np.bool_]:
        local = _to_local(self.T_object_box, points)
        inside: NDArray[np.bool_] = np.all(np.abs(local) < np.asarray(self.half) - margin, axis=1)
        return inside


@dataclass(frozen=True)
class Cylinder:
    """A capped cylinder along its local z (``radius``, ``half_height``), posed by
    ``T_object_cylinder``."""

    radius: float
    half_height: float
    T_object_cylinder: FloatArray = field(default_factory=lambda: np.eye(4))

    def area(self) -> float:
        return 2 * np.pi * self.radius * (2 * self.half_height) + 2 * np.pi * self.radius**2

    def sample(self, count: int, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        r, hh = self.radius, self.half_height
        side_area, cap_area = 2 * np.pi * r * 2 * hh, np.pi * r * r
        part = rng.choice(3, size=count, p=np.array([side_area, cap_area, cap_area]) / self.area())
        angle = rng.uniform(0, 2 * np.pi, count)
        radial = np.stack([np.cos(angle), np.sin(angle), np.zeros(count)], axis=1)
        local = radial * r
        local[:, 2] = rng.uniform(-hh, hh, count)
        normals = radial.copy()
        caps = part > 0
        cap_sign = np.where(part[caps] == 1, 1.0, -1.0)
        local[caps] = radial[caps] * (r * np.sqrt(rng.uniform(0, 1, caps.sum())))[:, None]
        local[caps, 2] = cap_sign * hh
        normals[caps] = np.array([0.0, 0.0, 1.0]) * cap_sign[:, None]
        return _to_object(self.T_object_cylinder, local, normals)

    def contains(self, points: FloatArray, margin: float) -> NDArray[np.bool_]:
        local = _to_local(self.T_object_cylinder, points)
        radial = np.hypot(local[:, 0], local[:, 1]) < self.radius - margin
        inside: NDArray[np.bool_] = radial & (np.abs(local[:, 2]) < self.half_height - margin)
        return inside


@dataclass(frozen=True)
class CompoundShape:
    """A named union of solids in the object frame."""

    name: str
    solids: tuple[Solid, ...]

    def sample(self, count: int, seed: int = 0) -> PointCloud:
        """About ``count`` points spread uniformly over the union's outer surface."""
        rng = np.random.default_rng(seed)
        areas = np.array([s.area() for s in self.solids])
        # Oversample: samples buried inside other solids are dropped below.
        per_solid = np.maximum(1, np.round(1.3 * count * areas / areas.sum())).astype(int)
        points, normals = [], []
        for index, (solid, n) in enumerate(zip(self.solids, per_solid, strict=True)):
            p, nrm = solid.sample(int(n), rng)
            others = [s for i, s in enumerate(self.solids) if i != index]
            buried = np.zeros(len(p), dtype=bool)
            for other in others:
                buried |= other.contains(p, margin=-1e-9)
            points.append(p[~buried])
            normals.append(nrm[~buried])
        p, nrm = np.vstack(points), np.vstack(normals)
        keep = rng.permutation(len(p))[:count]
        return PointCloud(p[keep], nrm[keep])


def pose(
    rotation: FloatArray | None = None, translation: tuple[float, float, float] = (0, 0, 0)
) -> FloatArray:
    """A 4x4 pose from a rotation matrix and a translation."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def mustard_bottle() -> CompoundShape:
    """A mustard-bottle-like object (YCB 006 proportions): a flattened body, a
    shoulder, an off-centre neck and a tilted nozzle; origin at the body's base centre."""
    tilt = euler_zyz_to_matrix(0.0, 0.35, 0.0)
    return CompoundShape(
        "mustard_bottle",
        (
            Box((0.048, 0.029, 0.065), pose(translation=(0.0, 0.0, 0.065))),
            Box((0.036, 0.024, 0.02), pose(translation=(0.008, 0.0, 0.145))),
            Cylinder(0.014, 0.018, pose(translation=(0.018, 0.0, 0.175))),
            Cylinder(0.006, 0.012, pose(tilt, translation=(0.023, 0.0, 0.198))),
        ),
    )


def _to_object(
    T: FloatArray, local: FloatArray, normals: FloatArray
) -> tuple[FloatArray, FloatArray]:
    return local @ T[:3, :3].T + T[:3, 3], normals @ T[:3, :3].T


def _to_local(T: FloatArray, points: FloatArray) -> FloatArray:
    result: FloatArray = (points - T[:3, 3]) @ T[:3, :3]
    return result
