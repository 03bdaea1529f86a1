"""Tests of the simulated cell: robot model, heaps, IK and viewpoints."""

from __future__ import annotations

import time

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
trimesh = pytest.importorskip("trimesh")

from spectele.cell import (  # noqa: E402
    FLANGE_HEIGHT,
    GRIPPER_FORCE_LIMIT,
    GRIPPER_MAX_OPENING,
    JOINT_LIMITS,
    LINK_MASSES,
    Cell,
    Heap,
    UnreachableError,
    solve_ik,
    viewpoints_around,
)
from spectele.cell.robot import LINK_NAMES  # noqa: E402
from spectele.cell.scene import ROBOT_BASE  # noqa: E402
from spectele.cell.transforms import make_transform, rotation_log  # noqa: E402
from spectele.errors import OutOfRangeError, SpecteleError  # noqa: E402
from spectele.objects.model import ObjectModel, ObjectSet, UnknownObjectError  # noqa: E402

STANDINS = [
    ("box_a", "box", (0.10, 0.07, 0.05), 0.30),
    ("box_b", "box", (0.16, 0.06, 0.10), 0.50),
    ("can_a", "cyl", (0.033, 0.10), 0.35),
    ("box_c", "box", (0.07, 0.07, 0.07), 0.20),
    ("can_b", "cyl", (0.045, 0.12), 0.40),
    ("box_d", "box", (0.20, 0.05, 0.04), 0.25),
    ("can_c", "cyl", (0.03, 0.06), 0.15),
    ("box_e", "box", (0.12, 0.09, 0.03), 0.20),
    ("box_f", "box", (0.05, 0.05, 0.15), 0.30),
]


def make_standins() -> ObjectSet:
    """Nine boxes and cylinders, origin at the base centre, z up (convex piece = mesh)."""
    objects = []
    for i, (name, kind, dims, mass) in enumerate(STANDINS):
        if kind == "box":
            mesh = trimesh.creation.box(extents=dims)
        else:
            mesh = trimesh.creation.cylinder(radius=dims[0], height=dims[1], sections=24)
        mesh.apply_translation([0.0, 0.0, -mesh.bounds[0][2]])
        v = np.asarray(mesh.vertices, dtype=np.float64)
        f = np.asarray(mesh.faces, dtype=np.int64)
        objects.append(ObjectModel(name, i, v, f, ((v, f),), mass))
    return ObjectSet(objects)


@pytest.fixture(scope="module")
def objects() -> ObjectSet:
    return make_standins()


@pytest.fixture(scope="module")
def cell() -> Cell:
    return Cell()


@pytest.fixture(scope="module")
def heap(objects: ObjectSet) -> Heap:
    return Heap.generate(objects, count=8, seed=3)


# ------------------------------------------------------------------------ robot
def test_model_compiles_with_parts(cell: Cell) -> None:
    m = cell.model
    assert m.nu == 9  # 7 arm servos + 2 fingers
    for site in ("flange", "tcp", "depth_camera"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site) >= 0
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "depth_camera") >= 0
    assert len(cell.robot_geom_ids) > 0 and len(cell.static_geom_ids) > 0
    assert not set(cell.robot_geom_ids) & set(cell.static_geom_ids)


def test_flange_height_at_zero(cell: Cell) -> None:
    cell.move_arm_to(np.zeros(7))
    T = cell.robot.site_pose(cell.data, "flange")
    expected = 0.1575 + 0.2025 + 0.2045 + 0.2155 + 0.1845 + 0.2155 + 0.081 + 0.045
    assert FLANGE_HEIGHT == pytest.approx(expected)
    np.testing.assert_allclose(T[:3, 3], np.array(ROBOT_BASE) + [0, 0, expected], atol=1e-9)


def test_joint_limits_and_masses(cell: Cell) -> None:
    r = cell.robot
    np.testing.assert_allclose(r.upper, JOINT_LIMITS)
    np.testing.assert_allclose(r.lower, -np.array(JOINT_LIMITS))
    np.testing.assert_allclose(r.upper, [2.967, 2.094, 2.967, 2.094, 2.967, 2.094, 3.054])
    masses = [
        cell.model.body_mass[mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_BODY, n)]
        for n in LINK_NAMES
    ]
    np.testing.assert_allclose(masses, LINK_MASSES)
    np.testing.assert_allclose(masses, [5, 5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2])


def test_joints_bend_alternately(cell: Cell) -> None:
    """Joints 2, 4, 6 move the flange sideways; 1, 3, 5, 7 turn it about the arm axis."""
    for i in range(7):
        q = np.zeros(7)
        q[i] = 0.5
        cell.move_arm_to(q)
        p = cell.robot.site_pose(cell.data, "flange")[:3, 3]
        moved = np.linalg.norm(p[:2] - np.array(ROBOT_BASE[:2]))
        assert (moved > 0.01) == (i in (1, 3, 5)), i
    cell.move_arm_to(np.zeros(7))


