"""Solid surface meshes per frame: PLY and VTP with per-vertex ``temperature`` [K], ``char``
[0..1] and ``velocity`` [m/s] (the world velocity of the material point; in PLY the float
properties ``vx``, ``vy``, ``vz``), the frame's time [s] (VTP: the FieldData array ``TimeValue``,
as VTK's readers and ParaView use it; PLY: a ``comment time`` line), and a ParaView series.
Triangles are wound outward (counter-clockwise seen from outside: positive signed volume).

Both formats are written here with Python's own file I/O (VTK's writers, through pyvista, do not
report a full disk or a file size limit: they crash the process), so a failed write raises
OSError and leaves no file under the final name. The VTP is VTK's XML PolyData format as VTK
itself writes it (version 0.1, zlib-compressed binary arrays), read by ParaView and pyvista.
"""
from __future__ import annotations

import base64
import json
import os
import zlib

import numpy as np

from .files import commit, remove_quietly, temp_path_for

#: the per-vertex scalar float arrays of a frame's mesh, in file order (then ``velocity``)
VERTEX_ARRAYS = ("temperature", "char")
#: the PLY vertex properties of ``velocity`` [m/s]
VELOCITY_PROPERTIES = ("vx", "vy", "vz")


def _arrays(vertices, faces, temperature, char=None, velocity=None):
    """(V, 3) float64 vertices, (F, 3) int64 faces, name -> (V,) float32 of ``VERTEX_ARRAYS`` and
    (V, 3) float32 velocity."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    data = {"temperature": np.asarray(temperature, dtype=np.float32).reshape(-1),
            "char": (np.zeros(len(v), dtype=np.float32) if char is None
                     else np.asarray(char, dtype=np.float32).reshape(-1))}
    for name, a in data.items():
        if len(a) != len(v):
            raise ValueError(f"write_mesh: {name} has {len(a)} values for {len(v)} vertices")
    vel = (np.zeros((len(v), 3), dtype=np.float32) if velocity is None
           else np.asarray(velocity, dtype=np.float32).reshape(-1, 3))
    if len(vel) != len(v):
        raise ValueError(f"write_mesh: velocity has {len(vel)} values for {len(v)} vertices")
    return v, f, data, vel


def write_mesh(path: str, vertices, faces, temperature, char=None, velocity=None, time: float | None = None) -> None:
    """Write a triangle mesh (PLY or VTP by extension) with vertex arrays ``temperature`` [K],
    ``char`` [0..1] (None: 0, virgin material) and ``velocity`` [m/s] (None: 0), and the frame's
    ``time`` [s] (None: none written), atomically (OSError on a failed write, the temporary file
    removed). The faces are written as given (firesim's are wound outward)."""
    v, f, data, vel = _arrays(vertices, faces, temperature, char, velocity)
    ext = os.path.splitext(path)[1]
    if ext not in (".ply", ".vtp"):
        raise ValueError(f"write_mesh: {path}: the format is .ply or .vtp")
    tmp = temp_path_for(path)
    try:
        with open(tmp, "wb") as fh:
            if ext == ".ply":
                _write_ply(fh, v, f, data, vel, time)
            else:
                _write_vtp(fh, v, f, data, vel, time)
        commit(tmp, path)
    except BaseException:
        remove_quietly(tmp)
        raise


def _write_ply(fh, v, f, data, vel, time):
    """Binary little-endian PLY with a float property per vertex array (``VERTEX_ARRAYS``, then
    ``VELOCITY_PROPERTIES``) and the time [s] in a comment."""
    names = VERTEX_ARRAYS + VELOCITY_PROPERTIES
    props = "".join(f"property float {n}\n" for n in names)
    when = f"comment time {float(time)!r} s\n" if time is not None else ""
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        "comment firesim solid surface, position in m, temperature in K, char 0..1, velocity vx vy vz in m/s\n"
        f"{when}element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"{props}element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    vert = np.zeros(len(v), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4")] + [(n, "<f4") for n in names])
    vert["x"], vert["y"], vert["z"] = v[:, 0], v[:, 1], v[:, 2]
    for n in VERTEX_ARRAYS:
        vert[n] = data[n]
    for c, n in enumerate(VELOCITY_PROPERTIES):
        vert[n] = vel[:, c]
    face = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"] = 3
    face["i"] = f
    fh.write(header.encode("ascii"))
    fh.write(vert.tobytes())
    fh.write(face.tobytes())


def _vtk_binary(a: np.ndarray) -> bytes:
    """One DataArray's content as VTK's XML writer makes it with vtkZLibDataCompressor and UInt32
    headers: the block header (1 block: its size, the last block's size, its compressed size),
    base64-encoded, followed by the base64 of the compressed bytes."""
    raw = np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<"), copy=False).tobytes()
    comp = zlib.compress(raw, 1)  # level 1: a few % larger than 6 at a third of the time
    if len(raw) >= 2 ** 32:
        raise ValueError("write_mesh: an array of 4 GiB or more does not fit VTK's UInt32 header")
    header = np.array([1, len(raw), len(raw), len(comp)], dtype="<u4").tobytes()
    return base64.b64encode(header) + base64.b64encode(comp)


def _write_vtp(fh, v, f, data, vel, time):
    """VTK XML PolyData (``.vtp``): the time (FieldData ``TimeValue``, Float64), points (Float64),
    triangles (connectivity and end offsets, Int64) and the vertex arrays (Float32; ``velocity``
    with 3 components, VTK's vectors)."""
    def array(type_, name, a, components=None, extra=""):
        comp = f' NumberOfComponents="{components}"' if components else ""
        return (f'        <DataArray type="{type_}" Name="{name}"{comp}{extra} format="binary">\n          '.encode()
                + _vtk_binary(a) + b"\n        </DataArray>\n")

    offsets = np.arange(1, len(f) + 1, dtype=np.int64) * 3
    out = [b'<?xml version="1.0"?>\n',
           b'<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian" header_type="UInt32" '
           b'compressor="vtkZLibDataCompressor">\n  <PolyData>\n']
    if time is not None:
        out += [b"    <FieldData>\n",
                array("Float64", "TimeValue", np.array([float(time)], dtype=np.float64), extra=' NumberOfTuples="1"'),
                b"    </FieldData>\n"]
    out += [f'    <Piece NumberOfPoints="{len(v)}" NumberOfVerts="0" NumberOfLines="0" NumberOfStrips="0" '
            f'NumberOfPolys="{len(f)}">\n'.encode(),
            b'      <PointData Scalars="temperature" Vectors="velocity">\n']
    out += [array("Float32", n, data[n]) for n in VERTEX_ARRAYS]
    out += [array("Float32", "velocity", vel, 3)]
    out += [b"      </PointData>\n      <Points>\n", array("Float64", "Points", v, 3), b"      </Points>\n",
            b"      <Polys>\n", array("Int64", "connectivity", f.reshape(-1)), array("Int64", "offsets", offsets),
            b"      </Polys>\n    </Piece>\n  </PolyData>\n</VTKFile>\n"]
    for chunk in out:
        fh.write(chunk)


def read_ply(path: str):
    """A PLY file as firesim writes it (binary little-endian, float vertex properties, triangles).

    Returns:
        vertices (V, 3) float64 [m], faces (F, 3) int64, and name -> (V,) float64 of every other
        vertex property (``temperature``, ``char``, ``vx``, ``vy``, ``vz``; VTK's reader drops them).
    """
    with open(path, "rb") as fh:
        data = fh.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    lines = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in lines:
        raise ValueError(f"{path}: not a binary little-endian PLY file")
    counts, props, element = {}, [], None
    for line in lines:
        w = line.split()
        if w[:1] == ["element"]:
            element = w[1]
            counts[element] = int(w[2])
        elif w[:2] == ["property", "float"] and element == "vertex":
            props.append(w[2])
        elif w[:1] == ["property"] and element == "vertex":
            raise ValueError(f"{path}: vertex property {w[-1]!r} is not float")
    vert = np.frombuffer(data, dtype=[(n, "<f4") for n in props], count=counts.get("vertex", 0), offset=end)
    nf = counts.get("face", 0)
    face = np.frombuffer(data, dtype=[("n", "u1"), ("i", "<i4", (3,))], count=nf, offset=end + vert.nbytes)
    if nf and np.any(face["n"] != 3):
        raise ValueError(f"{path}: faces are not all triangles")
    verts = np.stack([vert[c] for c in ("x", "y", "z")], axis=1).astype(np.float64)
    arrays = {n: vert[n].astype(np.float64) for n in props if n not in ("x", "y", "z")}
    return verts, face["i"].astype(np.int64).reshape(-1, 3), arrays


def write_series(path: str, entries) -> None:
    """A ParaView ``.vtp.series`` file: entries are (file name relative to the series, time [s])."""
    data = {"file-series-version": "1.0", "files": [{"name": n, "time": t} for n, t in entries]}
    tmp = temp_path_for(path)
    try:
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=1)
        commit(tmp, path)
    except BaseException:
        remove_quietly(tmp)
        raise


def ply_time(path: str) -> float | None:
    """The time [s] a firesim PLY file names in its ``comment time`` line, or None."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    end = head.find(b"end_header")
    for line in head[:end if end >= 0 else len(head)].decode("ascii", "replace").splitlines():
        w = line.split()
        if w[:2] == ["comment", "time"] and len(w) >= 3:
            try:
                return float(w[2])
            except ValueError:
                return None
    return None
