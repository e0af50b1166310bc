"""The level set phi [m] of a solid on its local grid: the discretisation every solid kernel shares
(cell centres, volume fraction, material cells), the exposed surface area of the surface cells, and
the reinitialisation of phi to a signed distance.

Grid convention: cell (i, j, k) of a solid's local grid has its centre at
``origin + (i + 0.5, j + 0.5, k + 0.5) * dx`` [m]; every field is a ``wp.array3d`` of shape
(nx, ny, nz), and the grid's size travels as kernel arguments. The solid occupies ``phi < 0``.

* Volume fraction of a cell: ``f = clamp(0.5 - phi / dx, 0, 1)`` (a linear ramp one cell wide
  across the surface), counted as 0 below 1e-4 (``phi >= EMPTY dx``, so that a face lying on cell
  faces is seen alike on all sides despite round-off); a cell with ``f > 0`` holds material.
* Surface cells: the zero crossings of phi between face neighbours i (phi < 0) and j (phi >= 0)
  are pieces of surface of area ``dx^2 clamp((phi_j - phi_i) / dx, 0, 1)`` [m^2] (the weighted
  edge-crossing estimate: exact on average for planes of any orientation, where
  ``phi_j - phi_i = dx |n_axis|``, and for the faces, edges and corners of a grid-aligned box); each
  piece belongs to j when j holds material (a partly filled outer cell), else to i. A surface cell is
  a material cell with a positive exposed area.
* Reinitialisation (narrow band): interface cells get the distance to the plane through their
  grid-line zero crossings; the others Jacobi passes of the Godunov upwind eikonal update
  ``|grad d| = 1``; beyond the passes' reach the distance is clamped (sign kept).
"""
import numpy as np
import warp as wp

wp.set_module_options({"enable_backward": False})

BIG = wp.constant(1.0e10)  # "unknown distance" of the reinitialisation [m]
EMPTY = wp.constant(0.4999)  # phi >= EMPTY dx: the cell holds no material (f < 1e-4 counts as none,
# so that a face lying on a cell face, phi = dx/2 up to round-off, is seen the same on every side)


@wp.func
def is_material(phi: float, dx: float):
    return phi < EMPTY * dx


@wp.func
def volume_fraction(phi: float, dx: float):
    if phi >= EMPTY * dx:
        return 0.0
    return wp.clamp(0.5 - phi / dx, 0.0, 1.0)


@wp.func
def outward_normal(phi: wp.array3d[float], i: int, j: int, k: int, nx: int, ny: int, nz: int):
    """Unit outward normal of the level set at cell (i, j, k) of an (nx, ny, nz) grid: central
    differences of phi, one-sided at the grid's edge; 0 where phi is flat."""
    g = wp.vec3(phi[wp.min(i + 1, nx - 1), j, k] - phi[wp.max(i - 1, 0), j, k],
                phi[i, wp.min(j + 1, ny - 1), k] - phi[i, wp.max(j - 1, 0), k],
                phi[i, j, wp.min(k + 1, nz - 1)] - phi[i, j, wp.max(k - 1, 0)])
    n = wp.length(g)
    if n > 0.0:
        return g / n
    return wp.vec3(0.0)


@wp.func
def cell_center(origin: wp.vec3, dx: float, i: int, j: int, k: int):
    return origin + wp.vec3((float(i) + 0.5) * dx, (float(j) + 0.5) * dx, (float(k) + 0.5) * dx)


def material_mask(phi: np.ndarray, dx: float) -> np.ndarray:
    """Host (numpy) twin of ``is_material``: True where a cell of ``phi`` [m] holds material."""
    return phi < EMPTY * dx