def test_camera_frame_convention(cell: Cell) -> None:
    cell.move_arm_to(np.zeros(7))
    T = cell.T_world_camera()
    T_tcp = cell.T_world_tcp()
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9)
    # Looks along the approach direction, slightly tilted towards the tool axis.
    approach = T_tcp[:3, 2]
    assert 0.9 < T[:3, 2] @ approach < 0.999
    to_axis = T_tcp[:3, 3] - T[:3, 3]
    to_axis -= (to_axis @ approach) * approach
    assert T[:3, 2] @ to_axis > 0
    # MuJoCo camera looks along -z with y up: the same frame flipped about x.
    cam = mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_CAMERA, "depth_camera")
    R_mj = cell.data.cam_xmat[cam].reshape(3, 3)
    np.testing.assert_allclose(R_mj, T[:3, :3] @ np.diag([1, -1, -1]), atol=1e-9)


def test_gripper_opens_and_closes_with_bounded_force() -> None:
    box_v = trimesh.creation.box(extents=(0.03, 0.04, 0.03))
    v = np.asarray(box_v.vertices, float)
    f = np.asarray(box_v.faces, np.int64)
    c = Cell([ObjectModel("block", 0, v, f, ((v, f),), 0.1)])
    c.model.opt.gravity[:] = 0.0
    c.move_arm_to(np.zeros(7))
    c.set_gripper(GRIPPER_MAX_OPENING)
    c.step(250)
    assert c.robot.gripper_opening(c.data) == pytest.approx(0.070, abs=1e-4)
    c.set_object_pose("block", c.T_world_tcp() @ make_transform(np.eye(3), [0, 0, -0.015]))
    c.set_gripper(0.0)
    c.step(500)
    # The pads stop on the 40 mm block; the finger force saturates at its limit.
    assert c.robot.gripper_opening(c.data) == pytest.approx(0.040, abs=2e-3)
    forces = c.data.actuator_force[c.robot.finger_actuators]
    assert np.all(np.abs(forces) <= GRIPPER_FORCE_LIMIT + 1e-9)
    assert np.all(np.abs(forces) > 10.0)


# ------------------------------------------------------------------------- heap
def test_heap_deterministic(objects: ObjectSet, heap: Heap) -> None:
    again = Heap.generate(objects, count=8, seed=3)
    a, b = heap.poses(), again.poses()
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_allclose(a[name], b[name], atol=1e-9)
    other = Heap.generate(objects, count=8, seed=4).poses()
    assert set(other) != set(a) or any(not np.allclose(a[n], other[n]) for n in a if n in other)


def test_heap_rests_on_table_and_is_still(heap: Heap) -> None:
    assert heap.settled
    assert len(heap.names) + len(heap.fell_off) == 8
    cell = heap.cell
    for name in heap.names:
        low = cell.object_vertices_world(name)[:, 2].min()
        assert low >= cell.table_top_z - 0.002, name
        v, w = cell.object_speed(name)
        assert v < 0.01 and w < 0.1, name
        x, y = cell.object_pose(name)[:2, 3]
        x0, x1, y0, y1 = cell.table_extent
        assert x0 < x < x1 and y0 < y < y1


def test_heap_is_a_pile(heap: Heap) -> None:
    assert len(heap.cell.contacting_object_pairs()) >= 1


def test_heap_geom_ids(heap: Heap) -> None:
    ids = [set(heap.cell.object_geom_ids(n)) for n in heap.names]
    assert all(ids)
    for i in range(len(ids)):
        for j in range(i + 1, len(ids)):
            assert not ids[i] & ids[j]
    assert not ids[0] & set(heap.cell.robot_geom_ids)


def test_heap_settles_fast(objects: ObjectSet) -> None:
    start = time.perf_counter()
    h = Heap.generate(objects, count=8, seed=11)
    assert time.perf_counter() - start < 1.5
    assert h.settled


def test_heap_remove(objects: ObjectSet) -> None:
    h = Heap.generate(objects, count=6, seed=5)
    before = h.names
    victim = before[0]
    report = h.remove(victim)
    assert victim not in h.names and victim not in h.poses()
    assert victim in h.removed
    assert report.settled
    assert set(h.names) | set(report.fell_off) == set(before) - {victim}
    for name in h.names:
        assert h.cell.object_vertices_world(name)[:, 2].min() >= h.cell.table_top_z - 0.002
    with pytest.raises(UnknownObjectError, match="not in the heap"):
        h.remove(victim)


