"""Time to build and settle an 8-object heap in the simulated cell and acquire
its four-view cloud, with a per-stage breakdown (target: at most 5 s in all).

Run: python benches/acquisition.py [--seeds N] [--objects K]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from spectele.acquisition import scan_heap
from spectele.cell import Heap
from spectele.objects import default_objects

TARGET_SECONDS = 5.0


def one_run(seed: int, count: int) -> dict[str, float]:
    seconds: dict[str, float] = {}
    start = time.perf_counter()
    objects = default_objects()
    seconds["object set"] = time.perf_counter() - start
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        heap = Heap.generate(objects, count=count, seed=seed)
    seconds["build cell, drop and settle"] = time.perf_counter() - start
    start = time.perf_counter()
    scan = scan_heap(heap.cell, seed=seed)
    total_scan = time.perf_counter() - start
    for stage, s in scan.seconds.items():
        seconds[f"scan: {stage}"] = s
    seconds["scan: other"] = total_scan - sum(scan.seconds.values())
    seconds["total"] = sum(seconds.values())
    seconds["points"] = float(len(scan.cloud))
    seconds["settled"] = float(heap.settled)
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=5, help="heaps to time (default 5)")
    parser.add_argument("--objects", type=int, default=8, help="objects per heap (default 8)")
    args = parser.parse_args()
    runs = [one_run(seed, args.objects) for seed in range(args.seeds)]
    print(f"{args.objects}-object heaps, seeds 0..{args.seeds - 1}, wall time per stage (s)")
    print(f"{'stage':34s} {'median':>8s} {'min':>8s} {'max':>8s}")
    for stage in runs[0]:
        if stage in ("points", "settled"):
            continue
        values = [r[stage] for r in runs]
        print(f"{stage:34s} {statistics.median(values):8.3f} {min(values):8.3f} {max(values):8.3f}")
    points = [int(r["points"]) for r in runs]
    settled = sum(int(r["settled"]) for r in runs)
    print(f"cloud points: median {int(statistics.median(points))}; settled {settled}/{len(runs)}")
    worst = max(r["total"] for r in runs)
    verdict = "PASS" if worst <= TARGET_SECONDS else "MISS"
    median_total = statistics.median(r["total"] for r in runs)
    print(
        f"total: median {median_total:.2f} s, worst {worst:.2f} s "
        f"(target <= {TARGET_SECONDS:.0f} s) {verdict}"
    )


if __name__ == "__main__":
    main()
