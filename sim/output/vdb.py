"""OpenVDB frames: FOG_VOLUME float grids, a Vec3s velocity grid and LEVEL_SET grids per solid.

Every grid carries ``units`` metadata and the frame's metadata (``scene``, ``frame``, ``time`` [s],
``firesim_version``, which the file carries too). Inactive voxels are the background: 0 for the fog
grids and the velocity, the ambient temperature [K] for ``temperature`` (so a renderer that reads
an inactive voxel, or the space outside the grid, sees ambient air, not 0 K), +-the band's half
width [m] for a level set. A solid's level set lies on its own voxel lattice (the solid's cell
size, a band on both sides of its surface; ``coupling.Coupler.world_level_set``), not on the fluid
grid.

OpenVDB's Python module is ``openvdb`` (OpenVDB >= 12) or ``pyopenvdb`` (<= 11, e.g. Debian's
python3-openvdb). It is imported only when a VDB is written, so everything else works without it.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import files
from .files import commit, remove_quietly, temp_path_for

INSTALL_HINT = ("OpenVDB's Python module is not importable (tried 'openvdb', then 'pyopenvdb'). "
                "On Debian/Ubuntu: apt-get install python3-openvdb, and use a venv made with "
                "'/usr/bin/python3 -m venv --system-site-packages' (make setup does this); "
                "or set output.vdb = false.")


class VDBUnavailable(RuntimeError):
    pass


def import_openvdb():
    """The OpenVDB module, or VDBUnavailable with install instructions."""
    try:
        import openvdb as vdb  # noqa: F401
        return vdb
    except ImportError:
        pass
    try:
        import pyopenvdb as vdb
        return vdb
    except ImportError:
        raise VDBUnavailable(INSTALL_HINT) from None


UNITS = {"density": "kg/m^3", "temperature": "K", "flame": "1", "fuel": "kg/m^3", "velocity": "m/s"}
"""The ``units`` metadata of the gas grids ("1": dimensionless, 0..1); a solid's level set is in
"m", its ``char_NAME`` grid in "1"."""

PRUNE_RELATIVE = 1e-6
"""A voxel within this fraction of its grid's scale of the background is inactive (the scale: the
background where it is not 0, as the temperature's ambient; else the grid's largest magnitude)."""

PRUNE_FLOOR = 1e-30
"""The smallest pruning tolerance: zeros and denormals (1e-45) of a fog grid are never active."""


class LevelSetGrid(NamedTuple):
    """A narrow-band level set on its own voxel lattice (``coupling.coupler.WorldLevelSet`` has
    these fields): ``values`` (ni, nj, nk) signed distance [m] (negative inside, clamped to
    +-``band``), ``lo`` the index of ``values[0, 0, 0]``, ``voxel_size`` h [m], ``origin`` [m] with
    voxel (i, j, k) centred at origin + (i + 0.5) h, ``band`` the half width [m]."""

    values: np.ndarray
    lo: tuple
    voxel_size: float
    origin: tuple
    band: float


def _transform(vdb, origin, dx):
    """Index (i, j, k) -> world centre of cell (i, j, k): origin + (ijk + 0.5) dx."""
    o = np.asarray(origin, dtype=float) + 0.5 * dx
    m = [[dx, 0, 0, 0], [0, dx, 0, 0], [0, 0, dx, 0], [float(o[0]), float(o[1]), float(o[2]), 1.0]]
    return vdb.createLinearTransform(m)


def prune_tolerance(a: np.ndarray, background: float = 0.0) -> float:
    """The tolerance within which a voxel of ``a`` counts as ``background`` (``PRUNE_RELATIVE`` of
    the grid's scale, at least ``PRUNE_FLOOR``)."""
    scale = abs(float(background))
    if scale == 0.0 and a.size:
        scale = float(np.max(np.abs(a)))
    return max(PRUNE_FLOOR, PRUNE_RELATIVE * scale) if np.isfinite(scale) else PRUNE_FLOOR


def _meta_value(v):
    """A metadata value OpenVDB stores: str, bool, int, float (numpy scalars converted)."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    return str(v)


def _set_metadata(g, metadata: dict) -> None:
    for k, v in metadata.items():
        if v is not None:
            g[str(k)] = _meta_value(v)


def as_level_set(phi, origin, dx: float) -> LevelSetGrid:
    """``phi`` as a ``LevelSetGrid``: one with its own lattice (``values``, ``lo``, ...) as it is;
    an (nx, ny, nz) array is taken to lie on the fluid grid, with a band of 3 cells."""
    if hasattr(phi, "values") and hasattr(phi, "voxel_size"):
        return LevelSetGrid(np.asarray(phi.values), tuple(int(v) for v in phi.lo), float(phi.voxel_size),
                            tuple(float(v) for v in phi.origin), float(phi.band))
    return LevelSetGrid(np.asarray(phi), (0, 0, 0), float(dx), tuple(float(v) for v in origin), 3.0 * float(dx))


def write_frame(path: str, origin, dx: float, fog: dict, velocity=None, level_sets: dict | None = None, *,
                backgrounds: dict | None = None, units: dict | None = None, metadata: dict | None = None) -> None:
    """Write one VDB file atomically.

    Args:
        path: final file name (ends in ``_0001.vdb`` by the caller's convention).
        origin: world position of the grid's lowest corner [m].
        dx: voxel edge [m].
        fog: name -> (nx, ny, nz) float array, written as FOG_VOLUME FloatGrids.
        velocity: (nx, ny, nz, 3) cell-centred velocity [m/s] as a Vec3SGrid, or None.
        level_sets: name -> a ``LevelSetGrid`` (its own voxel lattice, e.g. the solid's cell size)
            or an (nx, ny, nz) signed distance [m] on the fluid grid; written as LEVEL_SET grids
            whose background is the band's half width [m], the voxels beyond the band inactive
            (outside +band, inside -band by OpenVDB's signed flood fill).
        backgrounds: name -> the background (inactive) value of a fog grid (default 0; the
            temperature's is the ambient temperature [K]).
        units: name -> the ``units`` metadata of a grid (default ``UNITS``; level sets "m",
            other fog grids "1").
        metadata: file metadata (e.g. ``scene``, ``frame``, ``time`` [s], ``firesim_version``),
            also set on every grid.

    Voxels within ``prune_tolerance`` of their grid's background are inactive, so zeros and
    denormals of a fog grid and ambient air in the temperature grid are not stored."""
    vdb = import_openvdb()
    backgrounds = backgrounds or {}
    units = {**UNITS, **(units or {})}
    metadata = dict(metadata or {})
    grids = []
    xf = _transform(vdb, origin, dx)
    for name, arr in fog.items():
        a = np.ascontiguousarray(arr, dtype=np.float32)
        bg = float(backgrounds.get(name, 0.0))
        g = vdb.FloatGrid(bg)
        g.copyFromArray(a, tolerance=prune_tolerance(a, bg))
        g.prune()
        g.name = name
        g.gridClass = vdb.GridClass.FOG_VOLUME
        g.transform = xf
        _set_metadata(g, {**metadata, "units": units.get(name, "1")})
        grids.append(g)
    if velocity is not None:
        a = np.ascontiguousarray(velocity, dtype=np.float32)
        g = vdb.Vec3SGrid((0.0, 0.0, 0.0))
        tol = prune_tolerance(a)
        g.copyFromArray(a, tolerance=(tol, tol, tol))
        g.prune((0.0, 0.0, 0.0))
        g.name = "velocity"
        g.vectorType = vdb.VectorType.CONTRAVARIANT_RELATIVE if hasattr(vdb, "VectorType") else g.vectorType
        g.transform = xf
        _set_metadata(g, {**metadata, "units": units.get("velocity", "m/s")})
        grids.append(g)
    for name, phi in (level_sets or {}).items():
        ls = as_level_set(phi, origin, dx)
        band = float(ls.band)
        g = vdb.FloatGrid(band)
        a = np.clip(np.ascontiguousarray(ls.values, dtype=np.float32), -band, band)
        if a.size:
            # only the narrow band is active: the voxels at the band's edge or beyond are made
            # background here, and the signed flood fill gives those inside -band
            a[np.abs(a) >= np.float32(band) * np.float32(1.0 - 1e-6)] = band
            g.copyFromArray(a, ijk=tuple(int(v) for v in ls.lo), tolerance=0.0)
            g.signedFloodFill()
            g.prune()
        g.name = name
        g.gridClass = vdb.GridClass.LEVEL_SET
        g.transform = _transform(vdb, ls.origin, ls.voxel_size)
        _set_metadata(g, {**metadata, "units": units.get(name, "m"), "band_width": band})
        grids.append(g)
    tmp = temp_path_for(path)
    try:
        if metadata:
            file_md = {str(k): _meta_value(v) for k, v in metadata.items() if v is not None}
            try:
                vdb.write(tmp, grids=grids, metadata=file_md)
            except TypeError:  # a binding without file metadata: the grids carry it
                vdb.write(tmp, grids=grids)
        else:
            vdb.write(tmp, grids=grids)
        _check_written(vdb, tmp, path, grids)
        commit(tmp, path)
    except BaseException:
        remove_quietly(tmp)
        raise


FULL_BYTES = files.FULL_BYTES
"""A file system with less than this left after a VDB write is taken to be full (the write failed)."""


def _check_written(vdb, tmp: str, path: str, grids) -> None:
    """OpenVDB's writer does not report a failed write: on a full disk or past the file size
    limit (ulimit -f) it leaves a truncated file and returns. Reading the file back to check it is
    no remedy (OpenVDB can take half a minute over a truncated file), so the two causes are tested
    for directly (``files.check_written``)."""
    files.check_written(tmp, path, expect_data=bool(grids), writer="OpenVDB")


def read_grids(path: str, shape=None) -> dict:
    """name -> (numpy array, metadata dict) of every grid in a VDB file (for tests and tools).

    With ``shape`` (nx, ny, nz) each grid on the fluid grid is read densely from index (0, 0, 0),
    inactive voxels as the background value; without it, and always for a LEVEL_SET grid (a
    solid's level set has its own voxel lattice), the active voxels' bounding box is read (``lo``
    in the metadata: the index of the array's first voxel; empty grids give empty arrays)."""
    vdb = import_openvdb()
    grids, _ = vdb.readAll(path)
    out = {}
    for g in grids:
        if shape is not None and g.gridClass != vdb.GridClass.LEVEL_SET:
            lo, dims = (0, 0, 0), tuple(int(n) for n in shape)
        else:
            lo, hi = g.evalActiveVoxelBoundingBox()
            dims = tuple(max(0, int(h - l + 1)) for l, h in zip(lo, hi))
            if 0 in dims:
                lo, dims = (0, 0, 0), (0, 0, 0)
        vec = isinstance(g, vdb.Vec3SGrid)
        arr = np.zeros(dims + ((3,) if vec else ()), dtype=np.float32)
        if arr.size:
            g.copyToArray(arr, ijk=tuple(int(v) for v in lo))
        out[g.name] = (arr, {"class": str(g.gridClass), "voxel_size": tuple(g.transform.voxelSize()),
                             "lo": tuple(lo), "world_lo": tuple(g.transform.indexToWorld(tuple(lo))),
                             "background": g.background, "active_voxels": int(g.activeVoxelCount()),
                             "metadata": dict(g.metadata)})
    return out


def read_metadata(path: str):
    """(file metadata dict, grid name -> that grid's metadata dict) of a VDB file."""
    vdb = import_openvdb()
    grids, file_md = vdb.readAll(path)
    return dict(file_md), {g.name: dict(g.metadata) for g in grids}
