"""Point clouds with normals in files: PLY (write and read) and PCD (read).

:func:`write_ply` writes binary little-endian PLY with float64 ``x y z nx ny nz``
and, optionally, an int32 ``view`` property (the camera of each point).

:func:`read_cloud` reads

* PLY, ``ascii``, ``binary_little_endian`` or ``binary_big_endian``, with
  scalar vertex properties of any PLY type (float32 or float64 coordinates
  alike); ``x y z nx ny nz`` are required, ``view`` (or ``view_index``) is
  optional; other elements (faces, ...) are ignored;
* PCD (as written by PCL), ``DATA ascii`` or ``DATA binary``, with fields
  ``x y z normal_x normal_y normal_z`` and optionally ``view`` (or
  ``view_index``); ``binary_compressed`` is not supported.

Values are returned as stored (organised PCD files may hold NaN points).
Malformed, truncated or unsupported files raise :class:`FileFormatError`,
missing ones :class:`MissingFileError`. Pure numpy.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import vectors
from .errors import FileFormatError, MissingFileError, OutOfRangeError, ShapeError

FloatArray = NDArray[np.float64]
IndexArray = NDArray[np.int64]
PathLike = str | os.PathLike[str]

#: The result of :func:`read_cloud`: points, normals, view index or None.
Cloud = tuple[FloatArray, FloatArray, IndexArray | None]

_PLY_TYPES = {
    "char": "i1", "int8": "i1",
    "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4",
    "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4",
    "double": "f8", "float64": "f8",
}  # fmt: skip
_PLY_ENDIAN = {"binary_little_endian": "<", "binary_big_endian": ">"}
_PLY_NORMALS = ("nx", "ny", "nz")
_PCD_NORMALS = ("normal_x", "normal_y", "normal_z")
_VIEW_NAMES = ("view", "view_index")
_INT32 = np.iinfo(np.int32)


def write_ply(
    path: PathLike,
    points: ArrayLike,
    normals: ArrayLike,
    view_index: ArrayLike | None = None,
) -> None:
    """Writes ``(N, 3)`` points and normals (and ``(N,)`` view indices) as
    binary little-endian PLY: ``double x y z nx ny nz`` and ``int view``.

    Raises:
        ShapeError, EmptyInputError, NonFiniteError: on bad arrays.
        OutOfRangeError: view indices that do not fit in int32.
    """
    p = vectors(points, "points")
    n = vectors(normals, "normals")
    if n.shape != p.shape:
        raise ShapeError(f"normals must have the same shape as points {p.shape}, got {n.shape}")
    fields: list[tuple[str, str]] = [(name, "<f8") for name in ("x", "y", "z", *_PLY_NORMALS)]
    views = None
    if view_index is not None:
        views = np.asarray(view_index)
        if views.shape != (p.shape[0],) or not np.issubdtype(views.dtype, np.integer):
            raise ShapeError(
                f"view_index must be integers of shape ({p.shape[0]},), "
                f"got {views.dtype} of shape {views.shape}"
            )
        if views.size and (views.min() < _INT32.min or views.max() > _INT32.max):
            raise OutOfRangeError("view_index values must fit in int32")
        fields.append(("view", "<i4"))
    record = np.empty(p.shape[0], dtype=np.dtype(fields))
    for axis, name in enumerate("xyz"):
        record[name] = p[:, axis]
    for axis, name in enumerate(_PLY_NORMALS):
        record[name] = n[:, axis]
    if views is not None:
        record["view"] = views
    header = ["ply", "format binary_little_endian 1.0", "comment written by spectele"]
    header.append(f"element vertex {p.shape[0]}")
    header += [f"property {'int' if name == 'view' else 'double'} {name}" for name, _ in fields]
    header.append("end_header")
    with open(path, "wb") as handle:
        handle.write(("\n".join(header) + "\n").encode("ascii"))
        handle.write(record.tobytes())


def read_cloud(path: PathLike) -> Cloud:
    """Points ``(N, 3)``, normals ``(N, 3)`` (float64) and view index ``(N,)``
    (int64, or None if the file has none) from a PLY or PCD file.

    The format is recognised from the content (``ply`` magic line, or a PCD
    header), not from the file name.

    Raises:
        MissingFileError: ``path`` does not exist.
        FileFormatError: unknown format, malformed header, missing x/y/z or
            normal fields, or truncated data.
    """
    file = Path(path)
    try:
        data = file.read_bytes()
    except FileNotFoundError:
        raise MissingFileError(f"point cloud file {str(file)!r} does not exist") from None
    if data.startswith(b"ply\n") or data.startswith(b"ply\r\n"):
        return _read_ply(data, file)
    if _looks_like_pcd(data):
        return _read_pcd(data, file)
    raise FileFormatError(
        f"{str(file)!r} is neither PLY (first line 'ply') nor PCD (header with FIELDS and DATA)"
    )


# --- PLY ------------------------------------------------------------------


@dataclass
class _Element:
    name: str
    count: int
    properties: list[tuple[str, str]] = field(default_factory=list)
    """(name, numpy type code) of scalar properties."""
    has_list: bool = False


def _read_ply(data: bytes, file: Path) -> Cloud:
    header_text, body = _split_header(data, b"end_header", file)
    fmt, elements = _parse_ply_header(header_text, file)
    vertex_at = next((i for i, e in enumerate(elements) if e.name == "vertex"), None)
    if vertex_at is None:
        raise FileFormatError(f"PLY file {str(file)!r} has no 'vertex' element")
    vertex = elements[vertex_at]
    if vertex.has_list:
        raise FileFormatError(
            f"PLY file {str(file)!r}: list properties on 'vertex' are not supported"
        )
    names = [name for name, _ in vertex.properties]
    if fmt == "ascii":
        lines = [line for line in body.decode("ascii", "replace").splitlines() if line.strip()]
        skip = sum(e.count for e in elements[:vertex_at])
        rows = lines[skip : skip + vertex.count]
        if len(rows) < vertex.count:
            raise FileFormatError(
                f"PLY file {str(file)!r} is truncated: {vertex.count} vertices declared, "
                f"{max(len(rows), 0)} found"
            )
        values = _parse_ascii(rows, len(names), file, "vertex")
        columns = {name: values[:, i] for i, name in enumerate(names)}
    else:
        endian = _PLY_ENDIAN[fmt]
        offset = 0
        for element in elements[:vertex_at]:
            if element.has_list:
                raise FileFormatError(
                    f"PLY file {str(file)!r}: cannot skip element {element.name!r} with "
                    "list properties stored before 'vertex'"
                )
            offset += element.count * _dtype(element.properties, endian).itemsize
        dtype = _dtype(vertex.properties, endian)
        record = _frombuffer(body, dtype, vertex.count, offset, file)
        columns = {name: record[f"f{i}"] for i, name in enumerate(names)}
    return _assemble(columns, ("x", "y", "z"), _PLY_NORMALS, file, "PLY properties")


def _parse_ply_header(text: str, file: Path) -> tuple[str, list[_Element]]:
    fmt = None
    elements: list[_Element] = []
    for number, raw in enumerate(text.splitlines()[1:], start=2):
        words = raw.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        where = f"PLY header of {str(file)!r}, line {number}"
        if words[0] == "format":
            if len(words) < 2 or (words[1] != "ascii" and words[1] not in _PLY_ENDIAN):
                raise FileFormatError(f"{where}: unsupported format {raw.strip()!r}")
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise FileFormatError(f"{where}: malformed element line {raw.strip()!r}")
            elements.append(_Element(words[1], int(words[2])))
        elif words[0] == "property":
            if not elements:
                raise FileFormatError(f"{where}: property before any element")
            if len(words) >= 2 and words[1] == "list":
                elements[-1].has_list = True
                continue
            if len(words) != 3 or words[1] not in _PLY_TYPES:
                raise FileFormatError(f"{where}: malformed property line {raw.strip()!r}")
            elements[-1].properties.append((words[2], _PLY_TYPES[words[1]]))
        else:
            raise FileFormatError(f"{where}: unknown keyword {words[0]!r}")
    if fmt is None:
        raise FileFormatError(f"PLY header of {str(file)!r} has no 'format' line")
    return fmt, elements


def _dtype(properties: list[tuple[str, str]], endian: str) -> np.dtype[Any]:
    """Packed record type; fields are named f0, f1, ... (PLY names may repeat)."""
    return np.dtype([(f"f{i}", endian + code) for i, (_, code) in enumerate(properties)])


# --- PCD ------------------------------------------------------------------


def _looks_like_pcd(data: bytes) -> bool:
    head = data[:4096]
    return b"FIELDS" in head and b"DATA" in head


def _read_pcd(data: bytes, file: Path) -> Cloud:
    header: dict[str, list[str]] = {}
    position = 0
    while True:
        end = data.find(b"\n", position)
        if end < 0:
            raise FileFormatError(f"PCD header of {str(file)!r} has no DATA line")
        line = data[position:end].decode("ascii", "replace").strip()
        position = end + 1
        if not line or line.startswith("#"):
            continue
        key, *words = line.split()
        header[key.upper()] = words
        if key.upper() == "DATA":
            break
    where = f"PCD header of {str(file)!r}"
    names = header.get("FIELDS", [])
    if not names:
        raise FileFormatError(f"{where} has no FIELDS")
    sizes = header.get("SIZE", [])
    types = header.get("TYPE", [])
    counts = header.get("COUNT", ["1"] * len(names))
    if not (len(sizes) == len(types) == len(counts) == len(names)):
        raise FileFormatError(f"{where}: FIELDS, SIZE, TYPE and COUNT differ in length")
    try:
        count_values = [int(c) for c in counts]
        if "POINTS" in header:
            n_points = int(header["POINTS"][0])
        else:
            n_points = int(header["WIDTH"][0]) * int(header.get("HEIGHT", ["1"])[0])
    except (ValueError, IndexError, KeyError):
        raise FileFormatError(f"{where}: malformed COUNT, POINTS or WIDTH/HEIGHT") from None
    codes = []
    for name, size, kind in zip(names, sizes, types, strict=True):
        code = f"{kind.lower()}{size}"
        supported = kind.upper() in ("F", "I", "U") and size in ("1", "2", "4", "8")
        if not supported or code in ("f1", "f2"):
            raise FileFormatError(f"{where}: unsupported TYPE {kind} SIZE {size} of {name!r}")
        codes.append(code)
    mode = header["DATA"][0].lower() if header["DATA"] else ""
    # Column of the first element of each field in a flat row of values.
    starts = np.concatenate(([0], np.cumsum(count_values)[:-1])).astype(int)
    if mode == "ascii":
        lines = [line for line in data[position:].decode("ascii", "replace").splitlines()]
        rows = [line for line in lines if line.strip()][:n_points]
        if len(rows) < n_points:
            raise FileFormatError(
                f"PCD file {str(file)!r} is truncated: {n_points} points declared, "
                f"{len(rows)} found"
            )
        values = _parse_ascii(rows, int(sum(count_values)), file, "point")
        columns = {name: values[:, start] for name, start in zip(names, starts, strict=True)}
    elif mode == "binary":
        dtype = np.dtype(
            [
                (f"f{i}", "<" + code, (count,)) if count > 1 else (f"f{i}", "<" + code)
                for i, (code, count) in enumerate(zip(codes, count_values, strict=True))
            ]
        )
        record = _frombuffer(data[position:], dtype, n_points, 0, file)
        columns = {}
        for i, (name, count) in enumerate(zip(names, count_values, strict=True)):
            column = record[f"f{i}"]
            columns.setdefault(name, column[:, 0] if count > 1 else column)
    else:
        raise FileFormatError(
            f"{where}: DATA {' '.join(header['DATA'])!r} is not supported (ascii or binary)"
        )
    return _assemble(columns, ("x", "y", "z"), _PCD_NORMALS, file, "PCD fields")


# --- shared ---------------------------------------------------------------


def _split_header(data: bytes, marker: bytes, file: Path) -> tuple[str, bytes]:
    at = data.find(marker)
    if at < 0:
        raise FileFormatError(f"header of {str(file)!r} has no {marker.decode()!r} line")
    end = data.find(b"\n", at)
    if end < 0:
        raise FileFormatError(f"{str(file)!r} ends right after its header")
    return data[:at].decode("ascii", "replace"), data[end + 1 :]


def _parse_ascii(rows: list[str], width: int, file: Path, unit: str) -> FloatArray:
    try:
        values = np.array(" ".join(rows).split(), dtype=np.float64)
    except ValueError as error:
        raise FileFormatError(f"{str(file)!r}: unreadable number in the data: {error}") from None
    if values.size != len(rows) * width:
        raise FileFormatError(
            f"{str(file)!r}: expected {width} values per {unit} in {len(rows)} rows, "
            f"found {values.size} values"
        )
    return values.reshape(len(rows), width)


def _frombuffer(
    body: bytes, dtype: np.dtype[Any], count: int, offset: int, file: Path
) -> NDArray[Any]:
    needed = offset + count * dtype.itemsize
    if len(body) < needed:
        raise FileFormatError(
            f"{str(file)!r} is truncated: the data needs {needed} bytes after the header, "
            f"the file has {len(body)}"
        )
    return np.frombuffer(body, dtype=dtype, count=count, offset=offset)


def _assemble(
    columns: dict[str, NDArray[Any]],
    point_names: tuple[str, str, str],
    normal_names: tuple[str, str, str],
    file: Path,
    kind: str,
) -> Cloud:
    missing = [name for name in (*point_names, *normal_names) if name not in columns]
    if missing:
        raise FileFormatError(
            f"{str(file)!r} lacks {', '.join(missing)}: points need "
            f"{' '.join(point_names)} and normals {' '.join(normal_names)}; "
            f"the file's {kind} are {' '.join(columns) or 'none'}"
        )
    points = np.stack([columns[name] for name in point_names], axis=1).astype(np.float64)
    normals = np.stack([columns[name] for name in normal_names], axis=1).astype(np.float64)
    view_name = next((name for name in _VIEW_NAMES if name in columns), None)
    views = None
    if view_name is not None:
        raw = columns[view_name]
        if raw.dtype.kind == "f" and not np.all(np.isfinite(raw) & (raw == np.round(raw))):
            raise FileFormatError(f"{str(file)!r}: {view_name!r} holds non-integer values")
        views = np.ascontiguousarray(raw, dtype=np.int64)
    return np.ascontiguousarray(points), np.ascontiguousarray(normals), views


__all__ = ["Cloud", "read_cloud", "write_ply"]