def test_heap_names(objects: ObjectSet) -> None:
    h = Heap.generate(objects, names=["box_a", "can_a"], seed=1)
    assert set(h.names) | set(h.fell_off) == {"box_a", "can_a"}


def test_standing_object_keeps_its_model_up_and_is_reproducible(objects: ObjectSet) -> None:
    h = Heap.standing(objects, "can_a", seed=2)
    assert h.settled and h.names == ("can_a",)
    T = h.poses()["can_a"]
    assert T[:3, 2] @ np.array([0.0, 0.0, 1.0]) > 0.999  # model z stays up
    lowest = h.cell.object_vertices_world("can_a")[:, 2].min()
    assert abs(lowest - h.cell.table_top_z) < 0.003
    np.testing.assert_allclose(Heap.standing(objects, "can_a", seed=2).poses()["can_a"], T)
    turned = Heap.standing(objects, "can_a", seed=3).poses()["can_a"]
    assert not np.allclose(turned, T)
    with pytest.raises(UnknownObjectError):
        Heap.standing(objects, "teapot")


def test_heap_bad_input(objects: ObjectSet) -> None:
    with pytest.raises(OutOfRangeError, match="between 1 and"):
        Heap.generate(objects, count=0)
    with pytest.raises(OutOfRangeError, match=r"\(9\), got 10"):
        Heap.generate(objects, count=10)
    with pytest.raises(UnknownObjectError, match="unknown object 'teapot'"):
        Heap.generate(objects, names=["box_a", "teapot"])
    with pytest.raises(ValueError):
        Heap.generate(objects, count=0)
    with pytest.raises(SpecteleError):
        Heap.generate(objects, names=["box_a", "box_a"])


def test_heap_with_default_objects() -> None:
    objects_pkg = pytest.importorskip("spectele.objects")
    default_objects = getattr(objects_pkg, "default_objects", None)
    if default_objects is None:
        pytest.skip("spectele.objects.default_objects() is not available yet")
    objs = default_objects()
    start = time.perf_counter()
    h = Heap.generate(objs, count=min(8, len(objs)), seed=0)
    wall = time.perf_counter() - start
    assert h.settled
    assert wall < 3.0
    for name in h.names:
        assert h.cell.object_vertices_world(name)[:, 2].min() >= h.cell.table_top_z - 0.002


# --------------------------------------------------------------------------- IK
def _frame_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    return (
        float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])),
        float(np.linalg.norm(rotation_log(T_a[:3, :3] @ T_b[:3, :3].T))),
    )


def test_ik_reaches_default_viewpoints(cell: Cell) -> None:
    views = viewpoints_around(cell.table_centre)
    assert len(views) == 4
    for T in views:
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
        # Optical axis points at the heap centre.
        to_centre = cell.table_centre - T[:3, 3]
        assert T[:3, 2] @ to_centre / np.linalg.norm(to_centre) == pytest.approx(1.0)
        q = solve_ik(cell, T, frame="depth_camera")
        assert np.all(q >= cell.robot.lower) and np.all(q <= cell.robot.upper)
        cell.move_arm_to(q)
        dp, dr = _frame_error(cell.T_world_camera(), T)
        assert dp < 1e-3 and dr < np.deg2rad(0.5)
        np.testing.assert_allclose(cell.arm_q, q)


def test_ik_tcp_frame(cell: Cell) -> None:
    T = make_transform(np.diag([1.0, -1.0, -1.0]), [0.1, 0.0, 0.25])  # pointing down
    q = solve_ik(cell, T, frame="tcp")
    cell.move_arm_to(q)
    dp, dr = _frame_error(cell.T_world_tcp(), T)
    assert dp < 1e-3 and dr < np.deg2rad(0.5)


def test_ik_unreachable(cell: Cell) -> None:
    T = make_transform(np.eye(3), np.array(ROBOT_BASE) + [2.0, 0.0, 0.5])
    with pytest.raises(UnreachableError, match="best residual") as info:
        solve_ik(cell, T)
    assert info.value.position_error > 0.5


def test_ik_bad_input(cell: Cell) -> None:
    with pytest.raises(ValueError, match="accepted: depth_camera, tcp, flange"):
        solve_ik(cell, np.eye(4), frame="elbow")
    with pytest.raises(ValueError, match="4x4"):
        solve_ik(cell, np.eye(3))
    with pytest.raises(ValueError, match="outside its limits"):
        cell.move_arm_to(np.full(7, 3.0))


def test_viewpoints_configurable() -> None:
    views = viewpoints_around(np.zeros(3), radius=0.3, height=0.4, count=6, tilt=0.2)
    assert len(views) == 6
    for T in views:
        assert np.arccos(-T[2, 2]) == pytest.approx(0.2)
        assert np.hypot(T[0, 3], T[1, 3]) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="count"):
        viewpoints_around(np.zeros(3), count=0)
