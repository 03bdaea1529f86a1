"""Writing an acquired scene to a folder: the cloud, its ground truth and a picture."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..cell import Heap
from ..objects import ObjectSet
from ..pictures import save_heap_and_cloud
from .scan import Scan

CLOUD_FILE, TRUTH_FILE, PICTURE_FILE = "cloud.ply", "ground_truth.json", "scene.png"
#: The scan's backdrop (:attr:`~spectele.acquisition.Scan.backdrop`), (M, 3) float64.
BACKDROP_FILE = "backdrop.npy"


def write_scene(out: Path, objects: ObjectSet, heap: Heap, scan: Scan) -> dict[str, Path]:
    """Writes ``cloud.ply`` (world frame, with normals and view index),
    ``ground_truth.json`` (``T_world_object`` of every object, the camera poses,
    the crop band and the name of the backdrop file), ``backdrop.npy`` (what
    the cameras saw that the cloud leaves out) and ``scene.png`` into ``out``;
    returns the paths by kind."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "cloud": out / CLOUD_FILE,
        "truth": out / TRUTH_FILE,
        "backdrop": out / BACKDROP_FILE,
        "picture": out / PICTURE_FILE,
    }
    scan.cloud.write(paths["cloud"])
    np.save(paths["backdrop"], scan.backdrop)
    poses = heap.poses()
    truth = {
        "frame": "world",
        "units": "metres",
        "seed": heap.seed,
        "settled": heap.settled,
        "objects": [
            {"name": name, "id": objects[name].id, "T_world_object": T.tolist()}
            for name, T in sorted(poses.items(), key=lambda item: objects[item[0]].id)
        ],
        "removed": list(heap.removed),
        "T_world_cameras": [T.tolist() for T in scan.T_world_cameras],
        "crop_band": list(scan.crop_band),
        "backdrop": BACKDROP_FILE,
        "points": len(scan.cloud),
    }
    paths["truth"].write_text(json.dumps(truth, indent=2))
    save_heap_and_cloud(paths["picture"], objects, poses, scan.cloud)
    return paths