# ------------------------------------------------------------------------------------------------
# surface geometry
# ------------------------------------------------------------------------------------------------
@wp.func
def crossing_area(phi: wp.array3d[float], pc: float, mc: bool, i: int, j: int, k: int, nx: int, ny: int, nz: int,
                  dx: float):
    # share of the cell (value pc, material mc) in the zero crossing towards neighbour (i, j, k) [dx^2]
    if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz:
        return 0.0  # outside the grid counts as not exposed
    pn = phi[i, j, k]
    if pc < 0.0 and pn >= 0.0 and not is_material(pn, dx):
        return wp.clamp((pn - pc) / dx, 0.0, 1.0)  # inner cell of a crossing whose outer cell is empty
    if pc >= 0.0 and mc and pn < 0.0:
        return wp.clamp((pc - pn) / dx, 0.0, 1.0)  # outer, partly filled cell of a crossing
    return 0.0


@wp.kernel
def surface_geometry(phi: wp.array3d[float], dx: float, nx: int, ny: int, nz: int, area: wp.array3d[float]):
    """Exposed surface area of each surface cell [m^2] (0 for other cells).

    Every pair of face neighbours whose phi changes sign is a piece of surface of area
    dx^2 clamp(|phi_j - phi_i| / dx, 0, 1) (the weighted edge-crossing estimate: exact on average for
    planes of any orientation, and for the faces, edges and corners of a grid-aligned box); it belongs to
    the outer cell of the pair when that cell holds material, else to the inner cell."""
    i, j, k = wp.tid()
    p = phi[i, j, k]
    m = is_material(p, dx)
    a = float(0.0)
    if m:
        a = (crossing_area(phi, p, m, i - 1, j, k, nx, ny, nz, dx) + crossing_area(phi, p, m, i + 1, j, k, nx, ny, nz, dx)
             + crossing_area(phi, p, m, i, j - 1, k, nx, ny, nz, dx) + crossing_area(phi, p, m, i, j + 1, k, nx, ny, nz, dx)
             + crossing_area(phi, p, m, i, j, k - 1, nx, ny, nz, dx) + crossing_area(phi, p, m, i, j, k + 1, nx, ny, nz, dx))
    area[i, j, k] = a * dx * dx


def compute_surface_area(phi: wp.array, dx: float, area: wp.array, device) -> None:
    """Writes the exposed surface area [m^2] of every surface cell of ``phi`` [m] into ``area`` (0
    elsewhere); one launch, no host reads."""
    nx, ny, nz = phi.shape
    wp.launch(surface_geometry, phi.shape, [phi, dx, nx, ny, nz, area], device=device)


# ------------------------------------------------------------------------------------------------
# reinitialisation (narrow band, Jacobi iterations of the Godunov upwind eikonal scheme)
# ------------------------------------------------------------------------------------------------
@wp.func
def crossing(pi: float, phi: wp.array3d[float], i: int, j: int, k: int, nx: int, ny: int, nz: int, dx: float):
    # distance along a grid line to the zero crossing towards (i, j, k), BIG if no sign change
    if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz:
        return BIG
    pj = phi[i, j, k]
    if (pi < 0.0) == (pj < 0.0):
        return BIG
    return dx * pi / (pi - pj)


@wp.kernel
def reinit_seed(phi: wp.array3d[float], out: wp.array3d[float], fixed: wp.array3d[wp.int32], dx: float,
                nx: int, ny: int, nz: int):
    """Interface cells (a face neighbour of the other sign) get the distance to the plane through
    their grid-line zero crossings, 1 / sqrt(sum 1/d_axis^2) (exact for a linear phi, and each
    crossing stays where it was); every other cell starts at +-BIG."""
    i, j, k = wp.tid()
    p = phi[i, j, k]
    dxa = wp.min(crossing(p, phi, i - 1, j, k, nx, ny, nz, dx), crossing(p, phi, i + 1, j, k, nx, ny, nz, dx))
    dya = wp.min(crossing(p, phi, i, j - 1, k, nx, ny, nz, dx), crossing(p, phi, i, j + 1, k, nx, ny, nz, dx))
    dza = wp.min(crossing(p, phi, i, j, k - 1, nx, ny, nz, dx), crossing(p, phi, i, j, k + 1, nx, ny, nz, dx))
    s = float(1.0)
    if p < 0.0:
        s = -1.0
    if dxa < BIG or dya < BIG or dza < BIG:
        inv = float(0.0)
        d = float(0.0)
        zero = False
        if dxa < BIG:
            if dxa <= 0.0:
                zero = True
            else:
                inv += 1.0 / (dxa * dxa)
        if dya < BIG:
            if dya <= 0.0:
                zero = True
            else:
                inv += 1.0 / (dya * dya)
        if dza < BIG:
            if dza <= 0.0:
                zero = True
            else:
                inv += 1.0 / (dza * dza)
        if not zero:
            d = 1.0 / wp.sqrt(inv)
        out[i, j, k] = s * d
        fixed[i, j, k] = 1
    else:
        out[i, j, k] = s * BIG
        fixed[i, j, k] = 0


