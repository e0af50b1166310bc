"""The surface of a solid as a triangle mesh in its local frame, extracted on the solid's device:
marching cubes of phi = 0 (Warp's ``IsoSurfaceMarchingCubes``, formerly ``wp.MarchingCubes``) with
a temperature and a char fraction at each vertex. Lengths in metres, temperatures in kelvin, char
0 (virgin) .. 1 (charred).

The fields stay on the device: the marching cubes, the filling of the empty cells around the
material (``fill_from_material``) and the sampling at the vertices (``sample_at_vertices``) are
kernels, and the host reads back only the mesh (its two sizes, then the vertices, faces and vertex
values). The same code runs on "cpu" and on CUDA devices.

The grid is the solid's own: the marching cubes' nodes are the cell centres, node (i, j, k) at
``origin + (i + 0.5, j + 0.5, k + 0.5) * dx``, and a vertex lies on a grid edge where phi changes
sign, placed by linear interpolation of phi along it (phi >= 0 counts as outside). A solid inside
its grid (a body's grid has empty padding cells on every side) gives a closed, consistently wound
mesh: one vertex per crossed edge, shared by the triangles of the cells around that edge.
"""
import numpy as np
import warp as wp

from .levelset import is_material

wp.set_module_options({"enable_backward": False})


def _marching_cubes():
    """Warp's marching cubes class: ``warp.geometry.IsoSurfaceMarchingCubes`` (Warp >= 1.18),
    else ``wp.MarchingCubes`` (its earlier name)."""
    try:
        import warp.geometry as wg

        return wg.IsoSurfaceMarchingCubes
    except (ImportError, AttributeError):
        return wp.MarchingCubes


def _extract(field: wp.array):
    """(vertices wp.array(vec3) in index space: node (i, j, k) at (i, j, k); triangles as a flat
    wp.array(int32)) of ``field`` = 0."""
    mc = _marching_cubes()
    if hasattr(mc, "extract"):
        return mc.extract(field, 0.0)
    return mc.extract_surface_marching_cubes(field, 0.0)  # Warp < 1.18


@wp.func
def _filled(a: wp.array3d[float], phi: wp.array3d[float], dx: float, i: int, j: int, k: int, nx: int, ny: int,
            nz: int, default: float, lo: float, hi: float):
    # a at a material cell; else the mean of its material face neighbours; default where none
    if is_material(phi[i, j, k], dx):
        return wp.clamp(a[i, j, k], lo, hi)
    acc = float(0.0)
    cnt = float(0.0)
    for n in range(6):
        ax = n // 2
        s = 2 * (n % 2) - 1
        ii = i + wp.where(ax == 0, s, 0)
        jj = j + wp.where(ax == 1, s, 0)
        kk = k + wp.where(ax == 2, s, 0)
        if ii >= 0 and jj >= 0 and kk >= 0 and ii < nx and jj < ny and kk < nz:
            if is_material(phi[ii, jj, kk], dx):
                acc += wp.clamp(a[ii, jj, kk], lo, hi)
                cnt += 1.0
    if cnt > 0.0:
        return acc / cnt
    return default


@wp.kernel
def fill_from_material(phi: wp.array3d[float], temperature: wp.array3d[float], char_frac: wp.array3d[float],
                       has_char: int, dx: float, ambient_temperature: float, t_out: wp.array3d[float],
                       c_out: wp.array3d[float]):
    """The temperature [K] and char [0..1] of each cell as the vertices read them: the cell's own at
    a material cell (char clamped to [0, 1]); at an empty cell the mean of its material face
    neighbours, or the ambient temperature and 0 where it has none (so vertex values come from the
    solid). ``has_char`` 0: virgin material everywhere (``char_frac`` is not read)."""
    i, j, k = wp.tid()
    nx, ny, nz = phi.shape[0], phi.shape[1], phi.shape[2]
    big = float(1.0e30)
    t_out[i, j, k] = _filled(temperature, phi, dx, i, j, k, nx, ny, nz, ambient_temperature, -big, big)
    if has_char != 0:
        c_out[i, j, k] = _filled(char_frac, phi, dx, i, j, k, nx, ny, nz, 0.0, 0.0, 1.0)
    else:
        c_out[i, j, k] = 0.0


@wp.func
def _trilinear(a: wp.array3d[float], i: int, j: int, k: int, fx: float, fy: float, fz: float):
    c00 = a[i, j, k] * (1.0 - fx) + a[i + 1, j, k] * fx
    c10 = a[i, j + 1, k] * (1.0 - fx) + a[i + 1, j + 1, k] * fx
    c01 = a[i, j, k + 1] * (1.0 - fx) + a[i + 1, j, k + 1] * fx
    c11 = a[i, j + 1, k + 1] * (1.0 - fx) + a[i + 1, j + 1, k + 1] * fx
    return (c00 * (1.0 - fy) + c10 * fy) * (1.0 - fz) + (c01 * (1.0 - fy) + c11 * fy) * fz


