"""Accuracy, presence detection and speed of ``spectele.PoseEstimator`` on simulated heaps.

For each seeded heap (seeds ``offset .. offset+N-1``) of K objects from a set (the
eleven default objects and/or the YCB meshes of ``shared/data/ycb``), the heap is
scanned with V views and the estimator is run for every object in the heap and for
one object of the set that is not in it (picked per seed). One estimator per object
model (``reference_cloud(obj, 20000)``) is built once per set and reused; only
``estimate`` is timed.

Metrics: ADD-S (mean distance from each model point under the estimated pose to the
nearest model point under the true pose), success when found and ADD-S < 0.1 x the
object's diameter; geodesic rotation error (large for symmetric objects even when
ADD-S succeeds) and translation error of the successes; "not found" on a present
object is a false not-found, on the absent object a correct detection. Targets:
success >= 95% with 4 views (>= 90% with 1), absent detection >= 95%, false
not-found <= 3%, median time per object <= 0.5 s. Success is also shown for the
present objects with at least ``BURIED_SHARE`` (10%) of their surface scanned (the rest lie buried
under their neighbours; they still count in the targets). With ``--baseline`` Open3D FPFH +
RANSAC + ICP (``benches/open3d_baseline.py``; ``pip install open3d``) runs on the
same present objects, and the verdict is whether spectele has better success at a
third of the baseline's time or less.

Run::

    python benches/pose_accuracy.py [--heaps 20] [--objects 6] [--set default|ycb|both]
        [--views 4] [--baseline | --no-baseline] [--quick] [--seed-offset 0]
        [--json trials.json] [--fake-estimator] [--trace]

``--quick`` is a smoke test (3 heaps, no baseline); ``--fake-estimator`` swaps in a
stand-in that returns the true pose with noise, to check the harness itself.
``--trace`` sorts each set's failed present objects by where the right pose was
lost: never placed by the translation search, placed but ranked out of the poses
refined, or refined and lost after (``PoseResult.raw``).
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import statistics
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import open3d_baseline as o3b  # benches/ is on sys.path when run as a script
import spectele as st
from numpy.typing import NDArray
from spectele.acquisition import ScanSettings, scan_heap
from spectele.cell import Heap
from spectele.cloud_ops import nearest_distances
from spectele.objects import (
    ObjectModel,
    ObjectSet,
    default_objects,
    diameter,
    load_object_folder,
    reference_cloud,
)

FloatArray = NDArray[np.float64]

YCB_FOLDER = Path(__file__).resolve().parents[2] / "shared" / "data" / "ycb"
MODEL_POINTS = 20_000
BANDWIDTH = 32
VOXEL_SIZE = 0.004
TOP_K = 5
#: Success when ADD-S is below this fraction of the object's diameter.
ADD_S_FRACTION = 0.1
#: Scene points within this distance of the true-posed model count as seeing it (m).
VISIBLE_DISTANCE = 0.003
#: A present object with less than this share of its model points seen (a scene
#: point within VISIBLE_DISTANCE) is all but buried: counted in every target,
#: and also reported apart, since no estimator can place what was not scanned.
BURIED_SHARE = 0.1
QUICK_HEAPS = 3
#: --trace judges each raw pose by ADD-S on every this-many-th model point
#: (hundreds of raw poses per trial).
RAW_TRACE_STRIDE = 10

TARGET_SUCCESS_MULTI = 0.95  # 4 views
TARGET_SUCCESS_SINGLE = 0.90  # 1 view
TARGET_ABSENT = 0.95
TARGET_FALSE_NOT_FOUND = 0.03
TARGET_MEDIAN_SECONDS = 0.5
BASELINE_TIME_RATIO = 3.0


# --------------------------------------------------------------------------- estimator API


class Candidate(Protocol):
    @property
    def T_scene_model(self) -> Any: ...
    @property
    def score(self) -> float: ...


class Result(Protocol):
    @property
    def found(self) -> bool: ...
    @property
    def best(self) -> Candidate | None: ...
    @property
    def candidates(self) -> Sequence[Candidate]: ...
    @property
    def warning(self) -> str | None: ...


class Estimator(Protocol):
    def estimate(self, scene: st.PointCloud, top_k: int = ..., viewpoints: Any = ...) -> Result: ...


@dataclass(frozen=True)
class FakeCandidate:
    T_scene_model: FloatArray
    score: float


@dataclass(frozen=True)
class FakeResult:
    found: bool
    best: FakeCandidate | None
    candidates: list[FakeCandidate]
    warning: str | None


class FakeEstimator:
    """A stand-in for ``st.PoseEstimator`` to test the harness: it is told the true pose
    (``truth``, None when the object is absent) and returns it with ~1 deg / 2 mm noise,
    except for a few deliberate misses (wrong pose, false not-found, false found)."""

    def __init__(self, model: st.PointCloud, seed: int = 0) -> None:
        self.model = model
        self.truth: FloatArray | None = None
        self._rng = np.random.default_rng(seed)

    def estimate(
        self, scene: st.PointCloud, top_k: int = TOP_K, viewpoints: Any = None
    ) -> FakeResult:
        rng = self._rng
        nearest_distances(self.model.points[::10], scene.points)  # a little real work
        u = float(rng.random())
        if self.truth is None:
            if u < 0.97:
                return FakeResult(False, None, [], "fake: no pose scores above the threshold")
            wrong = _random_pose(rng, scene.points.mean(axis=0))
            return FakeResult(True, FakeCandidate(wrong, 0.4), [FakeCandidate(wrong, 0.4)], None)
        if u < 0.02:
            return FakeResult(False, None, [], "fake: missed a present object")
        if u < 0.05:
            T = _random_pose(rng, self.truth[:3, 3])
        else:
            T = self.truth @ _small_motion(rng, math.radians(1.0), 0.002)
        cands = [FakeCandidate(T, 0.8)] + [
            FakeCandidate(_random_pose(rng, self.truth[:3, 3]), 0.3) for _ in range(top_k - 1)
        ]
        return FakeResult(True, cands[0], cands, None)


def _rotation(axis_angle: FloatArray) -> FloatArray:
    angle = float(np.linalg.norm(axis_angle))
    if angle == 0.0:
        return np.eye(3)
    k = axis_angle / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    R: FloatArray = np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)
    return R


def _small_motion(rng: np.random.Generator, angle_sd: float, shift_sd: float) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = _rotation(rng.normal(scale=angle_sd, size=3))
    T[:3, 3] = rng.normal(scale=shift_sd, size=3)
    return T


def _random_pose(rng: np.random.Generator, near: FloatArray) -> FloatArray:
    T = np.eye(4)
    axis = rng.normal(size=3)
    T[:3, :3] = _rotation(axis / np.linalg.norm(axis) * rng.uniform(0.5, math.pi))
    T[:3, 3] = near + rng.normal(scale=0.05, size=3)
    return T


def make_estimator(model: st.PointCloud, fake: bool, seed: int) -> Estimator:
    if fake:
        return FakeEstimator(model, seed)
    cls = getattr(st, "PoseEstimator", None)
    if cls is None:
        raise SystemExit(
            "spectele.PoseEstimator does not exist yet; run with --fake-estimator to "
            "check the harness"
        )
    estimator: Estimator = cls(model, bandwidth=BANDWIDTH, voxel_size=VOXEL_SIZE)
    return estimator


def accepts_viewpoints(estimator: Estimator) -> bool:
    """Whether ``estimator.estimate`` takes a ``viewpoints`` keyword."""
    try:
        params = inspect.signature(estimator.estimate).parameters
    except (TypeError, ValueError):
        return False
    return "viewpoints" in params or any(
        p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()
    )


# --------------------------------------------------------------------------- scenes, metrics


def object_sets(which: str, ycb_folder: Path = YCB_FOLDER) -> dict[str, ObjectSet]:
    """The object sets named by ``--set``; the YCB set is left out (with a note) when
    its folder is missing."""
    sets: dict[str, ObjectSet] = {}
    if which in ("default", "both"):
        sets["default"] = default_objects()
    if which in ("ycb", "both"):
        if ycb_folder.is_dir():
            sets["ycb"] = load_object_folder(ycb_folder)
        else:
            print(f"note: YCB folder {ycb_folder} not found; skipping the ycb set")
    return sets


def model_cloud(obj: ObjectModel) -> st.PointCloud:
    return reference_cloud(obj, MODEL_POINTS, seed=0)


def transform(T: FloatArray, points: FloatArray) -> FloatArray:
    out: FloatArray = points @ T[:3, :3].T + T[:3, 3]
    return out


def add_s(model_points: FloatArray, T_est: FloatArray, T_true: FloatArray) -> float:
    """ADD-S (m): mean over the model points under ``T_est`` of the distance to the
    nearest model point under ``T_true``."""
    est = transform(np.asarray(T_est, dtype=np.float64), model_points)
    return float(nearest_distances(est, transform(T_true, model_points)).mean())


def rotation_error_deg(T_est: FloatArray, T_true: FloatArray) -> float:
    R = np.asarray(T_est, dtype=np.float64)[:3, :3].T @ T_true[:3, :3]
    return math.degrees(math.acos(float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def translation_error_mm(T_est: FloatArray, T_true: FloatArray) -> float:
    return 1e3 * float(np.linalg.norm(np.asarray(T_est, dtype=np.float64)[:3, 3] - T_true[:3, 3]))


@dataclass
class HeapScene:
    seed: int
    cloud: st.PointCloud
    viewpoints: list[FloatArray]
    truth: dict[str, FloatArray]
    absent: str | None
    settled: bool
    crop_band: tuple[float, float]


def heap_scene(objects: ObjectSet, count: int, seed: int, views: int) -> HeapScene:
    """Drop, settle and scan heap ``seed``; pick its absent object (from the objects not
    dropped, else those that fell off)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # unsettled heaps: recorded below
        heap = Heap.generate(objects, count=count, seed=seed)
    scan = scan_heap(heap.cell, ScanSettings(views=views), seed=seed)
    present = set(heap.names)
    pool = sorted(n for n in objects if n not in present and n not in heap.fell_off)
    pool = pool or sorted(n for n in objects if n not in present)
    rng = np.random.default_rng([seed, 1])
    absent = pool[int(rng.integers(len(pool)))] if pool else None
    return HeapScene(
        seed,
        scan.cloud,
        [np.asarray(T, dtype=np.float64).copy() for T in scan.T_world_cameras],
        {n: np.asarray(T, dtype=np.float64) for n, T in heap.poses().items()},
        absent,
        heap.settled,
        scan.crop_band,
    )


