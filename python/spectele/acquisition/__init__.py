"""Scene acquisition: the wrist depth camera stand-in and the multi-view scan."""

from __future__ import annotations

from .depth_camera import DepthCameraModel, DepthFrame, capture
from .scan import Scan, ScanSettings, crop_to_heap, scan_heap
from .scene_files import write_scene

__all__ = [
    "DepthCameraModel",
    "DepthFrame",
    "Scan",
    "ScanSettings",
    "capture",
    "crop_to_heap",
    "scan_heap",
    "write_scene",
]
