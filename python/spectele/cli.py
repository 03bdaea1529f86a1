"""The ``spectele`` command line."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import demo
from .errors import SpecteleError


def _scene(args: argparse.Namespace) -> int:
    # Imported here: the cell pulls in MuJoCo, which the demo does not need.
    from .acquisition import ScanSettings, scan_heap, write_scene
    from .cell import Heap
    from .objects import default_objects, load_object_folder

    objects = load_object_folder(args.object_folder) if args.object_folder else default_objects()
    start = time.perf_counter()
    heap = Heap.generate(objects, count=args.objects, seed=args.seed)
    settle_seconds = time.perf_counter() - start
    scan = scan_heap(heap.cell, ScanSettings(views=args.views), seed=args.seed)
    paths = write_scene(Path(args.out), objects, heap, scan)
    state = "settled" if heap.settled else "NOT settled within the time cap"
    print(f"heap of {len(heap.names)} objects ({state}) in {settle_seconds:.2f} s:")
    for name, T in sorted(heap.poses().items(), key=lambda item: objects[item[0]].id):
        x, y, z = T[:3, 3]
        print(f"  {objects[name].id:3d} {name:22s} at ({x:+.3f}, {y:+.3f}, {z:+.3f}) m")
    if heap.fell_off:
        print(f"fell off the table: {', '.join(heap.fell_off)}")
    stages = ", ".join(f"{stage} {s:.2f} s" for stage, s in scan.seconds.items())
    print(f"scan: {len(scan.cloud)} points from {len(scan.T_world_cameras)} views ({stages})")
    for kind, path in paths.items():
        print(f"wrote {kind}: {path}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    result = demo.run(
        seed=args.seed,
        points=args.points,
        noise=args.noise,
        bandwidth=args.bandwidth,
        voxel_size=args.voxel_size,
    )
    print(demo.report(result))
    return 0


def _pose(args: argparse.Namespace) -> int:
    import json

    from .pictures import save_pose_overlay
    from .point_cloud import PointCloud
    from .pose import PoseEstimator

    scene = PointCloud.read(args.scene)
    model, label = _model_cloud(args.model, args.object_folder, 20000)
    truth = _truth(args.truth)
    result = PoseEstimator(model).estimate(
        scene, top_k=5, viewpoints=truth.get("viewpoints"), crop_band=truth.get("crop_band")
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    record = {
        "model": label,
        "found": result.found,
        "warning": result.warning,
        "threshold": result.threshold,
        "candidates": [
            {"T_scene_model": c.T_scene_model.tolist(), "score": c.score, "delta_max": c.delta_max}
            for c in result.candidates
        ],
        "seconds": result.seconds,
    }
    (out / "pose.json").write_text(json.dumps(record, indent=2))
    save_pose_overlay(out / "pose.png", scene, model, result.best.T_scene_model, label)
    state = "found" if result.found else "NOT FOUND"
    print(f"{label}: {state}, score {result.best.score:.2f} (threshold {result.threshold:.2f})")
    if result.warning:
        print(f"warning: {result.warning}")
    print(f"T_scene_model:\n{result.best.T_scene_model.round(4)}")
    print(f"wrote {out / 'pose.json'} and {out / 'pose.png'}")
    return 0


def _model_cloud(model: str, object_folder: str | None, n_points: int) -> tuple[Any, str]:
    """The model named on the command line (an object of the set, or a mesh
    file) as a surface cloud of ``n_points``, with its label."""
    from .objects import default_objects, load_object_folder, reference_cloud
    from .point_cloud import PointCloud

    if Path(model).exists():
        return PointCloud.from_mesh(model, n_points=n_points, seed=0), Path(model).name
    objects = load_object_folder(object_folder) if object_folder else default_objects()
    return reference_cloud(objects[model], n_points, seed=0), model


def _json_file(path: str, what: str, keys: Sequence[str]) -> dict[str, Any]:
    """A JSON file written by spectele, with the ``keys`` it must hold."""
    import json

    from .errors import FileFormatError, MissingFileError

    if not Path(path).is_file():
        raise MissingFileError(f"no {what} at {path}")
    try:
        record = json.loads(Path(path).read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise FileFormatError(f"{path} is not a {what} (JSON): {error}") from None
    missing = [k for k in keys if not isinstance(record, dict) or k not in record]
    if missing:
        raise FileFormatError(f"{path} is not a {what}: it has no {', '.join(missing)}")
    return dict(record)


def _truth(path: str | None) -> dict[str, Any]:
    """The camera poses, crop band and backdrop points of a scene's
    ground_truth.json (empty without; no backdrop where it names none)."""
    if path is None:
        return {}
    import numpy as np

    from .errors import FileFormatError

    truth = _json_file(path, "scene's ground_truth.json", ["T_world_cameras"])
    backdrop = None
    if truth.get("backdrop"):
        backdrop_path = Path(path).parent / str(truth["backdrop"])
        try:
            backdrop = np.load(backdrop_path, allow_pickle=False)
        except (OSError, ValueError) as error:
            raise FileFormatError(
                f"{backdrop_path}: the backdrop points {path} names cannot be read ({error})"
            ) from error
    return {
        "viewpoints": truth["T_world_cameras"],
        "crop_band": truth.get("crop_band"),
        "backdrop": backdrop,
    }


def _grasps(args: argparse.Namespace) -> int:
    import numpy as np

    from .errors import FileFormatError, OutOfRangeError
    from .grasp import ParallelJawGripper, plan_grasps, posed_target
    from .grasp.picture import save_grasp_picture
    from .point_cloud import PointCloud

    if (args.cloud is None) == (args.pose is None):
        raise OutOfRangeError(
            "give the object either as --cloud (its region cloud) or as --pose "
            "(a pose.json of `spectele pose`, with --model and --scene)"
        )
    scene = PointCloud.read(args.scene) if args.scene else None
    truth = _truth(args.truth)
    table_height = args.table_height
    if table_height is None and truth.get("crop_band"):
        table_height = float(truth["crop_band"][0])
    gripper = ParallelJawGripper.pg70()
    if args.pose is not None:
        if args.model is None or scene is None:
            raise OutOfRangeError("--pose needs --model (the object posed) and --scene")
        pose = _json_file(args.pose, "pose.json of `spectele pose`", ["candidates"])
        if not pose["candidates"]:
            raise FileFormatError(f"{args.pose} holds no pose candidate")
        if not pose.get("found", True):
            print(
                f"warning: the pose was reported not found ({pose.get('warning')}); "
                "planning on it anyway"
            )
        model, label = _model_cloud(args.model, args.object_folder, 6000)
        T = np.asarray(pose["candidates"][0]["T_scene_model"], dtype=np.float64)
        start = time.perf_counter()
        target = posed_target(
            scene,
            model,
            T,
            viewpoints=truth.get("viewpoints"),
            table_height=table_height,
            backdrop=truth.get("backdrop"),
        )
        if target.occluded is not None:
            seconds = time.perf_counter() - start
            print(f"unobserved space: {len(target.occluded)} samples in {seconds:.3f} s")
        obj = target.surface
        start = time.perf_counter()
        grasps = target.plan(scene, gripper, friction=args.friction)
    else:
        obj, label = PointCloud.read(args.cloud), Path(args.cloud).name
        start = time.perf_counter()
        grasps = plan_grasps(
            obj, scene=scene, gripper=gripper, table_height=table_height, friction=args.friction
        )
    seconds = time.perf_counter() - start
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    grasps.save(out / "grasps.npz")
    save_grasp_picture(out / "grasps.png", obj, grasps, gripper, label)
    print(f"{len(grasps)} grasps in {seconds:.3f} s")
    if not len(grasps):
        print(f"no grasp: {grasps.reason}")
    for rank in range(min(5, len(grasps))):
        x, y, z = grasps.poses[rank][:3, 3]
        print(
            f"  {rank + 1:2d} score {grasps.scores[rank]:.3f} width {grasps.widths[rank]:.4f} m "
            f"at ({x:+.3f}, {y:+.3f}, {z:+.3f})"
        )
    print(f"wrote {out / 'grasps.npz'} and {out / 'grasps.png'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spectele", description="Haptic-guided assisted telemanipulation."
    )
    commands = parser.add_subparsers(dest="command", required=True)
    d = commands.add_parser(
        "demo",
        help="recover a known pose of a procedurally made object by spectral correlation",
    )
    d.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    d.add_argument("--points", type=int, default=20000, help="points per cloud (default 20000)")
    d.add_argument("--noise", type=float, default=0.0005, help="scene noise, metres (0.0005)")
    d.add_argument("--bandwidth", type=int, default=64, help="SO(3) bandwidth, power of two (64)")
    d.add_argument("--voxel-size", type=float, default=0.003, help="voxel edge, metres (0.003)")
    d.set_defaults(handler=_demo)

    sc = commands.add_parser(
        "scene", help="build a random heap in the simulated cell and scan it from four views"
    )
    sc.add_argument("--seed", type=int, default=0, help="random seed of the heap (default 0)")
    sc.add_argument("--objects", type=int, default=8, help="objects in the heap (default 8)")
    sc.add_argument("--views", type=int, default=4, help="camera viewpoints (default 4)")
    sc.add_argument("--out", default="out/scene", help="output folder (default out/scene)")
    sc.add_argument(
        "--object-folder",
        default=None,
        help="a folder of object meshes (one subfolder each) instead of the built-in set",
    )
    sc.set_defaults(handler=_scene)

    po = commands.add_parser("pose", help="find an object's pose in a scene cloud")
    po.add_argument("--scene", required=True, help="scene cloud with normals (PLY or PCD)")
    po.add_argument("--model", required=True, help="object name of the set, or a mesh file")
    po.add_argument("--object-folder", default=None, help="object set folder (default: built-in)")
    po.add_argument(
        "--truth",
        default=None,
        help="ground_truth.json of the scene, for its camera poses and crop height",
    )
    po.add_argument("--out", default="out/pose", help="output folder (default out/pose)")
    po.set_defaults(handler=_pose)

    gr = commands.add_parser("grasps", help="plan ranked collision-free grasps on an object")
    gr.add_argument("--cloud", default=None, help="object region cloud with normals (PLY/PCD)")
    gr.add_argument(
        "--pose",
        default=None,
        help="instead of --cloud: a pose.json of `spectele pose`; the grasps are planned "
        "on the model's surface at that pose",
    )
    gr.add_argument("--model", default=None, help="with --pose: object name, or a mesh file")
    gr.add_argument("--object-folder", default=None, help="object set folder (default: built-in)")
    gr.add_argument("--scene", default=None, help="whole scene cloud for collisions (PLY/PCD)")
    gr.add_argument(
        "--truth",
        default=None,
        help="ground_truth.json of the scene: its table height and, with --pose, its "
        "camera poses (the hand keeps out of the space they did not see through)",
    )
    gr.add_argument(
        "--table-height",
        type=float,
        default=None,
        help="table plane z (m); default: from --truth, else no table",
    )
    gr.add_argument("--friction", type=float, default=0.5, help="friction coefficient (0.5)")
    gr.add_argument("--out", default="out/grasps", help="output folder (default out/grasps)")
    gr.set_defaults(handler=_grasps)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code: int = args.handler(args)
    except SpecteleError as error:
        print(f"spectele: error: {error}", file=sys.stderr)
        return 2
    return code


if __name__ == "__main__":
    sys.exit(main())