@wp.kernel
def sample_at_vertices(verts: wp.array(dtype=wp.vec3), t_cells: wp.array3d[float], c_cells: wp.array3d[float],
                       t_out: wp.array(dtype=float), c_out: wp.array(dtype=float)):
    """Trilinear samples of the filled cell values at each vertex (given in index space, node
    (i, j, k) at (i, j, k)). A vertex lies on a grid edge, so this is the linear interpolation
    between the edge's two cells."""
    v = wp.tid()
    p = verts[v]
    nx, ny, nz = t_cells.shape[0], t_cells.shape[1], t_cells.shape[2]
    i = wp.clamp(int(wp.floor(p[0])), 0, nx - 2)
    j = wp.clamp(int(wp.floor(p[1])), 0, ny - 2)
    k = wp.clamp(int(wp.floor(p[2])), 0, nz - 2)
    fx = wp.clamp(p[0] - float(i), 0.0, 1.0)
    fy = wp.clamp(p[1] - float(j), 0.0, 1.0)
    fz = wp.clamp(p[2] - float(k), 0.0, 1.0)
    t_out[v] = _trilinear(t_cells, i, j, k, fx, fy, fz)
    c_out[v] = wp.clamp(_trilinear(c_cells, i, j, k, fx, fy, fz), 0.0, 1.0)


def _on_device(a, device):
    """``a`` as a float32 wp.array3d on ``device`` (a Warp array of that kind is used as it is)."""
    if isinstance(a, wp.array) and a.dtype == wp.float32 and str(a.device) == str(device):
        return a
    if isinstance(a, wp.array):
        a = a.numpy()
    return wp.array(np.ascontiguousarray(a, dtype=np.float32), dtype=float, device=device)


def _empty():
    return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0), np.zeros(0)


def surface_mesh(phi, temperature, origin, dx: float, ambient_temperature: float, char=None, device=None):
    """Marching cubes of ``phi`` = 0 on the grid whose cell (i, j, k) has its centre at
    ``origin + (i + 0.5, j + 0.5, k + 0.5) * dx``, on the device.

    Args:
        phi: signed distance [m], (nx, ny, nz): a Warp array (float32, on the device that does the
            work) or a numpy array (copied to ``device``).
        temperature: solid temperature [K], (nx, ny, nz), read at the material cells.
        origin: lower grid corner [m], (3,).
        dx: cell edge [m].
        ambient_temperature: the temperature of a vertex with no material cell around it [K].
        char: how far each cell has charred [0..1], (nx, ny, nz), read at the material cells;
            None: virgin material everywhere (0).
        device: where the work runs when ``phi`` is a numpy array (default "cpu"); a Warp ``phi``
            brings its own.

    Returns:
        vertices (V, 3) float64 local [m], faces (F, 3) int64, vertex temperature (V,) float64 [K],
        vertex char (V,) float64 [0..1] (both interpolated from the material cells; empty arrays once
        the solid has burnt away). Fresh host arrays: nothing aliases the device fields.
    """
    if isinstance(phi, wp.array):
        device = phi.device
    device = wp.get_device(device or "cpu")
    shape = tuple(int(n) for n in phi.shape)
    if len(shape) != 3 or min(shape) < 2:
        return _empty()  # no cell of the marching cubes
    d_phi = _on_device(phi, device)
    d_t = _on_device(temperature, device)
    d_c = _on_device(char, device) if char is not None else d_phi
    verts, tris = _extract(d_phi)
    if verts.shape[0] == 0 or tris.shape[0] == 0:
        return _empty()
    t_cells = wp.empty(shape, dtype=float, device=device)
    c_cells = wp.empty(shape, dtype=float, device=device)
    wp.launch(fill_from_material, shape, [d_phi, d_t, d_c, int(char is not None), float(dx),
                                          float(ambient_temperature), t_cells, c_cells], device=device)
    n = verts.shape[0]
    t_v = wp.empty(n, dtype=float, device=device)
    c_v = wp.empty(n, dtype=float, device=device)
    wp.launch(sample_at_vertices, n, [verts, t_cells, c_cells, t_v, c_v], device=device)
    index = verts.numpy().astype(np.float64)
    vertices = np.asarray(origin, dtype=np.float64).reshape(1, 3) + (index + 0.5) * float(dx)
    faces = tris.numpy().astype(np.int64).reshape(-1, 3)
    return vertices, faces, t_v.numpy().astype(np.float64), c_v.numpy().astype(np.float64)
