"""Solid geometry in its local frame: the bounding box of a ``ShapeSpec``, the grid laid around it,
mesh files, and the signed distance phi [m] (negative inside) of the initial shape on that grid.

Primitives get their exact signed distance in a kernel (``sdf_primitive``: box, stick, sphere, and
a match's capsule head, whose cells get material 1); a mesh file is loaded with pyvista, checked for
being closed, and turned into a signed distance with ``wp.Mesh`` (closest point, sign from the
generalised winding number, ``sdf_mesh``). Lengths in metres.
"""
import os
from dataclasses import dataclass

import numpy as np
import warp as wp

wp.set_module_options({"enable_backward": False})

from .levelset import cell_center  # noqa: E402
from .params import ShapeSpec  # noqa: E402

ON_SURFACE = wp.constant(1.0e-4)
"""A cell centre closer than this to the shape's surface [cells] lies on it, and is taken just inside:
its signed distance is -JUST_INSIDE dx (the cell holds material and is a surface cell, as a centre
inside by round-off was; its volume fraction 1/2 + JUST_INSIDE keeps the mass exact to 1e-6). A
surface through cell centres (the stick's faces when the grid aligns the head's bounds with cell faces) would otherwise get the sign of the centres' round-off, which differs
between the CPU and CUDA (CUDA fuses ``origin + (i + 0.5) dx`` into one multiply-add) and between
mirror-image cells: on CUDA one side's cells counted as surface and their mirrors not, and the stick
heated one side more and bent sideways. (0 exactly would not do: the surface kernels read phi < 0 as
inside, so a cell at 0 counts as material but not as inside, and the stick's faces lost their burning
cells: the shipped match's front ran at 0.4 instead of 1.3 mm/s.)"""
JUST_INSIDE = wp.constant(1.0e-6)
"""How far inside [cells] a centre on the surface is put (``ON_SURFACE``)."""


@wp.func
def snap_to_surface(d: float, dx: float):
    """A signed distance [m] within ON_SURFACE dx of 0 (a centre on the surface) put JUST_INSIDE dx inside."""
    if wp.abs(d) < ON_SURFACE * dx:
        return -JUST_INSIDE * dx
    return d


class MeshError(ValueError):
    """A mesh file that is missing, unreadable, empty or not closed (the message names the path)."""


@dataclass
class GridLayout:
    """A solid's local grid: cell (i, j, k) has its centre at ``origin + (i + 0.5, j + 0.5, k + 0.5) dx``."""

    origin: np.ndarray
    """Lower corner of the grid in local coordinates [m], shape (3,)."""
    dx: float
    """Cell edge [m]."""
    shape: tuple
    """Cell counts (nx, ny, nz)."""


def load_mesh(path: str, scale: float = 1.0):
    """Reads a closed triangle mesh.

    Args:
        path: OBJ, PLY, STL (or any format pyvista reads).
        scale: metres per file unit.

    Returns:
        (points (V, 3) float64 [m], triangles (F, 3) int32).

    Raises:
        MeshError: the file is missing, unreadable, empty, or not closed (an edge that is not shared by
            exactly two triangles: an open boundary or a non-manifold edge).
    """
    if not path or not os.path.isfile(path):
        raise MeshError(f"mesh file not found: {path!r}")
    if os.path.getsize(path) == 0:
        raise MeshError(f"mesh file is empty: {path!r}")
    import pyvista as pv

    try:
        mesh = pv.read(path)
    except Exception as e:  # the readers raise a variety of types
        raise MeshError(f"mesh file could not be read: {path!r} ({e})") from e
    if isinstance(mesh, pv.MultiBlock):
        mesh = mesh.combine()
    if mesh is None or mesh.n_points == 0 or mesh.n_cells == 0:
        raise MeshError(f"mesh file holds no triangles: {path!r}")
    if not isinstance(mesh, pv.PolyData):
        mesh = mesh.extract_surface(algorithm=None)
    mesh = mesh.triangulate().clean()
    if mesh.n_points == 0 or mesh.n_cells == 0:
        raise MeshError(f"mesh file holds no triangles: {path!r}")
    faces = np.asarray(mesh.faces).reshape(-1, 4)
    if not np.all(faces[:, 0] == 3):
        raise MeshError(f"mesh file could not be triangulated: {path!r}")
    tris = faces[:, 1:].astype(np.int64)
    # closed: every undirected edge is shared by exactly two triangles
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    n_open = int(np.count_nonzero(counts == 1))
    n_nonmanifold = int(np.count_nonzero(counts > 2))
    if n_open or n_nonmanifold:
        raise MeshError(f"mesh is not closed: {path!r} has {n_open} open boundary edges and "
                        f"{n_nonmanifold} non-manifold edges (a closed surface is needed for inside/outside)")
    pts = np.asarray(mesh.points, dtype=np.float64) * float(scale)
    return pts, tris.astype(np.int32)