@wp.func
def nb_abs(phi: wp.array3d[float], i: int, j: int, k: int, nx: int, ny: int, nz: int):
    if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz:
        return BIG
    return wp.abs(phi[i, j, k])


@wp.kernel
def reinit_iterate(src: wp.array3d[float], dst: wp.array3d[float], fixed: wp.array3d[wp.int32], dx: float,
                   nx: int, ny: int, nz: int):
    """One Jacobi pass of the Godunov eikonal update |grad d| = 1 on the unfixed cells."""
    i, j, k = wp.tid()
    p = src[i, j, k]
    if fixed[i, j, k] != 0:
        dst[i, j, k] = p
        return
    a = wp.min(nb_abs(src, i - 1, j, k, nx, ny, nz), nb_abs(src, i + 1, j, k, nx, ny, nz))
    b = wp.min(nb_abs(src, i, j - 1, k, nx, ny, nz), nb_abs(src, i, j + 1, k, nx, ny, nz))
    c = wp.min(nb_abs(src, i, j, k - 1, nx, ny, nz), nb_abs(src, i, j, k + 1, nx, ny, nz))
    # sort a <= b <= c
    if a > b:
        t = a
        a = b
        b = t
    if b > c:
        t = b
        b = c
        c = t
    if a > b:
        t = a
        a = b
        b = t
    u = a + dx
    if u > b:
        u = 0.5 * (a + b + wp.sqrt(wp.max(2.0 * dx * dx - (a - b) * (a - b), 0.0)))
        if u > c:
            s3 = a + b + c
            u = (s3 + wp.sqrt(wp.max(s3 * s3 - 3.0 * (a * a + b * b + c * c - dx * dx), 0.0))) / 3.0
    d = wp.min(wp.abs(p), u)
    if p < 0.0:
        dst[i, j, k] = -d
    else:
        dst[i, j, k] = d


@wp.kernel
def reinit_clamp(src: wp.array3d[float], phi: wp.array3d[float], limit: float):
    """Writes the result back, distances beyond the band clamped to +-limit."""
    i, j, k = wp.tid()
    p = src[i, j, k]
    d = wp.min(wp.abs(p), limit)
    if p < 0.0:
        phi[i, j, k] = -d
    else:
        phi[i, j, k] = d


def reinitialize(phi: wp.array, dx: float, iterations: int, work_a: wp.array, work_b: wp.array,
                 fixed: wp.array, device) -> None:
    """Makes ``phi`` [m] a signed distance again in place without moving its zero crossings: the seed,
    ``iterations`` Jacobi passes (ping-pong between the float scratch arrays ``work_a`` and
    ``work_b``; ``fixed`` is int32 scratch), then the write-back with distances beyond
    ``iterations * dx`` clamped to that value. All scratch arrays have ``phi``'s shape. Launches
    only, no host reads (capturable)."""
    nx, ny, nz = phi.shape
    wp.launch(reinit_seed, phi.shape, [phi, work_a, fixed, dx, nx, ny, nz], device=device)
    src, dst = work_a, work_b
    for _ in range(int(iterations)):
        wp.launch(reinit_iterate, phi.shape, [src, dst, fixed, dx, nx, ny, nz], device=device)
        src, dst = dst, src
    wp.launch(reinit_clamp, phi.shape, [src, phi, float(iterations) * dx], device=device)