@dataclass
class Trial:
    set: str
    seed: int
    object: str
    present: bool
    views: int
    found: bool = False
    score: float | None = None
    # Share of the whole model the best pose explains, seen or not (the
    # evidence behind its score; None where the estimator gives none).
    explained_share: float | None = None
    candidates: int = 0
    seconds: float = 0.0
    # The estimator's own split of its time (PoseResult.seconds), by stage.
    stage_seconds: dict[str, float] = field(default_factory=dict)
    warning: str | None = None
    error: str | None = None
    diameter_mm: float = 0.0
    visible_points: int | None = None
    visible_share: float | None = None
    add_s_mm: float | None = None
    success: bool = False
    rot_err_deg: float | None = None
    trans_err_mm: float | None = None
    baseline_add_s_mm: float | None = None
    baseline_success: bool | None = None
    baseline_rot_err_deg: float | None = None
    baseline_trans_err_mm: float | None = None
    baseline_seconds: float | None = None
    # With --trace: the raw poses placed, the rank (in the estimator's ranking
    # for refinement) of the first within the success limit (-1: none), and
    # whether a right one was among those refined.
    raw_poses: int | None = None
    first_right_raw_rank: int | None = None
    right_raw_refined: bool | None = None


@dataclass
class SetModels:
    clouds: dict[str, st.PointCloud]
    estimators: dict[str, Estimator]
    diameters: dict[str, float]
    viewpoints_ok: dict[str, bool]
    build_seconds: float = 0.0
    notes: list[str] = field(default_factory=list)


