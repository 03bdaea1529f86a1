"""From a heap to a grasp: scan a simulated heap, find one object in the
scan, and plan grasps on it, the steps between an operator naming an
object and the hand being guided to it.

1. A seeded heap of three objects settles in the simulated cell and the
   wrist camera scans it from four viewpoints.
2. The pose estimator looks for the mug in the stitched cloud; ``found``
   says whether it is there (else ``warning`` says why not).
3. The grasps are planned on the mug's model surface at the estimated pose,
   against the scan and the space its cameras did not see through.

Run: python examples/pick_from_heap.py
"""

from __future__ import annotations

import numpy as np
import spectele as st
from spectele.acquisition import scan_heap
from spectele.cell import Heap
from spectele.objects import default_objects, reference_cloud
from spectele.pose import viewpoints_of

TARGET = "mug"


def main() -> None:
    objects = default_objects()
    heap = Heap.generate(objects, names=[TARGET, "sugar_box", "bleach_cleanser"], seed=3)
    scan = scan_heap(heap.cell, seed=3)
    views = viewpoints_of(scan.T_world_cameras)
    print(f"scanned {len(heap.names)} objects: {len(scan.cloud)} points")

    model = reference_cloud(objects[TARGET], 20000, seed=0)
    result = st.PoseEstimator(model).estimate(
        scan.cloud, top_k=3, viewpoints=views, crop_band=scan.crop_band
    )
    T = result.best.T_scene_model
    state = "found" if result.found else "NOT FOUND"
    print(f"{TARGET}: {state}, score {result.best.score:.2f}, at {np.round(T[:3, 3], 3)} m")
    if not result.found:
        print(f"warning: {result.warning}")
        return

    # A planning model of 6000 points: the planner's time grows with them.
    surface = reference_cloud(objects[TARGET], 6000, seed=0)
    table = scan.crop_band[0]
    grasps = st.plan_grasps_at_pose(
        scan.cloud,
        surface,
        T,
        viewpoints=views,
        table_height=table,
        backdrop=scan.backdrop,
        max_grasps=10,
    )
    print(f"{len(grasps)} best grasps" if len(grasps) else f"no grasp: {grasps.reason}")
    for rank in range(min(3, len(grasps))):
        x, y, z = grasps.poses[rank][:3, 3]
        width_mm = 1e3 * grasps.widths[rank]
        print(
            f"  {rank + 1} score {grasps.scores[rank]:.3f}, width {width_mm:.1f} mm"
            f" at ({x:+.3f}, {y:+.3f}, {z:+.3f}) m"
        )


if __name__ == "__main__":
    main()
