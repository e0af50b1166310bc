"""The Poisson stencil of the MGPCG pressure solver: flat indexing, the neighbour sums, and the
masks and diagonal that are all the solver's kernels read of the geometry.

Every grid array here is a flat 1-D view of a C-ordered (nx, ny, nz) grid: cell (i, j, k) is
element ``(i * ny + j) * nz + k``, so the k neighbours are +-1, the j neighbours +-nz and the i
neighbours +-ny*nz. Stencil kernels are flat 1-D launches that decode (i, j, k) from the thread
id, which is much faster on the GPU than a 3-D launch.

The operator (McAdams, Sifakis & Teran 2010, eq. 1 with cell-centred unknowns):

    (A x)_c = 1/h^2 * [ n_c x_c - sum_{fluid neighbours f} x_f ]

where ``n_c`` counts the faces of cell c that lead to a fluid neighbour or to an open
(Dirichlet, ghost value 0) domain face. Faces towards solid cells or wall domain faces (Neumann)
contribute nothing. ``mask`` is 1.0 on the cells that take part in the solve, 0.0 elsewhere
(restriction, prolongation and the masked reductions use it); ``diag`` (uint8, one byte a cell)
holds n_c on those cells and 0 elsewhere, and is all the stencil kernels read of the geometry:
every vector the solver applies A to is zero off the active cells, so the neighbour sum needs no
per-neighbour mask, and ``diag > 0`` is the activity test.
"""
from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def _decode(c: int, ny: int, nz: int) -> wp.vec3i:
    i = c // (ny * nz)
    rem = c - i * ny * nz
    j = rem // nz
    k = rem - j * nz
    return wp.vec3i(i, j, k)


@wp.func
def _decode_fast(c: int, ny: int, nz: int, sh: wp.vec3i) -> wp.vec3i:
    """``_decode`` with shifts and masks when ny and nz are powers of two (sh = (log2 nz, log2 ny,
    log2 ceil(nz/2)), see ``grid_shifts``), else with integer division (sh[0] < 0). A uniform
    branch: on the GPU the shift/mask decode lets a 7-point stencil run about 1.7 times faster
    than the division (a 3-D launch decodes with division too)."""
    if sh[0] >= 0:
        return wp.vec3i(c >> (sh[0] + sh[1]), (c >> sh[0]) & (ny - 1), c & (nz - 1))
    return _decode(c, ny, nz)


@wp.func
def _nsum(x: wp.array(dtype=float), c: int, i: int, j: int, k: int, nx: int, ny: int, nz: int) -> float:
    """Sum of x over the (up to six) in-grid neighbours of cell c = (i, j, k). x must be zero on
    inactive cells (every array the solver applies A to is), so this is the sum over the fluid
    neighbours of the matrix row. Branch-free: all six loads are issued at once (an off-grid
    neighbour loads cell c and is selected away), which the GPU overlaps."""
    si = ny * nz
    a = x[wp.where(i > 0, c - si, c)]
    b = x[wp.where(i < nx - 1, c + si, c)]
    d = x[wp.where(j > 0, c - nz, c)]
    e = x[wp.where(j < ny - 1, c + nz, c)]
    f = x[wp.where(k > 0, c - 1, c)]
    g = x[wp.where(k < nz - 1, c + 1, c)]
    return (((((wp.where(i > 0, a, 0.0) + wp.where(i < nx - 1, b, 0.0)) + wp.where(j > 0, d, 0.0))
              + wp.where(j < ny - 1, e, 0.0)) + wp.where(k > 0, f, 0.0)) + wp.where(k < nz - 1, g, 0.0))


@wp.func
def _nsum64(x: wp.array(dtype=float), c: int, i: int, j: int, k: int, nx: int, ny: int, nz: int) -> wp.float64:
    """``_nsum`` accumulated in float64 (the true residual near convergence)."""
    si = ny * nz
    z = wp.float64(0.0)
    a = wp.float64(x[wp.where(i > 0, c - si, c)])
    b = wp.float64(x[wp.where(i < nx - 1, c + si, c)])
    d = wp.float64(x[wp.where(j > 0, c - nz, c)])
    e = wp.float64(x[wp.where(j < ny - 1, c + nz, c)])
    f = wp.float64(x[wp.where(k > 0, c - 1, c)])
    g = wp.float64(x[wp.where(k < nz - 1, c + 1, c)])
    return (((((wp.where(i > 0, a, z) + wp.where(i < nx - 1, b, z)) + wp.where(j > 0, d, z))
              + wp.where(j < ny - 1, e, z)) + wp.where(k > 0, f, z)) + wp.where(k < nz - 1, g, z))