def build_models(objects: ObjectSet, fake: bool) -> SetModels:
    clouds = {n: model_cloud(o) for n, o in objects.items()}
    start = time.perf_counter()
    estimators = {n: make_estimator(c, fake, seed=i) for i, (n, c) in enumerate(clouds.items())}
    built = time.perf_counter() - start
    return SetModels(
        clouds,
        estimators,
        {n: diameter(o) for n, o in objects.items()},
        {n: accepts_viewpoints(e) for n, e in estimators.items()},
        built,
    )


def run_trial(
    set_name: str,
    scene: HeapScene,
    name: str,
    models: SetModels,
    views: int,
    baseline: bool,
    trace: bool = False,
) -> Trial:
    T_true = scene.truth.get(name)
    model = models.clouds[name]
    trial = Trial(set_name, scene.seed, name, T_true is not None, views)
    trial.diameter_mm = 1e3 * models.diameters[name]
    estimator = models.estimators[name]
    if isinstance(estimator, FakeEstimator):
        estimator.truth = T_true
    kwargs: dict[str, Any] = {}
    if models.viewpoints_ok[name]:
        kwargs["viewpoints"] = scene.viewpoints
    if not isinstance(estimator, FakeEstimator):
        kwargs["crop_band"] = scene.crop_band
        if trace:
            kwargs["keep_raw"] = True
    if T_true is not None:
        # How much of the object the scan saw: known before the estimator runs.
        posed = transform(T_true, model.points)
        seen = nearest_distances(scene.cloud.points, posed)
        trial.visible_points = int(np.count_nonzero(seen < VISIBLE_DISTANCE))
        trial.visible_share = float(
            np.mean(nearest_distances(posed, scene.cloud.points) < VISIBLE_DISTANCE)
        )
    start = time.perf_counter()
    try:
        result = estimator.estimate(scene.cloud, top_k=TOP_K, **kwargs)
    except Exception as e:  # recorded and shown; a crash counts as not found
        trial.seconds = time.perf_counter() - start
        trial.error = f"{type(e).__name__}: {e}"
        return trial
    trial.seconds = time.perf_counter() - start
    trial.found = bool(result.found)
    trial.warning = result.warning
    trial.candidates = len(result.candidates)
    trial.stage_seconds = dict(getattr(result, "seconds", {}) or {})
    best = result.best if result.candidates else None
    if best is not None:
        trial.score = float(best.score)
        share = getattr(best, "explained_share", None)
        trial.explained_share = None if share is None else float(share)
    if T_true is None:
        return trial
    limit = ADD_S_FRACTION * models.diameters[name]
    raw = getattr(result, "raw", None)
    if raw is not None:
        trace_raw(trial, raw, model.points, T_true, limit)
    if best is not None:
        T_est = np.asarray(best.T_scene_model, dtype=np.float64)
        error = add_s(model.points, T_est, T_true)
        trial.add_s_mm = 1e3 * error
        trial.success = trial.found and error < limit
        if trial.success:
            trial.rot_err_deg = rotation_error_deg(T_est, T_true)
            trial.trans_err_mm = translation_error_mm(T_est, T_true)
    if baseline:
        T_b, seconds = o3b.open3d_pose(
            model.points,
            model.normals,
            scene.cloud.points,
            scene.cloud.normals,
            o3b.DEFAULT_VOXEL,
            o3b.DEFAULT_SETTINGS,
            seed=scene.seed,
        )
        error = add_s(model.points, T_b, T_true)
        trial.baseline_seconds = seconds
        trial.baseline_add_s_mm = 1e3 * error
        trial.baseline_success = error < limit
        if trial.baseline_success:
            trial.baseline_rot_err_deg = rotation_error_deg(T_b, T_true)
            trial.baseline_trans_err_mm = translation_error_mm(T_b, T_true)
    return trial


