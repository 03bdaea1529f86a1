"""The simulated work cell: floor, table, drop bin, the robot and the objects of a heap.

Layout (world frame, metres, z up):

* floor plane at ``z = FLOOR_Z`` (-0.75);
* table: top :data:`TABLE_SIZE` (0.8 x 0.8) centred at :data:`TABLE_CENTRE` (0.1, 0, 0),
  top surface at ``z = 0``;
* robot base at :data:`ROBOT_BASE` (-0.45, 0, 0) on a pedestal beside the table's -x edge,
  so the arm reaches over the table centre with room to spare;
* drop bin: an open box of thin walls beside the table at :data:`BIN_CENTRE`
  (-0.15, 0.65), floor at ``z = BIN_FLOOR_Z``;
* objects: free bodies made of convex-piece mesh geoms, mass from the model.

Geom groups: static world :data:`STATIC_GROUP`, robot
:data:`~spectele.cell.robot.ROBOT_GROUP`, objects' convex pieces :data:`OBJECT_GROUP` and
objects' surface meshes :data:`OBJECT_SURFACE_GROUP` (seen by the camera, never colliding).
Objects collide with everything; the robot and the static world with objects only.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..errors import OutOfRangeError, SpecteleError
from ..objects.model import ObjectModel, UnknownObjectError
from .robot import ROBOT_GROUP, Robot, add_robot
from .transforms import check_transform, make_transform, rotation_to_quat

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

FLOOR_Z: float = -0.75
TABLE_CENTRE: tuple[float, float, float] = (0.1, 0.0, 0.0)
TABLE_SIZE: tuple[float, float] = (0.8, 0.8)
TABLE_THICKNESS: float = 0.04
ROBOT_BASE: tuple[float, float, float] = (-0.45, 0.0, 0.0)
BIN_CENTRE: tuple[float, float] = (-0.15, 0.65)
BIN_INNER_SIZE: tuple[float, float] = (0.30, 0.30)
BIN_WALL_HEIGHT: float = 0.15
BIN_WALL_THICKNESS: float = 0.01
BIN_FLOOR_Z: float = -0.30

STATIC_GROUP: int = 0
OBJECT_GROUP: int = 2
#: Group of the objects' surface meshes: what the camera sees (no collision, no mass).
OBJECT_SURFACE_GROUP: int = 3
STATIC_CONTYPE: int = 1
STATIC_CONAFFINITY: int = 4
OBJECT_CONTYPE: int = 4
OBJECT_CONAFFINITY: int = 7
OBJECT_FRICTION: tuple[float, float, float] = (0.8, 0.005, 0.0001)
#: Time constant (s) of the rotational drag on objects (damping = largest inertia / this).
OBJECT_SPIN_DECAY_TIME: float = 0.2
#: Where removed objects are parked: far from everything, weightless, not colliding.
PARK_ORIGIN: tuple[float, float, float] = (20.0, 20.0, 5.0)
#: Default simulation time step (s).
TIMESTEP: float = 0.002
#: Arm pose used while heaps settle: straight up, clear of the table.
HOME_Q: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _piece_volume(vertices: FloatArray, faces: NDArray[np.int64]) -> float:
    """Volume enclosed by a closed triangle mesh (divergence theorem)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(abs(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0)


def _static_box(
    spec: mujoco.MjSpec,
    name: str,
    centre: Sequence[float],
    size: Sequence[float],
    rgba: list[float],
) -> None:
    spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=list(centre),
        size=[s / 2.0 for s in size],
        group=STATIC_GROUP,
        contype=STATIC_CONTYPE,
        conaffinity=STATIC_CONAFFINITY,
        rgba=rgba,
    )


