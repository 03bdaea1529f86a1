"""Objects the system can pick: the default YCB set, folders of meshes, reference clouds."""

from __future__ import annotations

from .default_set import default_objects
from .folder import load_object_folder
from .model import ObjectModel, ObjectSet, UnknownObjectError
from .sampling import diameter, reference_cloud

__all__ = [
    "ObjectModel",
    "ObjectSet",
    "UnknownObjectError",
    "default_objects",
    "diameter",
    "load_object_folder",
    "reference_cloud",
]