# --------------------------------------------------------------------------- report


def _median(values: Sequence[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return statistics.median(kept) if kept else None


def _fmt(value: float | None, spec: str = "7.1f") -> str:
    width = int(spec.split(".")[0])
    return f"{value:{spec}}" if value is not None else f"{'-':>{width}s}"


def _rate(part: int, whole: int) -> float | None:
    return part / whole if whole else None


def _pct(value: float | None) -> str:
    return f"{value:7.1%}" if value is not None else f"{'-':>7s}"


def trace_raw(
    trial: Trial, raw: Any, model_points: FloatArray, T_true: FloatArray, limit: float
) -> None:
    """Where the right pose stood among the raw poses (``PoseResult.raw``):
    ADD-S of each on every RAW_TRACE_STRIDE-th model point, all poses in one
    nearest-point query against the true-posed points."""
    points = model_points[::RAW_TRACE_STRIDE]
    poses = np.asarray(raw.poses, dtype=np.float64)
    posed = np.einsum("nij,mj->nmi", poses[:, :3, :3], points) + poses[:, None, :3, 3]
    distances = nearest_distances(posed.reshape(-1, 3), transform(T_true, points))
    right = distances.reshape(len(poses), len(points)).mean(axis=1) < limit
    trial.raw_poses = len(right)
    ranked = np.flatnonzero(right[raw.ranking])
    trial.first_right_raw_rank = int(ranked[0]) if len(ranked) else -1
    trial.right_raw_refined = bool(right[raw.refined].any())


def print_failure_trace(trials: Sequence[Trial]) -> None:
    """The failed present trials by where the right pose was lost (with --trace)."""
    failed = [t for t in trials if t.present and not t.success and t.raw_poses is not None]
    if not failed:
        return
    none = [t for t in failed if t.first_right_raw_rank == -1]
    ranked_out = [t for t in failed if t.first_right_raw_rank != -1 and not t.right_raw_refined]
    lost = [t for t in failed if t.right_raw_refined]
    print(f"  failures traced ({len(failed)}), by where the right pose was lost:")
    print(f"    {'no right raw pose placed':40s} {len(none):3d}")
    out = ", ".join(f"{t.object} {t.seed} ({t.first_right_raw_rank})" for t in ranked_out)
    print(f"    {'right raw pose ranked out of refinement':40s} {len(ranked_out):3d}  {out}")
    kept = ", ".join(f"{t.object} {t.seed}" for t in lost)
    print(f"    {'right raw pose refined, lost after':40s} {len(lost):3d}  {kept}")


def summarize(trials: Sequence[Trial]) -> dict[str, Any]:
    present = [t for t in trials if t.present]
    absent = [t for t in trials if not t.present]
    scanned = [t for t in present if (t.visible_share or 0.0) >= BURIED_SHARE]
    times = [t.seconds for t in trials]
    summary: dict[str, Any] = {
        "present_trials": len(present),
        "absent_trials": len(absent),
        "success": _rate(sum(t.success for t in present), len(present)),
        "buried_trials": len(present) - len(scanned),
        "success_scanned": _rate(sum(t.success for t in scanned), len(scanned)),
        "absent_detection": _rate(sum(not t.found for t in absent), len(absent)),
        "false_not_found": _rate(sum(not t.found for t in present), len(present)),
        "errors": sum(t.error is not None for t in trials),
        "median_seconds": statistics.median(times) if times else None,
        "p90_seconds": float(np.percentile(times, 90)) if times else None,
        "median_stage_seconds": {
            stage: statistics.median(t.stage_seconds[stage] for t in with_stage)
            for stage in dict.fromkeys(k for t in trials for k in t.stage_seconds)
            if (with_stage := [t for t in trials if stage in t.stage_seconds])
        },
        "median_add_s_mm": _median([t.add_s_mm for t in present]),
        "median_rot_err_deg": _median([t.rot_err_deg for t in present]),
        "median_trans_err_mm": _median([t.trans_err_mm for t in present]),
    }
    ran = [t for t in present if t.baseline_success is not None]
    if ran:
        summary["baseline_trials"] = len(ran)
        summary["baseline_success"] = sum(bool(t.baseline_success) for t in ran) / len(ran)
        summary["baseline_median_seconds"] = _median([t.baseline_seconds for t in ran])
        summary["spectele_success_same_trials"] = sum(t.success for t in ran) / len(ran)
        summary["spectele_median_seconds_same_trials"] = _median([t.seconds for t in ran])
    return summary


def print_object_table(trials: Sequence[Trial], order: Sequence[str], baseline: bool) -> None:
    header = (
        f"{'object':22s} {'trials':>6s} {'success':>7s} {'ADD-S mm':>8s} {'rot deg':>7s} "
        f"{'trans mm':>8s} {'not-fnd':>7s} {'absent':>6s} {'abs ok':>7s} {'med s':>6s}"
    )
    if baseline:
        header += f" {'o3d ok':>7s} {'o3d s':>6s}"
    print(header)
    print("-" * len(header))
    seen = {t.object for t in trials}
    for name in (n for n in order if n in seen):
        mine = [t for t in trials if t.object == name]
        pres = [t for t in mine if t.present]
        absn = [t for t in mine if not t.present]
        line = (
            f"{name:22s} {len(pres):6d} {_pct(_rate(sum(t.success for t in pres), len(pres)))} "
            f"{_fmt(_median([t.add_s_mm for t in pres]), '8.1f')} "
            f"{_fmt(_median([t.rot_err_deg for t in pres]))} "
            f"{_fmt(_median([t.trans_err_mm for t in pres]), '8.1f')} "
            f"{sum(not t.found for t in pres):7d} {len(absn):6d} "
            f"{_pct(_rate(sum(not t.found for t in absn), len(absn)))} "
            f"{_fmt(_median([t.seconds for t in mine]), '6.3f')}"
        )
        if baseline:
            ran = [t for t in pres if t.baseline_success is not None]
            ok = _rate(sum(bool(t.baseline_success) for t in ran), len(ran))
            line += f" {_pct(ok)} {_fmt(_median([t.baseline_seconds for t in ran]), '6.3f')}"
        print(line)


def _verdict(ok: bool | None) -> str:
    return "-" if ok is None else ("PASS" if ok else "MISS")


def print_targets(summary: Mapping[str, Any], views: int) -> None:
    success_target = TARGET_SUCCESS_SINGLE if views == 1 else TARGET_SUCCESS_MULTI
    which = "1 view" if views == 1 else "4 views"
    if views not in (1, 4):
        which += f"; ran {views}"

    def row(label: str, value: str, target: str, ok: bool | None, word: str = "target") -> None:
        mark = "" if ok is None else _verdict(ok)
        print(f"  {label:42s} {value:>10s}   {word} {target:20s} {mark}".rstrip())

    s, a, f, t = (
        summary["success"],
        summary["absent_detection"],
        summary["false_not_found"],
        summary["median_seconds"],
    )
    row(
        f"success, present objects ({summary['present_trials']})",
        _pct(s).strip(),
        f">= {success_target:.0%} ({which})",
        None if s is None else s >= success_target,
    )
    buried = summary["buried_trials"]
    row(
        f"  of these, the {summary['present_trials'] - buried} not buried",
        _pct(summary["success_scanned"]).strip(),
        f"({buried} with < {BURIED_SHARE:.0%} of the surface scanned)",
        None,
        "info",
    )
    row(
        f"absent detection ({summary['absent_trials']})",
        _pct(a).strip(),
        f">= {TARGET_ABSENT:.0%}",
        None if a is None else a >= TARGET_ABSENT,
    )
    row(
        "false not-found, present objects",
        _pct(f).strip(),
        f"<= {TARGET_FALSE_NOT_FOUND:.0%}",
        None if f is None else f <= TARGET_FALSE_NOT_FOUND,
    )
    row(
        "median time per object",
        "-" if t is None else f"{t:.3f} s",
        f"<= {TARGET_MEDIAN_SECONDS} s",
        None if t is None else t <= TARGET_MEDIAN_SECONDS,
    )
    p90 = summary["p90_seconds"]
    print(f"  {'p90 time per object':42s} {'-' if p90 is None else f'{p90:.3f} s':>10s}")
    stages = summary["median_stage_seconds"]
    if stages:
        split = ", ".join(f"{stage} {v:.3f}" for stage, v in stages.items())
        print(f"  {'median time per stage (s)':42s} {split}")
    for key, label in (
        ("median_add_s_mm", "median ADD-S, present (mm)"),
        ("median_rot_err_deg", "median rotation error, successes (deg)"),
        ("median_trans_err_mm", "median translation error, successes (mm)"),
    ):
        v = summary[key]
        print(f"  {label:42s} {'-' if v is None else f'{v:.2f}':>10s}")
    if summary["errors"]:
        print(f"  estimator raised on {summary['errors']} trial(s) (counted as not found)")
    if "baseline_success" in summary:
        b_s, b_t = summary["baseline_success"], summary["baseline_median_seconds"]
        m_s, m_t = (
            summary["spectele_success_same_trials"],
            summary["spectele_median_seconds_same_trials"],
        )
        n = summary["baseline_trials"]
        row(f"Open3D baseline success ({n})", _pct(b_s).strip(), f"{m_s:.1%}", None, "spectele")
        row("Open3D baseline median time", f"{b_t:.3f} s", f"{m_t:.3f} s", None, "spectele")
        better = m_s > b_s and m_t * BASELINE_TIME_RATIO <= b_t
        row(
            "better success at <= 1/3 of its time",
            "yes" if better else "no",
            "yes",
            better,
        )


# --------------------------------------------------------------------------- main


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--heaps", type=int, default=20, help="heaps per set (default 20)")
    parser.add_argument("--objects", type=int, default=6, help="objects per heap (default 6)")
    parser.add_argument("--set", choices=("default", "ycb", "both"), default="both")
    parser.add_argument("--views", type=int, default=4, help="camera views per scan (default 4)")
    parser.add_argument(
        "--baseline",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also run the Open3D FPFH+RANSAC+ICP baseline (default: on)",
    )
    parser.add_argument("--quick", action="store_true", help="smoke test: 3 heaps, no baseline")
    parser.add_argument("--seed-offset", type=int, default=0, help="first heap seed (default 0)")
    parser.add_argument("--json", type=Path, default=None, help="write per-trial records here")
    parser.add_argument(
        "--fake-estimator",
        action="store_true",
        help="use a stand-in returning the noisy true pose (tests the harness only)",
    )
    parser.add_argument(
        "--trace",
        action="store_true",
        help="for each failed present object, say whether the right pose was among the raw "
        "poses, ranked out of refinement, or refined and lost after (slower)",
    )
    parser.add_argument("--ycb-folder", type=Path, default=YCB_FOLDER, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.quick:
        args.heaps, args.baseline = QUICK_HEAPS, False
    if args.views < 1 or args.heaps < 1 or args.objects < 1:
        parser.error("--views, --heaps and --objects must be at least 1")
    if args.baseline and o3b.load_open3d() is None:
        print(f"{o3b.INSTALL_HINT} ({o3b.open3d_error()})")
        args.baseline = False

    sets = object_sets(args.set, args.ycb_folder)
    if not sets:
        print("no object set to run")
        return {}
    seeds = range(args.seed_offset, args.seed_offset + args.heaps)
    estimator = "FAKE stand-in" if args.fake_estimator else "spectele.PoseEstimator"
    print(
        f"pose accuracy: {estimator} (bandwidth {BANDWIDTH}, voxel {VOXEL_SIZE * 1e3:g} mm, "
        f"top_k {TOP_K}), {args.views} view(s), heaps seeds {seeds.start}..{seeds.stop - 1}"
    )
    if args.baseline:
        print(
            f"baseline: Open3D FPFH + RANSAC + ICP, voxel {o3b.DEFAULT_VOXEL * 1e3:g} mm, "
            f"{o3b.DEFAULT_SETTINGS.label()}"
        )
    trials: list[Trial] = []
    summaries: dict[str, Any] = {}
    for set_name, objects in sets.items():
        count = min(args.objects, len(objects) - 1)
        if count != args.objects:
            print(f"note: set {set_name!r} has {len(objects)} objects; heaps of {count}")
        models = build_models(objects, args.fake_estimator)
        set_trials: list[Trial] = []
        unsettled = 0
        scan_seconds = 0.0
        for seed in seeds:
            start = time.perf_counter()
            scene = heap_scene(objects, count, seed, args.views)
            scan_seconds += time.perf_counter() - start
            unsettled += not scene.settled
            names = sorted(scene.truth) + ([scene.absent] if scene.absent else [])
            for name in names:
                set_trials.append(
                    run_trial(set_name, scene, name, models, args.views, args.baseline, args.trace)
                )
        trials.extend(set_trials)
        summary = summarize(set_trials)
        summary["build_seconds"] = models.build_seconds
        summaries[set_name] = summary
        print()
        print(
            f"== set {set_name!r}: {len(objects)} objects, {args.heaps} heaps of {count} "
            f"({unsettled} unsettled; heap+scan {scan_seconds / args.heaps:.2f} s each; "
            f"estimators built in {models.build_seconds:.2f} s; viewpoints passed: "
            f"{'yes' if all(models.viewpoints_ok.values()) else 'no'})"
        )
        print_object_table(set_trials, list(objects), args.baseline)
        print_targets(summary, args.views)
        if args.trace:
            print_failure_trace(set_trials)
        errors = [t for t in set_trials if t.error]
        for t in errors[:5]:
            print(f"  error: seed {t.seed} {t.object}: {t.error}")
    overall = summarize(trials) if trials else {}
    if len(sets) > 1:
        print()
        print(f"== overall ({', '.join(sets)})")
        print_targets(overall, args.views)
    summaries["overall"] = overall
    if args.json is not None:
        record = {
            "config": {
                "estimator": estimator,
                "heaps": args.heaps,
                "objects": args.objects,
                "sets": list(sets),
                "views": args.views,
                "seed_offset": args.seed_offset,
                "baseline": args.baseline,
                "bandwidth": BANDWIDTH,
                "voxel_size": VOXEL_SIZE,
                "top_k": TOP_K,
            },
            "summary": summaries,
            "trials": [asdict(t) for t in trials],
        }
        args.json.write_text(json.dumps(record, indent=1), encoding="utf-8")
        print(f"\nwrote {len(trials)} trial records to {args.json}")
    return summaries


if __name__ == "__main__":
    main()
