"""Table I of the paper: SpectGRASP grasps and time per object, beside the
paper's figures.

Single-object clouds of the YCB meshes (``../shared/data/ycb``) sampled at
2 mm with normals (a dense area-uniform sample thinned on a 2 mm voxel grid),
the object alone (no table), PG70 gripper, default planner settings. "Grasps"
are the distinct collision-free grasps the planner returns (near-duplicates
within 2 mm and 5 degrees merged). Target, as the issue states it: where
the planner makes at least as many grasps as the paper, 100 times faster
than the paper's time; where it makes fewer, 100 times the paper's grasps
per second. "By" says which of the two applies.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
import spectele as st
import trimesh
from spectele.cloud_ops import voxel_downsample

YCB = Path(__file__).resolve().parents[2] / "shared" / "data" / "ycb"

#: (YCB folder, paper's name, paper's grasps, paper's seconds) from Table I.
PAPER = [
    ("021_bleach_cleanser", "Bleach", 165833, 135.049),
    ("024_bowl", "Bowl", 471, 3.08054),
    ("025_mug", "Mug", 5507, 28.6959),
    ("043_phillips_screwdriver", "Screw Driver", 123742, 61.9418),
    ("019_pitcher_base", "Pitcher", 6520, 62.9619),
    ("010_potted_meat_can", "Meat Can", 111719, 91.8644),
]


def object_cloud(folder: Path, spacing: float) -> st.PointCloud:
    """The mesh surface sampled about every ``spacing`` metres, with normals."""
    mesh: Any = trimesh.load(folder / "mesh.ply", force="mesh")
    dense = st.PointCloud.from_mesh(mesh, n_points=int(4 * mesh.area / spacing**2), seed=0)
    points, normals, _ = voxel_downsample(dense.points, spacing, dense.normals)
    assert normals is not None
    return st.PointCloud(points, normals)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="two objects at 4 mm (for tests)")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per object (best)")
    args = parser.parse_args()
    rows = PAPER[1:3] if args.quick else PAPER
    spacing = 0.004 if args.quick else 0.002
    if not YCB.exists():
        print(f"target: YCB meshes not found at {YCB}; MISS (nothing measured)")
        return
    print(
        f"{'object':13s} {'points':>7s} {'grasps':>7s} {'paper':>7s} {'time s':>8s} "
        f"{'paper s':>8s} {'speed-up':>9s} {'grasps/s':>9s} {'paper/s':>8s} {'rate x':>7s}"
        f" {'by':>5s}"
    )
    passed = True
    for folder, name, paper_grasps, paper_seconds in rows:
        cloud = object_cloud(YCB / folder, spacing)
        best = np.inf
        grasps = st.plan_grasps(cloud)  # warm-up (Wigner tables)
        for _ in range(max(1, args.repeats)):
            start = time.perf_counter()
            grasps = st.plan_grasps(cloud)
            best = min(best, time.perf_counter() - start)
        speedup = paper_seconds / best
        rate, paper_rate = len(grasps) / best, paper_grasps / paper_seconds
        # The rate stands in for the time only where the planner makes fewer
        # grasps than the paper: with more, a higher rate comes from the count.
        by_time = len(grasps) >= paper_grasps
        ok = speedup >= 100 if by_time else rate >= 100 * paper_rate
        passed &= ok
        print(
            f"{name:13s} {len(cloud):7d} {len(grasps):7d} {paper_grasps:7d} {best:8.3f} "
            f"{paper_seconds:8.2f} {speedup:8.0f}x {rate:9.0f} {paper_rate:8.0f} "
            f"{rate / paper_rate:6.1f}x {'time' if by_time else 'rate':>5s} "
            f"{'ok' if ok else 'short'}"
        )
    verdict = "PASS" if passed else "MISS"
    print(
        f"target: 100x faster where as many grasps as the paper, else 100x the paper's "
        f"grasps per second: {verdict}"
    )


if __name__ == "__main__":
    main()
