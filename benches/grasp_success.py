"""Physics test of the top-ranked grasp in MuJoCo, beside a plain antipodal sampler.

The gripper alone (a floating PG70-like hand on a weld to a mocap target, as
stiff as the simulation allows: a softer weld let the hand sag up to 15 cm
under the heavier objects, which an arm holding its pose does not) starts at
the pre-grasp pose, moves straight in along its approach axis to the
grasp, closes at 0.1 m/s per finger with a limited finger force, lifts 20 cm
and holds. Success: the object is still up (risen at least 15 cm) at the
end. Collision at approach: before closing, the palm touches anything, a
finger touches the table or another object, or the target is pushed more
than 15 mm.

Isolated objects: each object of the set standing alone on the table as its
model stands (model z up, a random turn about the vertical:
``Heap.standing``), planned on its surface cloud (the part above the table).
A setting with no grasp, or no baseline grasp, counts as a failed trial (and
under "no grasp"). Until this protocol, each was dropped with a random
orientation; where it came to rest the pose, not the planner, decided four of
the eleven trials: the tuna and potted meat cans lying on a face wider than
the 70 mm opening every way, the mustard and bleach bottles on their sides,
held by the cap alone 9 to 12 cm from the centre of mass. Random rest poses
are what the heaps test; the dropped setting is still run and reported
("dropped spectgrasp") but not part of the target. Heaps:
six objects, scanned from four views; each target found by the pose estimator and planned on its
model surface at the estimated pose (the scan alone shows each object from one
side, with no opposite surfaces to pinch), against the whole scanned scene and
the space around the target that the cameras did not see through
(``unobserved_space``: the hidden sides of the neighbours). The baseline
picks, for the same object cloud and scene, the first random antipodal pair
in force closure with a grasp that passes the same collision checks, hidden
space included (each pair tried from eight approach directions about its
closing axis).

Beside the heap rows, not part of the target: "heap true scene", each heap
target planned as if perception were perfect (its model surface at its true
pose, against the true surfaces of the other objects, nothing unobserved).
Where the estimated row fails and this one succeeds, perception (the pose,
the scan's coverage, or the unobserved space kept out of) cost the trial;
where both fail, the planner or the gripper did. Below the table, how many
heap targets the pose estimator reported not found (where the operator would
be warned before any grasp) and how many of those the grasp lifted anyway.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import mujoco
import numpy as np
import spectele as st
from pose_accuracy import add_s, rotation_error_deg  # benches/ is on sys.path as a script
from spectele.acquisition import scan_heap
from spectele.cell import Heap
from spectele.cell.scene import Cell
from spectele.grasp import check_grasp
from spectele.grasp.at_pose import posed_target
from spectele.objects import ObjectSet, default_objects, reference_cloud
from spectele.pose import PoseEstimator, viewpoints_of

FINGER_FORCE = 40.0  # N per finger
#: The jaw servo: position gain (N/m) stiff enough that a finger stopped by the
#: object pushes with the full FINGER_FORCE (as a force-limited gripper does)
#: once its set point is 1 mm past the stop, whatever the width; velocity gain
#: (N s/m) that damps it.
JAW_KP = FINGER_FORCE / 0.001
JAW_KV = 380.0
#: How fast the set point of each finger moves when the jaws close (m/s), about
#: a PG70's speed. The force limit caps the servo's whole output, so a set point
#: stepped to closed drove the pads in at over 1 m/s whatever the velocity gain,
#: and they knocked light objects (a mug by its handle) out of the jaws.
CLOSING_SPEED = 0.1
APPROACH = 0.10
LIFT = 0.20
GRIPPER = st.ParallelJawGripper.pg70()
FRICTION = 0.5
VERBOSE = False


def build_world(cell: Cell) -> tuple[mujoco.MjModel, dict[str, Any]]:
    """The heap's world with the robot and a floating gripper added."""
    spec = Cell._build_spec(list(cell.objects.values()), float(cell.model.opt.timestep))
    g = GRIPPER
    L, T = g.pad_length, g.pad_thickness
    px, py, pz = g.palm_size
    target = spec.worldbody.add_body(name="fg_target", mocap=True, pos=[0.0, 0.0, 2.0])
    hand = spec.worldbody.add_body(name="fg_hand", pos=[0.0, 0.0, 2.0])
    hand.add_freejoint(name="fg_free")
    hand.gravcomp = 1.0
    bits = {"contype": 4, "conaffinity": 4}
    hand.add_geom(
        name="fg_palm",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.0, 0.0, -L / 2 - pz / 2],
        size=[px / 2, py / 2, pz / 2],
        mass=1.0,
        **bits,
    )
    for side, sign in (("a", 1.0), ("b", -1.0)):
        finger = hand.add_body(
            name=f"fg_finger_{side}", pos=[0.0, sign * (g.max_opening / 2 + T / 2), 0.0]
        )
        finger.gravcomp = 1.0
        finger.add_joint(
            name=f"fg_slide_{side}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0.0, -sign, 0.0],
            range=[0.0, g.max_opening / 2],
            damping=20.0,
        )
        finger.add_geom(
            name=f"fg_pad_{side}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[g.pad_width / 2, T / 2, L / 2],
            mass=0.1,
            friction=[1.0, 0.005, 0.0001],
            condim=4,
            # Contacts as stiff as MuJoCo keeps stable (twice the step), the
            # pads' settings overriding the objects': at the default 0.02 s a
            # pad squeezing with 40 N sank 1.4 mm into a 3 mm pitcher wall from
            # each side, and the jaws closed through it.
            priority=1,
            solref=[2.0 * float(cell.model.opt.timestep), 1.0],
            **bits,
        )
        act = spec.add_actuator(
            name=f"fg_act_{side}", target=f"fg_slide_{side}", trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[0] = JAW_KP
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[0:3] = [0.0, -JAW_KP, -JAW_KV]
        act.forcerange = [-FINGER_FORCE, FINGER_FORCE]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    weld = spec.add_equality(
        name="fg_weld",
        type=mujoco.mjtEq.mjEQ_WELD,
        name1="fg_hand",
        name2="fg_target",
        objtype=mujoco.mjtObj.mjOBJ_BODY,
    )
    # As stiff as MuJoCo keeps stable (twice the step): the hand stands for an
    # arm that holds its pose under the payload. At 0.01 s the hand lagged its
    # target by 15 cm under the 1.1 kg bleach bottle and set it down again.
    weld.solref = [2.0 * float(cell.model.opt.timestep), 1.0]
    del target
    model = spec.compile()
    ids = {
        "hand": mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "fg_hand"),
        "palm": mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "fg_palm"),
        "pads": {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"fg_pad_{s}") for s in "ab"},
        "acts": [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"fg_act_{s}") for s in "ab"
        ],
        "free": model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "fg_free")],
        "mocap": model.body_mocapid[
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "fg_target")
        ],
    }
    return model, ids