@wp.func
def _is_on(v: float, on_above: int) -> bool:
    if on_above != 0:
        return v > 0.5
    return v <= 0.5


@wp.func
def _face_count(
    a: wp.array(dtype=float),
    c: int,
    i: int,
    j: int,
    k: int,
    nx: int,
    ny: int,
    nz: int,
    open_lo: wp.vec3i,
    open_hi: wp.vec3i,
    on_above: int,
) -> int:
    """Faces of cell c toward an "on" neighbour or an open domain face: a neighbour is on when
    its ``a`` > 0.5 (``on_above`` = 1: a is the activity mask) or <= 0.5 (0: a is the solid
    occupancy, on = fluid)."""
    si = ny * nz
    n = int(0)
    if i > 0:
        if _is_on(a[c - si], on_above):
            n += 1
    elif open_lo[0] != 0:
        n += 1
    if i < nx - 1:
        if _is_on(a[c + si], on_above):
            n += 1
    elif open_hi[0] != 0:
        n += 1
    if j > 0:
        if _is_on(a[c - nz], on_above):
            n += 1
    elif open_lo[1] != 0:
        n += 1
    if j < ny - 1:
        if _is_on(a[c + nz], on_above):
            n += 1
    elif open_hi[1] != 0:
        n += 1
    if k > 0:
        if _is_on(a[c - 1], on_above):
            n += 1
    elif open_lo[2] != 0:
        n += 1
    if k < nz - 1:
        if _is_on(a[c + 1], on_above):
            n += 1
    elif open_hi[2] != 0:
        n += 1
    return n


@wp.kernel
def build_fine_mask(
    solid: wp.array(dtype=float),
    mask: wp.array(dtype=float),
    nx: int,
    ny: int,
    nz: int,
    open_lo: wp.vec3i,
    open_hi: wp.vec3i,
):
    """Active cells of the finest level: fluid (solid <= 0.5) cells with at least one face towards
    a fluid neighbour or an open domain face. A fluid cell walled in on all six sides has an
    empty matrix row; it is left out of the solve (p = 0 there)."""
    c = wp.tid()
    m = float(0.0)
    if solid[c] <= 0.5:
        ijk = _decode(c, ny, nz)
        if _face_count(solid, c, ijk[0], ijk[1], ijk[2], nx, ny, nz, open_lo, open_hi, 0) > 0:
            m = 1.0
    mask[c] = m


@wp.kernel
def build_coarse_mask(
    mask_f: wp.array(dtype=float),
    mask_c: wp.array(dtype=float),
    fx: int,
    fy: int,
    fz: int,
    cy: int,
    cz: int,
):
    """A coarse cell is active if any of its (up to 8) fine children is; it is solid only if all
    of its children are (McAdams et al. 2010, sec. 4)."""
    c = wp.tid()
    ijk = _decode(c, cy, cz)
    m = float(0.0)
    for di in range(2):
        fi = 2 * ijk[0] + di
        if fi < fx:
            for dj in range(2):
                fj = 2 * ijk[1] + dj
                if fj < fy:
                    for dk in range(2):
                        fk = 2 * ijk[2] + dk
                        if fk < fz:
                            m = wp.max(m, mask_f[(fi * fy + fj) * fz + fk])
    mask_c[c] = m


@wp.kernel
def build_diag(
    mask: wp.array(dtype=float),
    diag: wp.array(dtype=wp.uint8),
    nx: int,
    ny: int,
    nz: int,
    open_lo: wp.vec3i,
    open_hi: wp.vec3i,
):
    """diag = n_c on active cells (faces toward an active neighbour or an open domain face), 0
    elsewhere: the matrix diagonal times h^2, and the activity test of the stencil kernels
    (diag > 0). A coarse active cell with no active neighbour and no open face gets 0 too: it
    has no coupling to any other cell, and the stencil kernels leave it out consistently."""
    c = wp.tid()
    d = int(0)
    if mask[c] > 0.0:
        ijk = _decode(c, ny, nz)
        d = _face_count(mask, c, ijk[0], ijk[1], ijk[2], nx, ny, nz, open_lo, open_hi, 1)
    diag[c] = wp.uint8(d)