def shape_bounds(shape: ShapeSpec, mesh_points=None):
    """The local bounding box (lo, hi) of the initial shape [m], each a float64 array of shape (3,)."""
    s = shape
    if s.kind == "match":
        half = 0.5 * s.width if s.profile == "square" else s.radius
        half = max(half, s.head_radius)
        return np.array([0.0, -half, -half]), np.array([s.length, half, half])
    if s.kind == "cylinder":
        return np.array([0.0, -s.radius, -s.radius]), np.array([s.length, s.radius, s.radius])
    if s.kind == "sheet":
        t = 0.5 * s.thickness
        return np.array([0.0, 0.0, -t]), np.array([s.size_x, s.size_y, t])
    if s.kind == "box":
        h = 0.5 * np.asarray(s.size, dtype=np.float64)
        return -h, h
    if s.kind == "sphere":
        r = s.radius
        return np.array([-r, -r, -r]), np.array([r, r, r])
    if s.kind == "mesh":
        if mesh_points is None:
            mesh_points, _ = load_mesh(s.path, s.mesh_scale)
        return mesh_points.min(axis=0).astype(np.float64), mesh_points.max(axis=0).astype(np.float64)
    raise ValueError(f"ShapeSpec.kind = {s.kind!r} is unknown")


def grid_layout(lo, hi, dx: float, padding_cells: int) -> GridLayout:
    """The grid around the box [lo, hi]: ``padding_cells`` empty cells on every side, the box's faces on
    cell faces where its extent is a whole number of cells."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    n = np.maximum(np.ceil((hi - lo) / dx - 1e-6), 1).astype(int) + 2 * int(padding_cells)
    return GridLayout(origin=lo - padding_cells * dx, dx=float(dx), shape=tuple(int(v) for v in n))


# ------------------------------------------------------------------------------------------------
# signed distances of the primitives and meshes
# ------------------------------------------------------------------------------------------------
@wp.func
def sdf_box(p: wp.vec3, c: wp.vec3, half: wp.vec3):
    q = wp.vec3(wp.abs(p[0] - c[0]) - half[0], wp.abs(p[1] - c[1]) - half[1], wp.abs(p[2] - c[2]) - half[2])
    outside = wp.length(wp.vec3(wp.max(q[0], 0.0), wp.max(q[1], 0.0), wp.max(q[2], 0.0)))
    inside = wp.min(wp.max(q[0], wp.max(q[1], q[2])), 0.0)
    return outside + inside


@wp.func
def sdf_stick(p: wp.vec3, length: float, r: float):
    # capped cylinder along +x from x = 0 to x = length, radius r
    a = wp.abs(p[0] - 0.5 * length) - 0.5 * length
    b = wp.sqrt(p[1] * p[1] + p[2] * p[2]) - r
    return wp.min(wp.max(a, b), 0.0) + wp.length(wp.vec2(wp.max(a, 0.0), wp.max(b, 0.0)))


@wp.func
def sdf_capsule(p: wp.vec3, a: wp.vec3, b: wp.vec3, r: float):
    ab = b - a
    t = float(0.0)
    L2 = wp.dot(ab, ab)
    if L2 > 0.0:
        t = wp.clamp(wp.dot(p - a, ab) / L2, 0.0, 1.0)
    return wp.length(p - (a + t * ab)) - r


@wp.kernel
def sdf_primitive(phi: wp.array3d[float], material_id: wp.array3d[wp.int32], origin: wp.vec3, dx: float,
                  kind: int, centre: wp.vec3, half: wp.vec3, radius: float, length: float,
                  head_a: wp.vec3, head_b: wp.vec3, head_radius: float):
    """Exact signed distance of a primitive (kind 0: box, 1: stick along x, 2: sphere), united with a
    capsule head when head_radius > 0; cells inside the head get material 1."""
    i, j, k = wp.tid()
    p = cell_center(origin, dx, i, j, k)
    d = float(0.0)
    if kind == 0:
        d = sdf_box(p, centre, half)
    elif kind == 1:
        d = sdf_stick(p, length, radius)
    else:
        d = wp.length(p - centre) - radius
    mid = wp.int32(0)
    if head_radius > 0.0:
        dh = sdf_capsule(p, head_a, head_b, head_radius)
        dh = snap_to_surface(dh, dx)
        if dh <= 0.0:
            mid = wp.int32(1)
        d = wp.min(d, dh)
    d = snap_to_surface(d, dx)
    phi[i, j, k] = d
    material_id[i, j, k] = mid


@wp.kernel
def sdf_mesh(phi: wp.array3d[float], material_id: wp.array3d[wp.int32], mesh: wp.uint64, origin: wp.vec3,
             dx: float, max_dist: float):
    """Signed distance to a closed triangle mesh: the distance to the closest point, signed by the
    generalised winding number (inside where it exceeds 1/2)."""
    i, j, k = wp.tid()
    p = cell_center(origin, dx, i, j, k)
    q = wp.mesh_query_point_sign_winding_number(mesh, p, max_dist, 2.0, 0.5)
    d = max_dist
    if q.result:
        cp = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
        d = q.sign * wp.length(p - cp)
    d = snap_to_surface(d, dx)
    phi[i, j, k] = d
    material_id[i, j, k] = wp.int32(0)


def build_level_set(shape: ShapeSpec, layout: GridLayout, phi: wp.array, material_id: wp.array,
                    mesh_data=None, device="cpu") -> None:
    """Fills ``phi`` [m] (negative inside) and ``material_id`` (0 body, 1 match head) on the grid."""
    s = shape
    o = wp.vec3(*[float(v) for v in layout.origin])
    dx = float(layout.dx)
    zero = wp.vec3(0.0, 0.0, 0.0)
    if s.kind == "mesh":
        pts, tris = mesh_data if mesh_data is not None else load_mesh(s.path, s.mesh_scale)
        mesh = wp.Mesh(points=wp.array(pts.astype(np.float32), dtype=wp.vec3, device=device),
                       indices=wp.array(tris.reshape(-1), dtype=wp.int32, device=device),
                       support_winding_number=True)
        diag = float(np.linalg.norm(np.asarray(layout.shape) * dx)) + float(np.ptp(pts, axis=0).max())
        wp.launch(sdf_mesh, layout.shape, [phi, material_id, mesh.id, o, dx, 2.0 * diag], device=device)
        wp.synchronize_device(device)
        return
    kind, centre, half, radius, length = 0, zero, zero, 0.0, 0.0
    head_a, head_b, head_r = zero, zero, 0.0
    if s.kind == "match":
        stick_len = s.length - 0.5 * s.head_length if s.head_radius > 0 else s.length
        if s.profile == "square":
            kind, centre = 0, wp.vec3(0.5 * stick_len, 0.0, 0.0)
            half = wp.vec3(0.5 * stick_len, 0.5 * s.width, 0.5 * s.width)
        else:
            kind, radius, length = 1, s.radius, stick_len
        if s.head_radius > 0:
            head_r = s.head_radius
            head_a = wp.vec3(s.length - s.head_length + s.head_radius, 0.0, 0.0)
            head_b = wp.vec3(s.length - s.head_radius, 0.0, 0.0)
    elif s.kind == "cylinder":
        kind, radius, length = 1, s.radius, s.length
    elif s.kind == "sphere":
        kind, radius = 2, s.radius
    else:  # box, sheet
        lo, hi = shape_bounds(s)
        kind = 0
        centre = wp.vec3(*[float(v) for v in 0.5 * (lo + hi)])
        half = wp.vec3(*[float(v) for v in 0.5 * (hi - lo)])
    wp.launch(sdf_primitive, layout.shape,
              [phi, material_id, o, dx, kind, centre, half, float(radius), float(length), head_a, head_b,
               float(head_r)], device=device)

