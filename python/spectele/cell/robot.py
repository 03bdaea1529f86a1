"""The KUKA LBR iiwa 14 arm with a PG70-like parallel gripper and a wrist depth camera.

The arm is built in code into a :class:`mujoco.MjSpec` from its published kinematic
facts: seven revolute joints, each turning about its own frame's z axis, with the
usual alternating +-90 degree twists so that joints 2, 4 and 6 bend the arm. At
``q = 0`` the arm stands straight up and the flange is :data:`FLANGE_HEIGHT` above
the base. Links are capsules (collision and visual), with the given masses.

Frames (all right-handed, metres):

* ``flange`` site: the iiwa media flange, z along the last joint axis.
* gripper body: the flange frame; z is the approach direction, y the closing axis.
* ``tcp`` site: midway between the two finger pad centres, same axes as the gripper.
* ``depth_camera`` site: the optical frame of the wrist camera in the OpenCV
  convention (z forward along the optical axis, x right, y down). The camera sits
  beside the palm (+x side), looks along the approach direction and is tilted
  :data:`CAMERA_TILT` towards the tool axis. A MuJoCo camera of the same name (MuJoCo
  convention: looks along -z, y up) is added for rendering.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..errors import OutOfRangeError, ShapeError
from .transforms import make_transform, rotation_about, rotation_to_quat

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Joint names, j1 (base) to j7 (wrist).
JOINT_NAMES: tuple[str, ...] = tuple(f"iiwa_joint{i}" for i in range(1, 8))
#: Link body names, link0 (base) to link7 (carries the flange).
LINK_NAMES: tuple[str, ...] = tuple(f"iiwa_link{i}" for i in range(8))
#: Offsets along the chain (m): base->j1, j1->j2, ..., j6->j7, j7->flange.
LINK_OFFSETS: tuple[float, ...] = (0.1575, 0.2025, 0.2045, 0.2155, 0.1845, 0.2155, 0.081, 0.045)
#: Height of the flange above the base at q = 0 (m).
FLANGE_HEIGHT: float = float(sum(LINK_OFFSETS))
#: Symmetric joint limits (rad): q_i in [-JOINT_LIMITS[i], +JOINT_LIMITS[i]].
JOINT_LIMITS: tuple[float, ...] = (2.967, 2.094, 2.967, 2.094, 2.967, 2.094, 3.054)
#: Link masses (kg), link0 (base) to link7 (with flange).
LINK_MASSES: tuple[float, ...] = (5.0, 5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2)
#: Maximum joint torques (N m) used as actuator force limits.
JOINT_TORQUE_LIMITS: tuple[float, ...] = (320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0)
#: Capsule radius of each link (m), link0 to link7.
LINK_RADII: tuple[float, ...] = (0.07, 0.065, 0.065, 0.06, 0.06, 0.055, 0.05, 0.04)
#: Position-servo stiffness (N m / rad) and damping (N m s / rad) per joint.
JOINT_KP: tuple[float, ...] = (2000.0, 2000.0, 1000.0, 1000.0, 300.0, 300.0, 100.0)
JOINT_KV: tuple[float, ...] = (100.0, 100.0, 50.0, 50.0, 15.0, 15.0, 5.0)
JOINT_DAMPING: float = 0.5
JOINT_ARMATURE: float = 0.1

#: Palm box size (x, y, z) (m); it hangs from the flange along +z.
PALM_SIZE: tuple[float, float, float] = (0.080, 0.112, 0.078)
#: Finger pad size (x wide, y thick, z long along the approach) (m).
PAD_SIZE: tuple[float, float, float] = (0.020, 0.010, 0.060)
#: Largest distance between the inner pad faces (m).
GRIPPER_MAX_OPENING: float = 0.070
#: Finger force limit (N), per finger.
GRIPPER_FORCE_LIMIT: float = 100.0
GRIPPER_KP: float = 3000.0
GRIPPER_KV: float = 40.0
GRIPPER_MASS: float = 1.0
FINGER_MASS: float = 0.1
#: TCP position in the flange frame (m): between the pad centres.
TCP_OFFSET: float = PALM_SIZE[2] + PAD_SIZE[2] / 2.0
#: Wrist camera: optical centre in the flange frame (m) and tilt towards the tool axis (rad).
CAMERA_POSITION: tuple[float, float, float] = (0.07, 0.0, 0.05)
CAMERA_TILT: float = float(np.deg2rad(10.0))
CAMERA_FOVY_DEG: float = 45.0

#: Geom group of robot geoms.
ROBOT_GROUP: int = 1
#: Collision bits: the robot collides with objects only (not with itself or the static world).
ROBOT_CONTYPE: int = 2
ROBOT_CONAFFINITY: int = 4


def _twist(sign: float) -> FloatArray:
    """Quaternion of the +-90 degree twist about x between consecutive joint frames."""
    return rotation_to_quat(rotation_about("x", sign * np.pi / 2.0))


def _cylinder_inertia(mass: float, radius: float, length: float, axis: int) -> FloatArray:
    """Diagonal inertia of a solid cylinder of the given size about its centre."""
    radial = mass * (3.0 * radius**2 + length**2) / 12.0
    inertia = np.full(3, radial)
    inertia[axis] = mass * radius**2 / 2.0
    return inertia


def _add_link_geometry(
    body: mujoco.MjsBody, mass: float, radius: float, end: FloatArray, rgba: list[float]
) -> None:
    """Add a capsule from the body origin to ``end`` and an explicit inertia for ``mass``."""
    length = float(np.linalg.norm(end))
    axis = int(np.argmax(np.abs(end)))
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0.0, 0.0, 0.0, *end],
        size=[radius, 0.0, 0.0],
        group=ROBOT_GROUP,
        contype=ROBOT_CONTYPE,
        conaffinity=ROBOT_CONAFFINITY,
        rgba=rgba,
    )
    body.explicitinertial = True
    body.mass = mass
    body.ipos = end / 2.0
    body.inertia = _cylinder_inertia(mass, radius, length, axis)


def _add_box(
    body: mujoco.MjsBody, name: str, centre: list[float], size: tuple[float, ...], rgba: list[float]
) -> None:
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=centre,
        size=[s / 2.0 for s in size],
        group=ROBOT_GROUP,
        contype=ROBOT_CONTYPE,
        conaffinity=ROBOT_CONAFFINITY,
        rgba=rgba,
    )


def _add_gripper(spec: mujoco.MjSpec, flange_body: mujoco.MjsBody) -> None:
    """Add palm, fingers, TCP site and wrist camera below the flange of ``flange_body``."""
    grey = [0.35, 0.35, 0.38, 1.0]
    gripper = flange_body.add_body(name="gripper", pos=[0.0, 0.0, LINK_OFFSETS[-1]])
    gripper.explicitinertial = True
    gripper.mass = GRIPPER_MASS
    gripper.ipos = [0.0, 0.0, PALM_SIZE[2] / 2.0]
    gripper.inertia = _box_inertia(GRIPPER_MASS, PALM_SIZE)
    gripper.gravcomp = 1.0
    _add_box(gripper, "palm", [0.0, 0.0, PALM_SIZE[2] / 2.0], PALM_SIZE, grey)

    pad_z = PALM_SIZE[2] + PAD_SIZE[2] / 2.0
    half_open = GRIPPER_MAX_OPENING / 2.0
    for side, sign in (("left", 1.0), ("right", -1.0)):
        finger = gripper.add_body(
            name=f"finger_{side}", pos=[0.0, sign * (half_open + PAD_SIZE[1] / 2.0), pad_z]
        )
        finger.explicitinertial = True
        finger.mass = FINGER_MASS
        finger.inertia = _box_inertia(FINGER_MASS, PAD_SIZE)
        finger.gravcomp = 1.0
        # Joint value = closing travel of this finger: 0 fully open, half_open closed.
        finger.add_joint(
            name=f"finger_{side}_joint",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0.0, -sign, 0.0],
            range=[0.0, half_open],
            damping=5.0,
            armature=0.01,
        )
        _add_box(finger, f"pad_{side}", [0.0, 0.0, 0.0], PAD_SIZE, [0.2, 0.2, 0.2, 1.0])
        act = spec.add_actuator(
            name=f"finger_{side}_act",
            target=f"finger_{side}_joint",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[0] = GRIPPER_KP
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[0:3] = [0.0, -GRIPPER_KP, -GRIPPER_KV]
        act.ctrlrange = [0.0, half_open]
        act.forcerange = [-GRIPPER_FORCE_LIMIT, GRIPPER_FORCE_LIMIT]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE

    gripper.add_site(
        name="tcp", pos=[0.0, 0.0, TCP_OFFSET], size=[0.005, 0.0, 0.0], group=ROBOT_GROUP
    )

    # Wrist camera housing beside the palm (+x), a bar along y like a stereo camera.
    cx, cy, cz = CAMERA_POSITION
    _add_box(
        gripper, "camera_housing", [cx, cy, cz - 0.02], (0.04, 0.12, 0.04), [0.1, 0.3, 0.6, 1.0]
    )
    R_gripper_optical = rotation_about("y", -CAMERA_TILT)  # z leans towards -x (the tool axis)
    gripper.add_site(
        name="depth_camera",
        pos=list(CAMERA_POSITION),
        quat=rotation_to_quat(R_gripper_optical),
        size=[0.005, 0.0, 0.0],
        group=ROBOT_GROUP,
    )
    R_gripper_mjcam = R_gripper_optical @ np.diag([1.0, -1.0, -1.0])
    gripper.add_camera(
        name="depth_camera",
        pos=list(CAMERA_POSITION),
        quat=rotation_to_quat(R_gripper_mjcam),
        fovy=CAMERA_FOVY_DEG,
    )


def add_robot(spec: mujoco.MjSpec, base_position: tuple[float, float, float]) -> None:
    """Add the iiwa 14 with gripper and wrist camera to ``spec``, base at ``base_position``.

    Adds joints ``iiwa_joint1..7`` with position actuators ``iiwa_act1..7``, finger
    joints/actuators, and the sites ``flange``, ``tcp`` and ``depth_camera``. Robot
    bodies are gravity-compensated so the servos hold poses exactly at rest.
    """
    spec.compiler.degree = False  # joint ranges below are in radians
    orange = [1.0, 0.45, 0.05, 1.0]
    grey = [0.75, 0.75, 0.75, 1.0]
    base = spec.worldbody.add_body(name=LINK_NAMES[0], pos=list(base_position))
    _add_link_geometry(
        base, LINK_MASSES[0], LINK_RADII[0], np.array([0.0, 0.0, LINK_OFFSETS[0]]), grey
    )

    # (position of joint i frame in the previous frame, twist sign) for i = 1..7.
    # The offset to the next joint lies along local z (no twist before) or along local y
    # (after a +90 degree twist about x, world "up" at q = 0 is the local y axis).

    def up_z(d: float) -> FloatArray:
        return np.array([0.0, 0.0, d])

    def up_y(d: float) -> FloatArray:
        return np.array([0.0, d, 0.0])

    frames = [
        (up_z(LINK_OFFSETS[0]), 0.0),  # j1: axis vertical
        (up_z(LINK_OFFSETS[1]), +1.0),  # j2: bends
        (up_y(LINK_OFFSETS[2]), -1.0),  # j3: axis along the arm
        (up_z(LINK_OFFSETS[3]), +1.0),  # j4: bends
        (up_y(LINK_OFFSETS[4]), -1.0),  # j5: axis along the arm
        (up_z(LINK_OFFSETS[5]), +1.0),  # j6: bends
        (up_y(LINK_OFFSETS[6]), -1.0),  # j7: axis along the arm
    ]
    # Vector from joint i's frame to joint i+1's frame (or the flange), in joint i's frame.
    ends = [frames[i + 1][0] for i in range(6)] + [up_z(LINK_OFFSETS[7])]

    parent = base
    for i, ((pos, twist), end) in enumerate(zip(frames, ends, strict=True)):
        body = parent.add_body(name=LINK_NAMES[i + 1], pos=pos)
        if twist != 0.0:
            body.quat = _twist(twist)
        body.gravcomp = 1.0
        limit = JOINT_LIMITS[i]
        body.add_joint(
            name=JOINT_NAMES[i],
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0.0, 0.0, 1.0],
            range=[-limit, limit],
            damping=JOINT_DAMPING,
            armature=JOINT_ARMATURE,
        )
        _add_link_geometry(
            body, LINK_MASSES[i + 1], LINK_RADII[i + 1], end, orange if i % 2 == 1 else grey
        )
        act = spec.add_actuator(
            name=f"iiwa_act{i + 1}", target=JOINT_NAMES[i], trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[0] = JOINT_KP[i]
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[0:3] = [0.0, -JOINT_KP[i], -JOINT_KV[i]]
        act.ctrlrange = [-limit, limit]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-JOINT_TORQUE_LIMITS[i], JOINT_TORQUE_LIMITS[i]]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        parent = body

    parent.add_site(
        name="flange", pos=[0.0, 0.0, LINK_OFFSETS[7]], size=[0.005, 0.0, 0.0], group=ROBOT_GROUP
    )
    _add_gripper(spec, parent)


def _site_pose(data: mujoco.MjData, site_id: int) -> FloatArray:
    return make_transform(data.site_xmat[site_id].reshape(3, 3), data.site_xpos[site_id])


@dataclass(frozen=True)
class Robot:
    """Handles (ids and addresses) of the robot inside a compiled model."""

    model: mujoco.MjModel
    qpos_addresses: IntArray
    dof_addresses: IntArray
    arm_actuators: IntArray
    finger_qpos_addresses: IntArray
    finger_actuators: IntArray
    site_ids: dict[str, int]
    lower: FloatArray
    upper: FloatArray

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> Robot:
        """Look the robot's joints, actuators and sites up in ``model`` (built by add_robot)."""

        def joint(name: str) -> int:
            return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name))

        def actuator(name: str) -> int:
            return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name))

        arm_joints = [joint(n) for n in JOINT_NAMES]
        fingers = [joint(f"finger_{s}_joint") for s in ("left", "right")]
        sites = {
            n: int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n))
            for n in ("flange", "tcp", "depth_camera")
        }
        return cls(
            model=model,
            qpos_addresses=np.array([model.jnt_qposadr[j] for j in arm_joints], dtype=np.int64),
            dof_addresses=np.array([model.jnt_dofadr[j] for j in arm_joints], dtype=np.int64),
            arm_actuators=np.array([actuator(f"iiwa_act{i}") for i in range(1, 8)], dtype=np.int64),
            finger_qpos_addresses=np.array([model.jnt_qposadr[j] for j in fingers], dtype=np.int64),
            finger_actuators=np.array(
                [actuator(f"finger_{s}_act") for s in ("left", "right")], dtype=np.int64
            ),
            site_ids=sites,
            lower=np.array([model.jnt_range[j, 0] for j in arm_joints]),
            upper=np.array([model.jnt_range[j, 1] for j in arm_joints]),
        )

    def check_q(self, q: object) -> FloatArray:
        """Return ``q`` as a float (7,) array within the joint limits, or raise."""
        arr = np.asarray(q, dtype=np.float64)
        if arr.shape != (7,):
            raise ShapeError(f"joint vector must have shape (7,), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise OutOfRangeError("joint vector contains NaN or infinite values")
        bad = np.flatnonzero((arr < self.lower - 1e-9) | (arr > self.upper + 1e-9))
        if bad.size:
            i = int(bad[0])
            raise OutOfRangeError(
                f"joint {i + 1} value {arr[i]:.4f} rad is outside its limits "
                f"[{self.lower[i]:.3f}, {self.upper[i]:.3f}]"
            )
        return arr

    def arm_q(self, data: mujoco.MjData) -> FloatArray:
        """Current arm joint angles (7,) in ``data``."""
        return np.array(data.qpos[self.qpos_addresses], dtype=np.float64)

    def site_pose(self, data: mujoco.MjData, name: str) -> FloatArray:
        """``T_world_site`` of the ``flange``, ``tcp`` or ``depth_camera`` site (after forward)."""
        return _site_pose(data, self.site_ids[name])

    def T_world_camera(self, data: mujoco.MjData) -> FloatArray:
        """Pose of the wrist camera's optical frame (OpenCV: z forward, x right, y down)."""
        return _site_pose(data, self.site_ids["depth_camera"])

    def T_world_tcp(self, data: mujoco.MjData) -> FloatArray:
        """Pose of the tool frame (z approach, y closing axis)."""
        return _site_pose(data, self.site_ids["tcp"])

    def gripper_opening(self, data: mujoco.MjData) -> float:
        """Current distance between the inner pad faces (m)."""
        travel = float(np.sum(data.qpos[self.finger_qpos_addresses]))
        return GRIPPER_MAX_OPENING - travel

    def command_gripper(self, data: mujoco.MjData, opening: float) -> None:
        """Set the finger servos to reach ``opening`` (m, 0 to GRIPPER_MAX_OPENING)."""
        if not 0.0 <= opening <= GRIPPER_MAX_OPENING:
            raise OutOfRangeError(
                f"gripper opening must be within [0, {GRIPPER_MAX_OPENING}] m, got {opening}"
            )
        data.ctrl[self.finger_actuators] = (GRIPPER_MAX_OPENING - opening) / 2.0


def _box_inertia(mass: float, size: Sequence[float]) -> NDArray[np.float64]:
    """Principal moments of inertia of a solid box of full extents ``size``."""
    x, y, z = (float(v) ** 2 for v in size)
    moments: NDArray[np.float64] = mass / 12.0 * np.array([y + z, x + z, x + y])
    return moments


__all__ = [
    "CAMERA_TILT",
    "FLANGE_HEIGHT",
    "GRIPPER_FORCE_LIMIT",
    "GRIPPER_MAX_OPENING",
    "JOINT_LIMITS",
    "JOINT_NAMES",
    "LINK_MASSES",
    "LINK_NAMES",
    "LINK_OFFSETS",
    "ROBOT_GROUP",
    "Robot",
    "TCP_OFFSET",
    "add_robot",
]