def _ease(t: float) -> float:
    """Smooth 0-to-1 ramp with zero speed at both ends."""
    t = min(1.0, max(0.0, t))
    return t * t * (3.0 - 2.0 * t)


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(-1))
    return q


def close_jaws(
    model: mujoco.MjModel, data: mujoco.MjData, ids: dict[str, Any], travel: float, seconds: float
) -> None:
    """Step ``seconds`` with each finger's set point moving from ``travel``
    (its closing travel at the start) towards closed at CLOSING_SPEED."""
    closed = GRIPPER.max_opening / 2
    dt = model.opt.timestep
    for k in range(int(seconds / dt)):
        for act in ids["acts"]:
            data.ctrl[act] = min(travel + CLOSING_SPEED * (k + 1) * dt, closed)
        mujoco.mj_step(model, data)


def trial(
    model: mujoco.MjModel, ids: dict[str, Any], cell: Cell, target: str, T: np.ndarray, width: float
) -> tuple[bool, bool]:
    """(success, collided at approach) of one grasp in the heap's world."""
    data = mujoco.MjData(model)
    data.qpos[: cell.data.qpos.size] = cell.data.qpos  # the settled heap (same layout first)
    pre = T.copy()
    pre[:3, 3] -= APPROACH * T[:3, 2]
    a = ids["free"]
    data.qpos[a : a + 3] = pre[:3, 3]
    data.qpos[a + 3 : a + 7] = _quat(pre[:3, :3])
    m = ids["mocap"]
    data.mocap_pos[m], data.mocap_quat[m] = pre[:3, 3], _quat(pre[:3, :3])
    opening = min(width + 0.02, GRIPPER.max_opening)
    travel = (GRIPPER.max_opening - opening) / 2
    finger_q = [model.jnt_qposadr[model.actuator_trnid[act, 0]] for act in ids["acts"]]
    for act, qa in zip(ids["acts"], finger_q, strict=True):
        data.ctrl[act] = travel
        data.qpos[qa] = travel
    mujoco.mj_forward(model, data)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"obj_{target}")
    start = data.xpos[body].copy()
    dt = model.opt.timestep
    table_geoms = {g for g in range(model.ngeom) if model.geom_bodyid[g] == 0}
    ours = {ids["palm"], *ids["pads"]}
    collided = False
    why = ""
    steps = int(1.0 / dt)
    for k in range(steps + int(0.2 / dt)):
        s = _ease(k / steps)
        data.mocap_pos[m] = (1 - s) * pre[:3, 3] + s * T[:3, 3]
        mujoco.mj_step(model, data)
        for c in data.contact[: data.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 not in ours and g2 not in ours:
                continue
            mine, other = (g1, g2) if g1 in ours else (g2, g1)
            other_body = int(model.geom_bodyid[other])
            if mine == ids["palm"] or other in table_geoms or other_body != body:
                if model.body_rootid[other_body] != ids["hand"]:
                    collided = True
                    why = why or f"{model.geom(mine).name} touches {model.geom(other).name}"
        if np.linalg.norm(data.xpos[body] - start) > 0.015:
            collided = True
            why = why or "target pushed"
    if VERBOSE:
        print(f"    {target}: approach {'collides: ' + why if collided else 'clear'}")
    close_jaws(model, data, ids, travel, 0.6)
    z0 = data.xpos[body][2]
    lift_steps = int(1.0 / dt)
    top = T[:3, 3] + np.array([0.0, 0.0, LIFT])
    for k in range(lift_steps + int(1.0 / dt)):
        s = _ease(k / lift_steps)
        data.mocap_pos[m] = (1 - s) * T[:3, 3] + s * top
        mujoco.mj_step(model, data)
    risen = data.xpos[body][2] - z0
    if VERBOSE:
        print(f"    {target}: risen {risen:.3f} m")
    return bool(risen > 0.75 * LIFT), collided


def antipodal_baseline(
    obj: st.PointCloud,
    scene: st.PointCloud,
    rng: np.random.Generator,
    tries: int = 400,
    approaches: int = 8,
    occluded: np.ndarray | None = None,
) -> tuple[np.ndarray, float] | None:
    """The first random force-closure pair with a grasp that passes the
    collision checks (against the scene, the object cloud and the
    ``occluded`` points, as the planner checks): each pair is tried from
    ``approaches`` directions evenly about its closing axis, from a random
    start, as a plain sampler would turn the hand until it fits."""
    p, n = obj.points, obj.normals
    if scene is not obj:
        scene = st.PointCloud(
            np.vstack([scene.points, obj.points]), np.vstack([scene.normals, obj.normals])
        )
    cos_cone = 1.0 / np.sqrt(1.0 + FRICTION**2)
    for _ in range(tries):
        i = int(rng.integers(len(p)))
        d = p[i] - p  # from candidates b to a = p[i]
        w = np.linalg.norm(d, axis=1)
        ok = (w > 1e-3) & (w < GRIPPER.max_opening - 0.002)
        u = np.divide(d, w[:, None], out=np.zeros_like(d), where=w[:, None] > 0)
        ok &= (u @ n[i] > cos_cone) & (np.einsum("ij,ij->i", -n, u) > cos_cone)
        if not ok.any():
            continue
        j = int(rng.choice(np.flatnonzero(ok)))
        y = u[j]
        helper = np.eye(3)[int(np.argmin(np.abs(y)))]
        e1 = np.cross(y, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(y, e1)
        start = rng.uniform(0, 2 * np.pi)
        for angle in start + 2 * np.pi * np.arange(approaches) / approaches:
            z = np.cos(angle) * e1 + np.sin(angle) * e2
            T = np.eye(4)
            T[:3, 0], T[:3, 1], T[:3, 2] = np.cross(y, z), y, z
            T[:3, 3] = (p[i] + p[j]) / 2
            report = check_grasp(scene, T, float(w[j]), table_height=0.0, occluded=occluded)
            if not any(report.values()):
                return T, float(w[j])
    return None


def top_grasp_trial(
    model: mujoco.MjModel,
    ids: dict[str, Any],
    cell: Cell,
    name: str,
    grasps: st.GraspSet,
    label: str,
) -> tuple[bool, bool] | None:
    """The physics trial of the top grasp of ``grasps`` (None without one),
    its score and width or why there is none printed under ``label`` when verbose."""
    if VERBOSE:
        outcome = (
            f"top score {grasps.scores[0]:.4f}, width {1000 * grasps.widths[0]:.1f} mm"
            if len(grasps)
            else f"no grasp: {grasps.reason}"
        )
        print(f"  {label}: {outcome}")
    if not len(grasps):
        return None
    return trial(model, ids, cell, name, grasps.poses[0], float(grasps.widths[0]))


def pose_report(model: st.PointCloud, found: st.PoseResult, T_true: np.ndarray) -> str:
    """The estimated pose against the truth, for the verbose trace: where a
    grasp fails on a wrong pose, perception cost the trial. ADD-S forgives a
    turn about a symmetry axis, and a mug's turn about its own; the rotation
    error does not."""
    T = found.best.T_scene_model
    error = add_s(model.points[::10], T, T_true)
    state = "found" if found.found else "NOT FOUND"
    return (
        f"pose {state} (score {found.best.score:.3f}), ADD-S {1e3 * error:.1f} mm, "
        f"rotation error {rotation_error_deg(T, T_true):.1f} deg"
    )


def true_surfaces(
    objects: ObjectSet, heap: Heap, target: str
) -> tuple[st.PointCloud, st.PointCloud]:
    """The target's model surface at its true pose and the true surfaces of the
    whole heap, above the table, sampled as the heap targets are planned on."""
    clouds = {
        name: reference_cloud(objects[name], 6000, seed=0).transformed(T)
        for name, T in heap.poses().items()
    }
    above = {name: c.points[:, 2] > 0.003 for name, c in clouds.items()}
    target_cloud = st.PointCloud(
        clouds[target].points[above[target]], clouds[target].normals[above[target]]
    )
    scene = st.PointCloud(
        np.concatenate([c.points[above[n]] for n, c in clouds.items()]),
        np.concatenate([c.normals[above[n]] for n, c in clouds.items()]),
    )
    return target_cloud, scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="three objects, one small heap")
    parser.add_argument("--heaps", type=int, default=3, help="heaps of six (default 3)")
    parser.add_argument(
        "--seed-offset", type=int, default=0, help="seed of the first heap (default 0)"
    )
    parser.add_argument("--verbose", action="store_true", help="print each trial")
    args = parser.parse_args()
    global VERBOSE
    VERBOSE = args.verbose
    objects = default_objects()
    names = list(objects)[:3] if args.quick else list(objects)
    rng = np.random.default_rng(0)
    tallies = {
        k: {"trials": 0, "success": 0, "collision": 0, "no grasp": 0}
        for k in (
            "isolated spectgrasp",
            "isolated antipodal",
            "dropped spectgrasp",
            "heap spectgrasp",
            "heap antipodal",
            "heap true scene",
        )
    }
    # Heap targets the pose estimator reported not found (the operator would be
    # warned before any grasp), and how many of those the grasp still lifted.
    unfound = {"targets": 0, "lifted": 0}
    start = time.perf_counter()

    def record(kind: str, outcome: tuple[bool, bool] | None) -> None:
        t = tallies[kind]
        t["trials"] += 1
        t["no grasp"] += int(outcome is None)
        if outcome is not None:
            t["success"] += int(outcome[0])
            t["collision"] += int(outcome[1])

    for k, name in enumerate(names):
        for kind, heap in (
            ("isolated", Heap.standing(objects, name, seed=k)),
            ("dropped", Heap.generate(objects, names=[name], seed=k)),
        ):
            Tw = heap.poses()[name]
            surface = reference_cloud(objects[name], 6000, seed=0).transformed(Tw)
            keep = surface.points[:, 2] > 0.003
            obj = st.PointCloud(surface.points[keep], surface.normals[keep])
            model, ids = build_world(heap.cell)
            grasps = st.plan_grasps(obj, table_height=0.0, max_grasps=1)
            record(
                f"{kind} spectgrasp",
                trial(model, ids, heap.cell, name, grasps.poses[0], float(grasps.widths[0]))
                if len(grasps)
                else None,
            )
            if kind == "isolated":
                base = antipodal_baseline(obj, obj, rng)
                record(
                    f"{kind} antipodal", trial(model, ids, heap.cell, name, *base) if base else None
                )

    for seed in range(args.seed_offset, args.seed_offset + (1 if args.quick else args.heaps)):
        heap = Heap.generate(objects, count=6, seed=100 + seed)
        scan = scan_heap(heap.cell, seed=seed)
        model, ids = build_world(heap.cell)
        views = viewpoints_of(scan.T_world_cameras)
        # The two highest objects of the heap are the targets.
        order = sorted(heap.poses(), key=lambda n: -heap.poses()[n][2, 3])[: 1 if args.quick else 2]
        for name in order:
            ref = reference_cloud(objects[name], 20000, seed=0)
            found = PoseEstimator(ref).estimate(
                scan.cloud, top_k=3, viewpoints=views, crop_band=scan.crop_band
            )
            if VERBOSE:
                print(f"  heap {seed} target {name}, {pose_report(ref, found, heap.poses()[name])}")
            # The scan sees each object from one side only, where no two surfaces
            # face each other: plan on the model surface at the estimated pose
            # (above the table) and check collisions against the whole scan
            # and the space it did not see through.
            target = posed_target(
                scan.cloud,
                reference_cloud(objects[name], 6000, seed=0),
                found.best.T_scene_model,
                viewpoints=views,
                table_height=0.0,
                backdrop=scan.backdrop,
            )
            obj, hidden = target.surface, target.occluded
            grasps = target.plan(scan.cloud, max_grasps=1)
            outcome = top_grasp_trial(
                model, ids, heap.cell, name, grasps, f"heap {seed} target {name}"
            )
            record("heap spectgrasp", outcome)
            if not found.found:
                unfound["targets"] += 1
                unfound["lifted"] += int(outcome is not None and outcome[0])
            base = antipodal_baseline(obj, scan.cloud, rng, occluded=hidden)
            record("heap antipodal", trial(model, ids, heap.cell, name, *base) if base else None)
            true_obj, true_scene = true_surfaces(objects, heap, name)
            truth = st.plan_grasps(
                true_obj, scene=true_scene, table_height=0.0, max_grasps=1, object_tolerance=0.006
            )
            label = f"heap {seed} target {name}, true scene"
            record("heap true scene", top_grasp_trial(model, ids, heap.cell, name, truth, label))

    print(
        f"{'setting':22s} {'trials':>6s} {'top-1 success':>14s} {'collision at approach':>22s}"
        f" {'no grasp':>9s}"
    )
    for kind, t in tallies.items():
        n = max(1, t["trials"])
        print(
            f"{kind:22s} {t['trials']:6d} {t['success'] / n:13.0%} {t['collision'] / n:21.0%}"
            f" {t['no grasp']:9d}"
        )
    print(
        f"heap targets the pose estimator reported not found: {unfound['targets']} "
        f"(lifted anyway: {unfound['lifted']})"
    )
    iso, heap_t = tallies["isolated spectgrasp"], tallies["heap spectgrasp"]
    ok = (
        iso["success"] >= 0.9 * iso["trials"]
        and heap_t["success"] >= 0.85 * heap_t["trials"]
        and iso["collision"] + heap_t["collision"] < 0.05 * (iso["trials"] + heap_t["trials"])
    )
    print(f"({time.perf_counter() - start:.0f} s)")
    print(
        "target: top-1 success >= 90% isolated, >= 85% in heaps, collision at approach < 5%: "
        + ("PASS" if ok else "MISS")
    )


if __name__ == "__main__":
    main()