class Cell:
    """The world model: a compiled MuJoCo model and its state, with handles to its parts.

    ``Cell(objects)`` builds the cell with one free body per object (initially parked
    out of the way; see :meth:`set_object_pose`). ``model``/``data`` are the MuJoCo
    model and state; ``robot`` gives the arm's ids and frames.
    """

    def __init__(self, objects: Sequence[ObjectModel] = (), timestep: float = TIMESTEP) -> None:
        if not 0.0 < timestep <= 0.01:
            raise OutOfRangeError(f"timestep must be in (0, 0.01] s, got {timestep}")
        names = [o.name for o in objects]
        if len(set(names)) != len(names):
            raise SpecteleError(f"object names in a cell must be unique, got {names}")
        self.objects: dict[str, ObjectModel] = {o.name: o for o in objects}
        self.spec = self._build_spec(list(objects), timestep)
        self.model: mujoco.MjModel = self.spec.compile()
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self.robot = Robot.from_model(self.model)
        self._body_ids = {
            n: int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"obj_{n}"))
            for n in names
        }
        self._geom_ids = {
            n: np.flatnonzero(
                (self.model.geom_bodyid == b) & (self.model.geom_group == OBJECT_GROUP)
            ).astype(np.int64)
            for n, b in self._body_ids.items()
        }
        for b in self._body_ids.values():  # rotational drag: tames spin-ups on impact
            dof = int(self.model.jnt_dofadr[self.model.body_jntadr[b]])
            self.model.dof_damping[dof + 3 : dof + 6] = (
                float(self.model.body_inertia[b].max()) / OBJECT_SPIN_DECAY_TIME
            )
        self._parked: set[str] = set()
        for i, n in enumerate(names):
            self.park_object(n, slot=i)
        self.move_arm_to(np.array(HOME_Q))
        self.robot.command_gripper(self.data, 0.07)
        mujoco.mj_forward(self.model, self.data)

    # ----------------------------------------------------------------- building
    @staticmethod
    def _build_spec(objects: list[ObjectModel], timestep: float) -> mujoco.MjSpec:
        spec = mujoco.MjSpec()
        spec.modelname = "spectele_cell"
        spec.option.timestep = timestep
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.iterations = 30
        spec.option.ls_iterations = 10
        # Pyramidal cones: elliptic ones with mesh contacts blew up in piles (spin-ups).
        spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
        spec.option.impratio = 10.0  # stiffer friction: no creeping in the pile
        spec.worldbody.add_light(pos=[0.1, 0.0, 2.5], dir=[0.0, 0.0, -1.0])

        spec.worldbody.add_geom(
            name="floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            pos=[0.0, 0.0, FLOOR_Z],
            size=[3.0, 3.0, 0.1],
            group=STATIC_GROUP,
            contype=STATIC_CONTYPE,
            conaffinity=STATIC_CONAFFINITY,
            rgba=[0.6, 0.6, 0.6, 1.0],
        )
        tx, ty, tz = TABLE_CENTRE
        wood = [0.7, 0.55, 0.4, 1.0]
        _static_box(
            spec,
            "table_top",
            [tx, ty, tz - TABLE_THICKNESS / 2.0],
            [TABLE_SIZE[0], TABLE_SIZE[1], TABLE_THICKNESS],
            wood,
        )
        leg_h = tz - TABLE_THICKNESS - FLOOR_Z
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            _static_box(
                spec,
                f"table_leg{i}",
                [
                    tx + sx * (TABLE_SIZE[0] / 2 - 0.04),
                    ty + sy * (TABLE_SIZE[1] / 2 - 0.04),
                    FLOOR_Z + leg_h / 2.0,
                ],
                [0.05, 0.05, leg_h],
                wood,
            )
        bx, by, bz = ROBOT_BASE
        _static_box(
            spec,
            "pedestal",
            [bx, by, (bz + FLOOR_Z) / 2.0],
            [0.2, 0.2, bz - FLOOR_Z],
            [0.3, 0.3, 0.3, 1.0],
        )

        # Drop bin: floor and four thin walls, on a stand.
        cx, cy = BIN_CENTRE
        ix, iy = BIN_INNER_SIZE
        t, h = BIN_WALL_THICKNESS, BIN_WALL_HEIGHT
        blue = [0.2, 0.4, 0.8, 1.0]
        _static_box(
            spec, "bin_floor", [cx, cy, BIN_FLOOR_Z - t / 2.0], [ix + 2 * t, iy + 2 * t, t], blue
        )
        zc = BIN_FLOOR_Z + h / 2.0
        _static_box(spec, "bin_wall_xp", [cx + (ix + t) / 2, cy, zc], [t, iy + 2 * t, h], blue)
        _static_box(spec, "bin_wall_xm", [cx - (ix + t) / 2, cy, zc], [t, iy + 2 * t, h], blue)
        _static_box(spec, "bin_wall_yp", [cx, cy + (iy + t) / 2, zc], [ix, t, h], blue)
        _static_box(spec, "bin_wall_ym", [cx, cy - (iy + t) / 2, zc], [ix, t, h], blue)
        stand_h = BIN_FLOOR_Z - t - FLOOR_Z
        _static_box(
            spec,
            "bin_stand",
            [cx, cy, FLOOR_Z + stand_h / 2],
            [0.1, 0.1, stand_h],
            [0.3, 0.3, 0.3, 1.0],
        )

        add_robot(spec, ROBOT_BASE)

        for obj in objects:
            body = spec.worldbody.add_body(name=f"obj_{obj.name}", pos=list(PARK_ORIGIN))
            body.add_freejoint(name=f"obj_{obj.name}_free")
            volumes = [
                _piece_volume(np.asarray(v, float), np.asarray(f, np.int64))
                for v, f in obj.convex_pieces
            ]
            total = sum(volumes)
            if not obj.convex_pieces:
                raise SpecteleError(f"object {obj.name!r} has no convex pieces to collide with")
            for k, (verts, faces) in enumerate(obj.convex_pieces):
                mesh_name = f"mesh_{obj.name}_{k}"
                spec.add_mesh(
                    name=mesh_name,
                    uservert=np.asarray(verts, np.float64).reshape(-1).tolist(),
                    userface=np.asarray(faces, np.int64).reshape(-1).astype(np.int32).tolist(),
                )
                share = volumes[k] / total if total > 0 else 1.0 / len(volumes)
                body.add_geom(
                    name=f"obj_{obj.name}_{k}",
                    type=mujoco.mjtGeom.mjGEOM_MESH,
                    meshname=mesh_name,
                    mass=float(obj.mass) * share,
                    group=OBJECT_GROUP,
                    contype=OBJECT_CONTYPE,
                    conaffinity=OBJECT_CONAFFINITY,
                    condim=3,
                    friction=list(OBJECT_FRICTION),
                    rgba=[0.9, 0.3, 0.3, 1.0],
                )
            # The surface mesh, for sensing only: it neither collides nor weighs.
            spec.add_mesh(
                name=f"surface_{obj.name}",
                uservert=np.asarray(obj.vertices, np.float64).reshape(-1).tolist(),
                userface=np.asarray(obj.faces, np.int64).reshape(-1).astype(np.int32).tolist(),
            )
            body.add_geom(
                name=f"obj_{obj.name}_surface",
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname=f"surface_{obj.name}",
                mass=0.0,
                group=OBJECT_SURFACE_GROUP,
                contype=0,
                conaffinity=0,
                rgba=[0.9, 0.3, 0.3, 1.0],
            )
        return spec

    # ------------------------------------------------------------------- layout
    @property
    def table_top_z(self) -> float:
        """Height of the table's top surface (m)."""
        return float(TABLE_CENTRE[2])

    @property
    def table_extent(self) -> tuple[float, float, float, float]:
        """Table top area as ``(x_min, x_max, y_min, y_max)`` in world coordinates (m)."""
        tx, ty, _ = TABLE_CENTRE
        hx, hy = TABLE_SIZE[0] / 2.0, TABLE_SIZE[1] / 2.0
        return (tx - hx, tx + hx, ty - hy, ty + hy)

    @property
    def table_centre(self) -> FloatArray:
        """Centre of the table's top surface (3,)."""
        return np.array(TABLE_CENTRE, dtype=np.float64)

    @property
    def object_names(self) -> tuple[str, ...]:
        """Names of all objects in the cell, parked ones included."""
        return tuple(self._body_ids)

    @property
    def robot_geom_ids(self) -> IntArray:
        """Ids of the robot's geoms (arm, gripper, camera housing)."""
        return np.flatnonzero(self.model.geom_group == ROBOT_GROUP).astype(np.int64)

    @property
    def static_geom_ids(self) -> IntArray:
        """Ids of the static world's geoms (floor, table, pedestal, bin)."""
        return np.flatnonzero(self.model.geom_group == STATIC_GROUP).astype(np.int64)

    def object_geom_ids(self, name: str) -> IntArray:
        """Ids of the convex-piece geoms of object ``name``."""
        return np.array(self._geom_ids[self._check_name(name)], dtype=np.int64)

    @property
    def object_dofs(self) -> IntArray:
        """Indices of the degrees of freedom of all objects' free joints."""
        starts = [
            int(self.model.jnt_dofadr[self.model.body_jntadr[b]]) for b in self._body_ids.values()
        ]
        return np.array([s + k for s in starts for k in range(6)], dtype=np.int64)

    def object_body_id(self, name: str) -> int:
        """MuJoCo body id of object ``name``."""
        return self._body_ids[self._check_name(name)]

    def _check_name(self, name: str) -> str:
        if name not in self._body_ids:
            raise UnknownObjectError(
                f"unknown object {name!r}; the cell holds: {', '.join(sorted(self._body_ids))}"
            )
        return name

    # ------------------------------------------------------------------ objects
    def _qpos_address(self, name: str) -> int:
        joint = self.model.body_jntadr[self.object_body_id(name)]
        return int(self.model.jnt_qposadr[joint])

    def _dof_address(self, name: str) -> int:
        joint = self.model.body_jntadr[self.object_body_id(name)]
        return int(self.model.jnt_dofadr[joint])

    def object_pose(self, name: str) -> FloatArray:
        """Current ``T_world_object`` of object ``name`` (4x4)."""
        a = self._qpos_address(name)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, self.data.qpos[a + 3 : a + 7])
        return make_transform(R.reshape(3, 3), self.data.qpos[a : a + 3])

    def set_object_pose(self, name: str, T_world_object: FloatArray) -> None:
        """Place object ``name`` at ``T_world_object`` at rest and make it active again."""
        T = check_transform(T_world_object, "T_world_object")
        a, v = self._qpos_address(name), self._dof_address(name)
        self.data.qpos[a : a + 3] = T[:3, 3]
        self.data.qpos[a + 3 : a + 7] = rotation_to_quat(T[:3, :3])
        self.data.qvel[v : v + 6] = 0.0
        self._set_active(name, True)

    def object_speed(self, name: str) -> tuple[float, float]:
        """Linear (m/s) and angular (rad/s) speed of object ``name``."""
        v = self._dof_address(name)
        qvel = self.data.qvel[v : v + 6]
        return float(np.linalg.norm(qvel[:3])), float(np.linalg.norm(qvel[3:]))

    def _set_active(self, name: str, active: bool) -> None:
        body = self.object_body_id(name)
        self.model.body_gravcomp[body] = 0.0 if active else 1.0
        geoms = self._geom_ids[name]
        self.model.geom_contype[geoms] = OBJECT_CONTYPE if active else 0
        self.model.geom_conaffinity[geoms] = OBJECT_CONAFFINITY if active else 0
        if active:
            self._parked.discard(name)
        else:
            self._parked.add(name)

    def park_object(self, name: str, slot: int | None = None) -> None:
        """Take object ``name`` out of the scene: far away, weightless and not colliding."""
        if slot is None:
            slot = self.object_names.index(self._check_name(name))
        a, v = self._qpos_address(name), self._dof_address(name)
        self.data.qpos[a : a + 3] = np.array(PARK_ORIGIN) + [0.5 * slot, 0.0, 0.0]
        self.data.qpos[a + 3 : a + 7] = [1.0, 0.0, 0.0, 0.0]
        self.data.qvel[v : v + 6] = 0.0
        self._set_active(name, False)

    def is_parked(self, name: str) -> bool:
        """Whether object ``name`` is parked (removed from the scene)."""
        return self._check_name(name) in self._parked

    @property
    def active_object_names(self) -> tuple[str, ...]:
        """Names of the objects in the scene (not parked)."""
        return tuple(n for n in self._body_ids if n not in self._parked)

    def object_vertices_world(self, name: str) -> FloatArray:
        """Surface mesh vertices of object ``name`` in world coordinates (V, 3)."""
        T = self.object_pose(name)
        verts = np.asarray(self.objects[name].vertices, dtype=np.float64)
        world: FloatArray = verts @ T[:3, :3].T + T[:3, 3]
        return world

    # -------------------------------------------------------------------- robot
    def move_arm_to(self, q: FloatArray) -> None:
        """Set the arm joints to ``q`` (7,) kinematically, hold them there, and run mj_forward."""
        q = self.robot.check_q(q)
        self.data.qpos[self.robot.qpos_addresses] = q
        self.data.qvel[self.robot.dof_addresses] = 0.0
        self.data.ctrl[self.robot.arm_actuators] = q
        mujoco.mj_forward(self.model, self.data)

    @property
    def arm_q(self) -> FloatArray:
        """Current arm joint angles (7,)."""
        return self.robot.arm_q(self.data)

    def T_world_camera(self) -> FloatArray:
        """Current wrist camera optical frame (OpenCV convention), ``T_world_camera`` (4x4)."""
        return self.robot.T_world_camera(self.data)

    def T_world_tcp(self) -> FloatArray:
        """Current tool frame ``T_world_tcp`` (4x4): z approach, y closing axis."""
        return self.robot.T_world_tcp(self.data)

    def set_gripper(self, opening: float) -> None:
        """Command the fingers to ``opening`` (m between pads); they move when stepped."""
        self.robot.command_gripper(self.data, opening)

    # --------------------------------------------------------------- simulation
    def step(self, steps: int = 1) -> None:
        """Advance the simulation by ``steps`` time steps."""
        mujoco.mj_step(self.model, self.data, nstep=steps)

    def forward(self) -> None:
        """Recompute derived quantities (poses, contacts) for the current state."""
        mujoco.mj_forward(self.model, self.data)

    def contacting_object_pairs(self) -> set[tuple[str, str]]:
        """Pairs of object names (sorted) whose geoms are in contact now."""
        owner = {int(g): n for n, ids in self._geom_ids.items() for g in ids}
        pairs: set[tuple[str, str]] = set()
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            a, b = owner.get(int(c.geom1)), owner.get(int(c.geom2))
            if a is not None and b is not None and a != b and c.dist < 1e-3:
                pairs.add((min(a, b), max(a, b)))
        return pairs


__all__ = [
    "BIN_CENTRE",
    "Cell",
    "FLOOR_Z",
    "HOME_Q",
    "OBJECT_GROUP",
    "OBJECT_SURFACE_GROUP",
    "ROBOT_BASE",
    "STATIC_GROUP",
    "TABLE_CENTRE",
    "TABLE_SIZE",
]
