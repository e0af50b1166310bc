"""Warp kernels of the MGPCG pressure solver (fluid/pressure.py).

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

Reductions accumulate in float64 into a small ``scalars`` array (slot indices below): tiled
launches with a grid-stride loop and one atomic add per block (fluid/reduce.py), so a reduction
keeps the GPU's memory system as busy as a plain stencil does.
"""

import warp as wp

from fluid.reduce import block_sum, grid_stride

# Slots of the float64 ``scalars`` array shared by the kernels and fluid/pressure.py.
S_BNORM = wp.constant(0)  # ||b||^2 of the (compatible) right-hand side
S_RHO = wp.constant(1)  # r . z of the current iteration
S_RHO_OLD = wp.constant(2)  # r . z of the previous iteration
S_DQ = wp.constant(3)  # d . (A d)
S_RNORM = wp.constant(4)  # ||b - A x||^2 (true residual)
S_BSUM = wp.constant(5)  # sum of the masked rhs over active cells
S_COUNT = wp.constant(6)  # number of active cells
S_XSUM = wp.constant(7)  # sum of x over active cells (mean removal, closed domains)
S_ZSUM = wp.constant(8)  # sum of z over active cells (projection of the preconditioned residual)
S_BEST = wp.constant(9)  # smallest squared relative residual so far (stagnation test)
S_STALL = wp.constant(10)  # iterations since the residual last fell below 0.9 x the best
S_RACC = wp.constant(11)  # ||b - A (x + x_lo)||^2 (residual of the compensated solution)
SCALAR_COUNT = wp.constant(12)

STALL_LIMIT = wp.constant(4)
"""Iterations without a 10% residual decrease after which the CG loop stops: the float32 floor
(with the residual replaced by the true one every iteration the floor is reached at once, so a
short wait suffices)."""

FLOOR_RATIO = wp.constant(0.1)
"""The CG loop stops at the float32 floor when the residual of the compensated solution x + x_lo is
below FLOOR_RATIO x that of the float32 x: more iterations cannot lower the latter (its rounding
error dominates), only the rounding polish can."""

POLISH_COLOURS = 7
"""Colours of the rounding polish: cells with equal (i + 2j + 3k) mod 7 share no residual entry
(every offset of 1-norm 1 or 2 has i + 2j + 3k in +-1..+-6), so they can move independently."""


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


# --------------------------------------------------------------------------------------------
# Scalars, reductions, vector updates
# --------------------------------------------------------------------------------------------


@wp.kernel
def reset_scalars(scalars: wp.array(dtype=wp.float64), iterations: wp.array(dtype=wp.int32)):
    """Zeroes all reduction slots and the iteration counter (launch with dim=1)."""
    for s in range(SCALAR_COUNT):
        scalars[s] = wp.float64(0.0)
    iterations[0] = 0


@wp.kernel
def zero_slot(scalars: wp.array(dtype=wp.float64), slot: int):
    scalars[slot] = wp.float64(0.0)


@wp.kernel
def masked_copy_sum(
    src: wp.array(dtype=float),
    mask: wp.array(dtype=float),
    dst: wp.array(dtype=float),
    scalars: wp.array(dtype=wp.float64),
    n: int,
    blocks: int,
):
    """dst = mask * src; accumulates sum(dst) into S_BSUM and sum(mask) into S_COUNT."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    acc = wp.float64(0.0)
    cnt = wp.float64(0.0)
    for c in range(gs[0], n, gs[1]):
        m = mask[c]
        v = m * src[c]
        dst[c] = v
        acc += wp.float64(v)
        cnt += wp.float64(m)
    block_sum(scalars, S_BSUM, acc)
    block_sum(scalars, S_COUNT, cnt)


@wp.kernel
def masked_sum(
    a: wp.array(dtype=float),
    mask: wp.array(dtype=float),
    scalars: wp.array(dtype=wp.float64),
    slot: int,
    n: int,
    blocks: int,
):
    """scalars[slot] += sum over active cells of a."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    acc = wp.float64(0.0)
    for c in range(gs[0], n, gs[1]):
        acc += wp.float64(mask[c] * a[c])
    block_sum(scalars, slot, acc)


@wp.kernel
def subtract_mean_norm(
    a: wp.array(dtype=float),
    mask: wp.array(dtype=float),
    scalars: wp.array(dtype=wp.float64),
    sum_slot: int,
    remove: int,
    norm_slot: int,
    n: int,
    blocks: int,
):
    """a = mask * (a - mean) with mean = scalars[sum_slot] / scalars[S_COUNT] when ``remove`` is
    set (else mean = 0); accumulates ||a||^2 into scalars[norm_slot] when norm_slot >= 0."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    mean = float(0.0)
    if remove != 0:
        cnt = scalars[S_COUNT]
        if cnt > wp.float64(0.0):
            mean = wp.float32(scalars[sum_slot] / cnt)
    acc = wp.float64(0.0)
    for c in range(gs[0], n, gs[1]):
        v = mask[c] * (a[c] - mean)
        a[c] = v
        acc += wp.float64(v) * wp.float64(v)
    if norm_slot >= 0:
        block_sum(scalars, norm_slot, acc)


@wp.kernel
def prepare_guess(
    x: wp.array(dtype=float),
    mask: wp.array(dtype=float),
    scalars: wp.array(dtype=wp.float64),
    n: int,
    blocks: int,
):
    """Warm start: x = 0 on inactive cells, and everywhere when the rhs is zero; accumulates
    sum(x) into S_XSUM (used for the mean removal of closed domains)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    keep = float(1.0)
    if scalars[S_BNORM] <= wp.float64(0.0):
        keep = 0.0
    acc = wp.float64(0.0)
    for c in range(gs[0], n, gs[1]):
        v = keep * mask[c] * x[c]
        # a NaN/inf warm start would poison the solve: restart from zero there
        if not wp.isfinite(v):
            v = 0.0
        x[c] = v
        acc += wp.float64(v)
    block_sum(scalars, S_XSUM, acc)


# capped at 48 registers (56 uncapped, 4 blocks an SM): 0.251 -> 0.217 ms at 256^3, 0.037 ->
# 0.034 ms at 128^3 on an H100 (docs/bench/h100_variants_2.txt); the CPU ignores the cap
@wp.kernel(cuda_max_registers=48)
def residual_norm(
    x: wp.array(dtype=float),
    xlo: wp.array(dtype=float),
    b: wp.array(dtype=float),
    diag: wp.array(dtype=wp.uint8),
    r: wp.array(dtype=float),
    nx: int,
    ny: int,
    nz: int,
    sh: wp.vec3i,
    inv_h2: wp.float64,
    scalars: wp.array(dtype=wp.float64),
    slot: int,
    store: int,
    n: int,
    blocks: int,
):
    """The true residual b - A x of the stored float32 x, evaluated in float64 (near convergence
    b and A x cancel to a few digits, which float32 arithmetic would swamp): ||b - A x||^2 is
    accumulated into scalars[slot]. The residual of the compensated solution x + x_lo (x_lo: the
    float32 rounding error of x, see ``update_solution``), ||b - A (x + x_lo)||^2, goes into
    S_RACC. ``store`` 1 writes r = b - A (x + x_lo), 2 writes r = b - A x (0 on inactive cells).
    A reduction (fluid/reduce.py)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    inv_h2_32 = wp.float32(inv_h2)
    acc = wp.float64(0.0)
    acc_c = wp.float64(0.0)
    for c in range(gs[0], n, gs[1]):
        # every load is issued before the activity test (the test would make the stencil's
        # loads wait for diag's): 0.45 -> 0.25 ms at 256^3 on an H100 (docs/bench/h100_variants_1.txt)
        ijk = _decode_fast(c, ny, nz, sh)
        dc = float(diag[c])
        s = _nsum64(x, c, ijk[0], ijk[1], ijk[2], nx, ny, nz)
        slo = _nsum(xlo, c, ijk[0], ijk[1], ijk[2], nx, ny, nz)
        d64 = wp.float64(dc)
        v = wp.float64(b[c]) - inv_h2 * (d64 * wp.float64(x[c]) - s)
        # A x_lo in float32: x_lo is the rounding error of x, so float32's relative error on
        # it is far below the residual (and its neighbours need no float64 loads)
        w = v - wp.float64(inv_h2_32 * (dc * xlo[c] - slo))
        on = dc > 0.0
        v = wp.where(on, v, wp.float64(0.0))
        w = wp.where(on, w, wp.float64(0.0))
        if store == 1:
            r[c] = wp.float32(w)
        elif store == 2:
            r[c] = wp.float32(v)
        acc += v * v
        acc_c += w * w
    block_sum(scalars, slot, acc)
    block_sum(scalars, S_RACC, acc_c)


@wp.kernel
def project_dot(
    z: wp.array(dtype=float),
    r: wp.array(dtype=float),
    mask: wp.array(dtype=float),
    scalars: wp.array(dtype=wp.float64),
    remove: int,
    n: int,
    blocks: int,
):
    """Closed domains: z = mask * (z - mean(z)) (the symmetric projection P M P onto mean-zero
    fields). Accumulates rho = r . z into S_RHO."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    mean = float(0.0)
    if remove != 0:
        cnt = scalars[S_COUNT]
        if cnt > wp.float64(0.0):
            mean = wp.float32(scalars[S_ZSUM] / cnt)
    acc = wp.float64(0.0)
    for c in range(gs[0], n, gs[1]):
        v = z[c]
        if remove != 0:
            v = mask[c] * (v - mean)
            z[c] = v
        acc += wp.float64(v) * wp.float64(r[c])
    block_sum(scalars, S_RHO, acc)


@wp.kernel
def update_direction(
    d: wp.array(dtype=float),
    z: wp.array(dtype=float),
    scalars: wp.array(dtype=wp.float64),
    iterations: wp.array(dtype=wp.int32),
):
    """d = z on the first iteration, else d = z + beta d with beta = rho / rho_old."""
    c = wp.tid()
    if iterations[0] == 0:
        d[c] = z[c]
    else:
        beta = float(0.0)
        rho_old = scalars[S_RHO_OLD]
        if rho_old != wp.float64(0.0):
            beta = wp.float32(scalars[S_RHO] / rho_old)
        d[c] = z[c] + beta * d[c]


@wp.kernel
def matvec_dot(
    d: wp.array(dtype=float),
    diag: wp.array(dtype=wp.uint8),
    nx: int,
    ny: int,
    nz: int,
    sh: wp.vec3i,
    inv_h2: float,
    scalars: wp.array(dtype=wp.float64),
    n: int,
    blocks: int,
):
    """Accumulates d . (A d) into S_DQ (A d itself is not stored: the CG residual is replaced by
    the true residual every iteration, so the recursive update r -= alpha A d is not needed).
    A reduction (fluid/reduce.py)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    acc = wp.float64(0.0)
    for c in range(gs[0], n, gs[1]):
        ijk = _decode_fast(c, ny, nz, sh)  # loads before the activity test, as residual_norm
        dc = float(diag[c])
        dd = d[c]
        v = inv_h2 * (dc * dd - _nsum(d, c, ijk[0], ijk[1], ijk[2], nx, ny, nz))
        acc += wp.where(dc > 0.0, wp.float64(v) * wp.float64(dd), wp.float64(0.0))
    block_sum(scalars, S_DQ, acc)


@wp.kernel
def update_solution(
    x: wp.array(dtype=float),
    xlo: wp.array(dtype=float),
    d: wp.array(dtype=float),
    scalars: wp.array(dtype=wp.float64),
):
    """x + x_lo += alpha d with alpha = rho / (d . A d), in float64: x gets the sum rounded to
    float32 and x_lo its rounding error (a compensated, double-float solution), so the CG iterate
    keeps converging below the float32 floor and x is always the nearest float32 to it."""
    c = wp.tid()
    alpha = wp.float64(0.0)
    dq = scalars[S_DQ]
    if dq > wp.float64(0.0):
        alpha = scalars[S_RHO] / dq
    v = wp.float64(x[c]) + wp.float64(xlo[c]) + alpha * wp.float64(d[c])
    hi = wp.float32(v)
    x[c] = hi
    xlo[c] = wp.float32(v - wp.float64(hi))


@wp.kernel
def update_condition(
    scalars: wp.array(dtype=wp.float64),
    iterations: wp.array(dtype=wp.int32),
    residual_out: wp.array(dtype=float),
    condition: wp.array(dtype=wp.int32),
    polish: wp.array(dtype=wp.int32),
    tolerance_sq: wp.float64,
    max_iterations: int,
    increment: int,
):
    """Device-side convergence test (launch with dim=1): counts the iteration, writes the relative
    true residual ||b - A x||_2 / ||b||_2 and sets ``condition`` to 1 while it is above the
    tolerance, the iteration budget is not spent and the residual has not stagnated (no 10%
    decrease in STALL_LIMIT iterations), nor reached the float32 floor (FLOOR_RATIO); ``polish`` is set to 1 when the
    loop ends with the residual still above the tolerance (see ``polish_colour``). Then rolls rho into
    rho_old and zeroes the per-iteration accumulators."""
    it = iterations[0] + increment
    iterations[0] = it
    bn = scalars[S_BNORM]
    rel2 = wp.float64(0.0)
    if bn > wp.float64(0.0):
        rel2 = scalars[S_RNORM] / bn
    residual_out[0] = wp.float32(wp.sqrt(rel2))
    if increment == 0:
        scalars[S_BEST] = rel2
        scalars[S_STALL] = wp.float64(0.0)
    elif rel2 < wp.float64(0.81) * scalars[S_BEST]:
        scalars[S_BEST] = rel2
        scalars[S_STALL] = wp.float64(0.0)
    else:
        scalars[S_STALL] = scalars[S_STALL] + wp.float64(1.0)
    go = int(0)
    # a NaN residual fails the comparison and stops the loop
    above = bn > wp.float64(0.0) and rel2 > tolerance_sq
    at_floor = scalars[S_RACC] <= wp.float64(FLOOR_RATIO * FLOOR_RATIO) * scalars[S_RNORM]
    if above and it < max_iterations and not at_floor:
        if scalars[S_STALL] < wp.float64(STALL_LIMIT):
            go = 1
    # the loop ends above the tolerance (stagnation at the float32 floor, or the budget): polish
    pol = int(0)
    if above and go == 0:
        pol = 1
    polish[0] = pol
    condition[0] = go
    scalars[S_RHO_OLD] = scalars[S_RHO]
    scalars[S_RHO] = wp.float64(0.0)
    scalars[S_DQ] = wp.float64(0.0)
    scalars[S_RNORM] = wp.float64(0.0)
    scalars[S_RACC] = wp.float64(0.0)
    scalars[S_ZSUM] = wp.float64(0.0)


@wp.kernel
def finalize_residual(scalars: wp.array(dtype=wp.float64), residual_out: wp.array(dtype=float)):
    """residual = ||b - A x|| / ||b|| from the last true-residual accumulation; 0 for a zero rhs."""
    bn = scalars[S_BNORM]
    rel2 = wp.float64(0.0)
    if bn > wp.float64(0.0):
        rel2 = scalars[S_RNORM] / bn
    residual_out[0] = wp.float32(wp.sqrt(rel2))


@wp.kernel
def polish_colour(
    x: wp.array(dtype=float),
    r: wp.array(dtype=float),
    diag: wp.array(dtype=wp.uint8),
    nx: int,
    ny: int,
    nz: int,
    n7: int,
    open_lo: wp.vec3i,
    open_hi: wp.vec3i,
    inv_h2: wp.float64,
    colour: int,
):
    """Rounding polish of the float32 solution, one colour ((i + 2j + 3k) mod 7 == colour).

    Near the float32 floor ||b - A x|| is set by how x is rounded, not by the CG error: the
    correctly rounded exact solution of the 256^3 Poisson problem of sim/bench.py has a relative
    residual of 1.15e-5. Rounding is a choice: each cell moves to the float32 value nearest the
    one that minimises ||r||^2 = ||b - A x||^2 over x_c alone, delta = (A r)_c / ||A e_c||^2,
    and keeps the move when it lowers ||r||^2 (evaluated exactly in float64). This is coordinate
    descent on the discrete float32 lattice; it shapes the rounding error towards the smooth
    modes, which A damps, and lowers the floor by 10-20 %. r = b - A x must be current on entry;
    it is updated at the cell and its fluid neighbours (no two cells of a colour share one).
    Launched over nx * ny * ceil(nz / 7) threads."""
    t = wp.tid()
    row = t // n7
    kk = t - row * n7
    i = row // ny
    j = row - i * ny
    # k with (i + 2j + 3k) = colour (mod 7): 3^-1 = 5 (mod 7)
    k0 = (5 * (colour - i - 2 * j)) % 7
    if k0 < 0:
        k0 += 7
    k = k0 + 7 * kk
    if k >= nz:
        return
    c = (i * ny + j) * nz + k
    dc = wp.float64(float(diag[c]))
    if dc <= wp.float64(0.0):
        return
    # fluid neighbours: the faces of n_c that are not open domain faces
    nf = dc
    if i == 0 and open_lo[0] != 0:
        nf -= wp.float64(1.0)
    if i == nx - 1 and open_hi[0] != 0:
        nf -= wp.float64(1.0)
    if j == 0 and open_lo[1] != 0:
        nf -= wp.float64(1.0)
    if j == ny - 1 and open_hi[1] != 0:
        nf -= wp.float64(1.0)
    if k == 0 and open_lo[2] != 0:
        nf -= wp.float64(1.0)
    if k == nz - 1 and open_hi[2] != 0:
        nf -= wp.float64(1.0)
    rc = wp.float64(r[c])
    g = inv_h2 * (dc * rc - _nsum64(r, c, i, j, k, nx, ny, nz))  # (A r)_c = A e_c . r
    a = inv_h2 * inv_h2 * (dc * dc + nf)  # ||A e_c||^2
    if a <= wp.float64(0.0):
        return
    xc = x[c]
    xn = wp.float32(wp.float64(xc) + g / a)
    dl = wp.float64(xn) - wp.float64(xc)
    if dl == wp.float64(0.0) or not (dl * (dl * a - wp.float64(2.0) * g) < wp.float64(0.0)):
        return
    x[c] = xn
    s = dl * inv_h2
    r[c] = wp.float32(rc - dc * s)
    sj = nz
    si = ny * nz
    if i > 0:
        if diag[c - si] > wp.uint8(0):
            r[c - si] = wp.float32(wp.float64(r[c - si]) + s)
    if i < nx - 1:
        if diag[c + si] > wp.uint8(0):
            r[c + si] = wp.float32(wp.float64(r[c + si]) + s)
    if j > 0:
        if diag[c - sj] > wp.uint8(0):
            r[c - sj] = wp.float32(wp.float64(r[c - sj]) + s)
    if j < ny - 1:
        if diag[c + sj] > wp.uint8(0):
            r[c + sj] = wp.float32(wp.float64(r[c + sj]) + s)
    if k > 0:
        if diag[c - 1] > wp.uint8(0):
            r[c - 1] = wp.float32(wp.float64(r[c - 1]) + s)
    if k < nz - 1:
        if diag[c + 1] > wp.uint8(0):
            r[c + 1] = wp.float32(wp.float64(r[c + 1]) + s)


# --------------------------------------------------------------------------------------------
# Multigrid V-cycle
# --------------------------------------------------------------------------------------------


@wp.func
def _first_red(b: wp.array(dtype=float), diag: wp.array(dtype=wp.uint8), n: int, on: bool, h2: float) -> float:
    """The value the first red half sweep gives red cell n: h^2 b / n_c, 0 if inactive or if
    ``on`` is false (n outside the grid: cell n is then any valid cell, loaded and dropped)."""
    dn = float(diag[n])
    v = h2 * b[n] / wp.max(dn, 1.0)
    return wp.where(on and dn > 0.0, v, 0.0)


# ------------------------------------------------------------------------------------------------
# multigrid: one cell of each operation. A level's arrays may be a slice of longer buffers that
# hold several levels (``vcycle_small``): ``o`` is the level's first element there (0 for arrays
# of their own), and c the cell's index within the level.

@wp.func
def _red_of_pair(t: int, ny: int, half_nz: int, sh: wp.vec3i) -> wp.vec3i:
    """(i, j, k) of the red cell ((i+j+k) even) of thread t of a launch over nx * ny * ceil(nz/2)
    threads, one per pair of cells (i, j, 2kk) and (i, j, 2kk + 1) along k; the black cell of the
    pair is k ^ 1. At the end of an odd k axis one of the two is k = nz (no cell). Shifts and masks
    when ``sh`` has them (``_decode_fast``)."""
    i = int(0)
    j = int(0)
    kk = int(0)
    if sh[0] >= 0:
        row = t >> sh[2]
        i = row >> sh[1]
        j = row & (ny - 1)
        kk = t & (half_nz - 1)
    else:
        row = t // half_nz
        i = row // ny
        j = row - i * ny
        kk = t - row * half_nz
    return wp.vec3i(i, j, 2 * kk + ((i + j) & 1))


@wp.func
def _smooth_first_cell(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=wp.uint8),
                       o: int, t: int, nx: int, ny: int, nz: int, half_nz: int, sh: wp.vec3i, h2: float):
    """``smooth_first`` for thread t (one red-black pair of cells along k, ``_red_of_pair``) of the level
    at offset o: the red cell gets h^2 b / n_c, the black cell (h^2 b + the sum of its six red
    neighbours' new values) / n_c, those computed from their b and n_c (``_first_red``)."""
    p = _red_of_pair(t, ny, half_nz, sh)
    i = p[0]
    j = p[1]
    row = o + (i * ny + j) * nz
    if p[2] < nz:
        x[row + p[2]] = _first_red(b, diag, row + p[2], True, h2)
    k = p[2] ^ 1
    if k < nz:
        g = row + k
        si = ny * nz
        # loads before the activity test (see residual_norm)
        dc = float(diag[g])
        bc = h2 * b[g]
        s = (((((_first_red(b, diag, wp.where(i > 0, g - si, g), i > 0, h2)
                 + _first_red(b, diag, wp.where(i < nx - 1, g + si, g), i < nx - 1, h2))
                + _first_red(b, diag, wp.where(j > 0, g - nz, g), j > 0, h2))
               + _first_red(b, diag, wp.where(j < ny - 1, g + nz, g), j < ny - 1, h2))
              + _first_red(b, diag, wp.where(k > 0, g - 1, g), k > 0, h2))
             + _first_red(b, diag, wp.where(k < nz - 1, g + 1, g), k < nz - 1, h2))
        x[g] = wp.where(dc > 0.0, (bc + s) / wp.max(dc, 1.0), 0.0)


@wp.func
def _smooth_colour_cell(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=wp.uint8),
                        o: int, t: int, nx: int, ny: int, nz: int, half_nz: int, sh: wp.vec3i, h2: float,
                        colour: int):
    """``smooth_colour`` for thread t (one cell of the colour) of the level at offset o."""
    p = _red_of_pair(t, ny, half_nz, sh)
    i = p[0]
    j = p[1]
    k = p[2] ^ colour
    if k < nz:
        g = o + (i * ny + j) * nz + k
        dc = float(diag[g])
        # loads before the activity test (see residual_norm); an inactive cell computes and drops it
        val = (h2 * b[g] + _nsum(x, g, i, j, k, nx, ny, nz)) / wp.max(dc, 1.0)
        if dc > 0.0:
            x[g] = val


@wp.func
def _residual_cell(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=wp.uint8),
                   r: wp.array(dtype=float), o: int, t: int, nx: int, ny: int, nz: int, half_nz: int,
                   sh: wp.vec3i, inv_h2: float):
    """``residual`` for thread t (one red-black pair of cells along k, ``_red_of_pair``) of the level at
    offset o: the red cell's b - A x, and 0 for the black one."""
    p = _red_of_pair(t, ny, half_nz, sh)
    i = p[0]
    j = p[1]
    k = p[2]
    row = o + (i * ny + j) * nz
    if k < nz:
        g = row + k
        dc = float(diag[g])  # loads before the activity test (see residual_norm)
        v = b[g] - inv_h2 * (dc * x[g] - _nsum(x, g, i, j, k, nx, ny, nz))
        r[g] = wp.where(dc > 0.0, v, 0.0)
    if (k ^ 1) < nz:
        r[row + (k ^ 1)] = 0.0


@wp.func
def _fold_weight(d: int, f: int, nf: int, fold_lo: float, fold_hi: float) -> float:
    """Weight of fine cell f = 2I + d (d in -1..2) in coarse cell I along one axis, with the
    coarse ghost cell beyond a domain face folded back onto the first/last coarse cell."""
    w = 0.25
    if d == 0 or d == 1:
        w = 0.75
    if f == 0 and d == 0:
        w += 0.25 * fold_lo
    if f == nf - 1 and d == 1:
        w += 0.25 * fold_hi
    return w


@wp.func
def _restrict_cell(r_f: wp.array(dtype=float), o_f: int, diag_c: wp.array(dtype=wp.uint8), b_c: wp.array(dtype=float),
                   o_c: int, c: int, fx: int, fy: int, fz: int, cy: int, cz: int, sh_c: wp.vec3i,
                   fold_lo: wp.vec3, fold_hi: wp.vec3):
    """``restrict_residual`` at coarse cell c (fine level at offset o_f, coarse at o_c)."""
    ijk = _decode_fast(c, cy, cz, sh_c)  # loads before the activity test (see residual_norm)
    on = diag_c[o_c + c] != wp.uint8(0)
    s = float(0.0)
    for di in range(4):
        fi = 2 * ijk[0] + di - 1
        if fi >= 0 and fi < fx:
            wi = _fold_weight(di - 1, fi, fx, fold_lo[0], fold_hi[0])
            for dj in range(4):
                fj = 2 * ijk[1] + dj - 1
                if fj >= 0 and fj < fy:
                    wj = _fold_weight(dj - 1, fj, fy, fold_lo[1], fold_hi[1])
                    base = o_f + (fi * fy + fj) * fz
                    # only the red fine cells ((fi + fj + fk) even) carry a residual (``residual``):
                    # of fk = 2K - 1 .. 2K + 2 the two of the parity of fi + fj
                    odd = (fi + fj) & 1
                    for q in range(2):
                        dk = 2 * q + 1 - odd
                        fk = 2 * ijk[2] + dk - 1
                        if fk >= 0 and fk < fz:
                            wk = _fold_weight(dk - 1, fk, fz, fold_lo[2], fold_hi[2])
                            s += wi * wj * wk * r_f[base + fk]
    b_c[o_c + c] = wp.where(on, 0.125 * s, 0.0)


@wp.func
def _prolong_axis(f: int, nc: int, side: int, fold_lo: float, fold_hi: float) -> wp.vec2:
    """(coarse index, weight) of slot ``side`` (0: parent, 1: the other neighbour) of fine cell f
    along one axis. A neighbour beyond a domain face is a ghost: folded onto the parent with
    the ghost's sign (+1 wall: mirror, -1 open: odd mirror about the Dirichlet face); weight 0
    if out of range otherwise."""
    p = f // 2
    if side == 0:
        return wp.vec2(float(p), 0.75)
    o = p + 2 * (f - 2 * p) - 1  # p-1 for even f, p+1 for odd f
    if o < 0:
        return wp.vec2(float(p), 0.25 * fold_lo)
    if o >= nc:
        return wp.vec2(float(p), 0.25 * fold_hi)
    return wp.vec2(float(o), 0.25)


@wp.func
def _prolong_cell(x_c: wp.array(dtype=float), o_c: int, diag_f: wp.array(dtype=wp.uint8), x_f: wp.array(dtype=float),
                  o_f: int, t: int, fy: int, fz: int, half_fz: int, sh_f: wp.vec3i, cx: int, cy: int, cz: int,
                  fold_lo: wp.vec3, fold_hi: wp.vec3):
    """``prolong_add`` for thread t (the red cell of one red-black pair along k, ``_red_of_pair``) of the
    fine level at offset o_f (coarse level at offset o_c)."""
    ijk = _red_of_pair(t, fy, half_fz, sh_f)
    if ijk[2] >= fz:
        return
    g = o_f + (ijk[0] * fy + ijk[1]) * fz + ijk[2]
    on = diag_f[g] != wp.uint8(0)  # loads before the activity test (see residual_norm)
    xf = x_f[g]
    s = float(0.0)
    for a in range(2):
        ai = _prolong_axis(ijk[0], cx, a, fold_lo[0], fold_hi[0])
        ci = int(ai[0])
        for bb in range(2):
            aj = _prolong_axis(ijk[1], cy, bb, fold_lo[1], fold_hi[1])
            base = o_c + (ci * cy + int(aj[0])) * cz
            for q in range(2):
                ak = _prolong_axis(ijk[2], cz, q, fold_lo[2], fold_hi[2])
                s += ai[1] * aj[1] * ak[1] * x_c[base + int(ak[0])]
    if on:
        x_f[g] = xf + s


# ------------------------------------------------------------------------------------------------
# multigrid kernels: one launch per operation and level

@wp.kernel
def smooth_first(
    x: wp.array(dtype=float),
    b: wp.array(dtype=float),
    diag: wp.array(dtype=wp.uint8),
    nx: int,
    ny: int,
    nz: int,
    half_nz: int,
    sh: wp.vec3i,
    h2: float,
):
    """The first red-black sweep from x = 0 in one launch: red cells ((i+j+k) even) get
    h^2 b / n_c (their neighbours are all zero), black cells (h^2 b + sum of their red
    neighbours' new values) / n_c, computed from those neighbours' b and n_c. Equals the two
    half sweeps it replaces; writes every cell (0 off the active ones). Launched over
    nx * ny * ceil(nz/2) threads, one per red-black pair along k (the red cell costs one division,
    so a thread per cell would leave half the threads idle beside the black ones)."""
    _smooth_first_cell(x, b, diag, 0, wp.tid(), nx, ny, nz, half_nz, sh, h2)


@wp.kernel
def first_red(
    x: wp.array(dtype=float),
    b: wp.array(dtype=float),
    diag: wp.array(dtype=wp.uint8),
    nz: int,
    ny: int,
    half_nz: int,
    sh: wp.vec3i,
    h2: float,
):
    """The first red half sweep from x = 0 on its own: red cells get h^2 b / n_c (0 if
    inactive), black cells 0; a black ``smooth_colour`` half sweep after it gives bit for bit what
    ``smooth_first`` gives (the same values summed in the same order), in two light passes
    instead of one that computes each black cell's six red neighbours again. One thread per
    red-black pair along k, launched over nx * ny * ceil(nz/2) threads."""
    p = _red_of_pair(wp.tid(), ny, half_nz, sh)
    row = (p[0] * ny + p[1]) * nz
    if p[2] < nz:
        x[row + p[2]] = _first_red(b, diag, row + p[2], True, h2)
    k = p[2] ^ 1
    if k < nz:
        x[row + k] = 0.0


@wp.kernel
def smooth_colour(
    x: wp.array(dtype=float),
    b: wp.array(dtype=float),
    diag: wp.array(dtype=wp.uint8),
    nx: int,
    ny: int,
    nz: int,
    half_nz: int,
    sh: wp.vec3i,
    h2: float,
    colour: int,
):
    """One red-black Gauss-Seidel half sweep over the cells with (i+j+k) % 2 == colour.
    Launched over nx * ny * ceil(nz/2) threads; each thread owns one cell of that colour."""
    _smooth_colour_cell(x, b, diag, 0, wp.tid(), nx, ny, nz, half_nz, sh, h2, colour)


@wp.kernel
def residual(
    x: wp.array(dtype=float),
    b: wp.array(dtype=float),
    diag: wp.array(dtype=wp.uint8),
    r: wp.array(dtype=float),
    nx: int,
    ny: int,
    nz: int,
    half_nz: int,
    sh: wp.vec3i,
    inv_h2: float,
):
    """r = b - A x on active red cells ((i+j+k) even), 0 elsewhere, in float32 (multigrid
    levels), for an x whose last half sweep was black: a black cell's equation then holds (its
    value was just solved for from its red neighbours, which have not changed since), so its
    residual is zero up to rounding and is written as 0. Launched over nx * ny * ceil(nz/2)
    threads, one per red-black pair along k; the restriction reads the red cells only."""
    _residual_cell(x, b, diag, r, 0, wp.tid(), nx, ny, nz, half_nz, sh, inv_h2)


# capped at 80 registers (128 uncapped): 0.206 -> 0.175 ms for the 256^3 -> 128^3 restriction on an
# H100 (64 and 96 were slower; docs/bench/h100_variants_4.txt); the CPU ignores the cap
@wp.kernel(cuda_max_registers=80)
def restrict_residual(
    r_f: wp.array(dtype=float),
    diag_c: wp.array(dtype=wp.uint8),
    b_c: wp.array(dtype=float),
    fx: int,
    fy: int,
    fz: int,
    cy: int,
    cz: int,
    sh_c: wp.vec3i,
    fold_lo: wp.vec3,
    fold_hi: wp.vec3,
):
    """b_c = R r_f with R = P^T / 8, the exact transpose of ``prolong_add``: coarse cell I
    gathers fine cells 2I-1 .. 2I+2 per axis with weights 1/4, 3/4, 3/4, 1/4 (McAdams et al.
    2010, sec. 4), plus the folded ghost weights at domain faces. r_f is zero off the fine active
    red cells (``residual``), so only the 32 red cells of the 64 are read; inactive coarse cells
    get 0."""
    _restrict_cell(r_f, 0, diag_c, b_c, 0, wp.tid(), fx, fy, fz, cy, cz, sh_c, fold_lo, fold_hi)


@wp.kernel
def prolong_add(
    x_c: wp.array(dtype=float),
    diag_f: wp.array(dtype=wp.uint8),
    x_f: wp.array(dtype=float),
    fy: int,
    fz: int,
    half_fz: int,
    sh_f: wp.vec3i,
    cx: int,
    cy: int,
    cz: int,
    fold_lo: wp.vec3,
    fold_hi: wp.vec3,
):
    """x_f += P x_c on the active red fine cells ((i+j+k) even): trilinear interpolation between
    the 2x2x2 nearest coarse cell centres (weights 3/4 for the parent, 1/4 for the other side, per
    axis). x_c is zero on inactive coarse cells; ghost coarse cells beyond a domain face are folded
    back (see ``_prolong_axis``). The black cells are left alone because the post-smoothing that
    follows starts with a black half sweep, which gives every black cell a value computed from
    its red neighbours and b only: the correction a black cell would get is overwritten unread,
    so skipping it changes no bit. Launched over nx * ny * ceil(nz/2) threads, one per red cell."""
    _prolong_cell(x_c, 0, diag_f, x_f, 0, wp.tid(), fy, fz, half_fz, sh_f, cx, cy, cz, fold_lo, fold_hi)


# ------------------------------------------------------------------------------------------------
# the small levels of the V-cycle in one launch

@wp.func_native("WP_TILE_SYNC();")
def _block_sync():
    """A barrier of the block's threads (``__syncthreads`` on CUDA; on the CPU a no-op for a
    one-lane block, Warp's fiber barrier where ``wp.config.enable_cpu_blocks`` runs wider ones)."""
    ...


# columns of the ``meta`` table of vcycle_small, one row per level
M_OFFSET = wp.constant(0)
M_NX = wp.constant(1)
M_NY = wp.constant(2)
M_NZ = wp.constant(3)
M_HALF_NZ = wp.constant(4)
M_SH0 = wp.constant(5)
M_SH1 = wp.constant(6)
M_SH2 = wp.constant(7)
META_COLUMNS = 8


@wp.func
def _smooth_half_all(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=wp.uint8),
                     meta: wp.array2d(dtype=int), h2s: wp.array(dtype=float), lvl: int, colour: int,
                     lane: int, bd: int):
    """One half sweep of level ``lvl`` shared out over the block's threads, then a block barrier."""
    o = meta[lvl, M_OFFSET]
    nx = meta[lvl, M_NX]
    ny = meta[lvl, M_NY]
    nz = meta[lvl, M_NZ]
    hz = meta[lvl, M_HALF_NZ]
    sh = wp.vec3i(meta[lvl, M_SH0], meta[lvl, M_SH1], meta[lvl, M_SH2])
    for t in range(lane, nx * ny * hz, bd):
        _smooth_colour_cell(x, b, diag, o, t, nx, ny, nz, hz, sh, h2s[lvl], colour)
    _block_sync()


@wp.kernel
def vcycle_small(
    x: wp.array(dtype=float),
    b: wp.array(dtype=float),
    r: wp.array(dtype=float),
    diag: wp.array(dtype=wp.uint8),
    meta: wp.array2d(dtype=int),
    h2s: wp.array(dtype=float),
    inv_h2s: wp.array(dtype=float),
    levels: int,
    sweeps: int,
    coarse_pairs: int,
    fold_lo: wp.vec3,
    fold_hi: wp.vec3,
):
    """The V-cycle below (and including) a level of a few thousand cells, in one block: the
    same operations in the same order as the per-level launches of ``PressureSolver._vcycle``
    (pre-smoothing, residual, restriction down to the coarsest level, its symmetric sweeps, then
    prolongation and post-smoothing back up), each shared out over the block's threads and
    followed by a block barrier. x, b, r and diag hold the ``levels`` levels one after another
    (``meta``: offset and shape of each, finest first; ``h2s``: h^2 of each [m^2]); b of the first
    must be set. ``inv_h2s``: 1/h^2 of each [1/m^2], rounded from float64 on the host as the per-level
``residual`` launch gets it. On a GPU this is one launch instead of about ten per level, each of which would
    cost more than the work it does; on the CPU the block is one lane doing it all in order."""
    blk, lane = wp.tid()
    bd = wp.block_dim()
    last = levels - 1
    for lvl in range(last):
        o = meta[lvl, M_OFFSET]
        nx = meta[lvl, M_NX]
        ny = meta[lvl, M_NY]
        nz = meta[lvl, M_NZ]
        hz = meta[lvl, M_HALF_NZ]
        sh = wp.vec3i(meta[lvl, M_SH0], meta[lvl, M_SH1], meta[lvl, M_SH2])
        h2 = h2s[lvl]
        for t in range(lane, nx * ny * hz, bd):
            _smooth_first_cell(x, b, diag, o, t, nx, ny, nz, hz, sh, h2)
        _block_sync()
        for _s in range(sweeps - 1):
            _smooth_half_all(x, b, diag, meta, h2s, lvl, 0, lane, bd)
            _smooth_half_all(x, b, diag, meta, h2s, lvl, 1, lane, bd)
        for t in range(lane, nx * ny * hz, bd):
            _residual_cell(x, b, diag, r, o, t, nx, ny, nz, hz, sh, inv_h2s[lvl])
        _block_sync()
        oc = meta[lvl + 1, M_OFFSET]
        cy = meta[lvl + 1, M_NY]
        cz = meta[lvl + 1, M_NZ]
        shc = wp.vec3i(meta[lvl + 1, M_SH0], meta[lvl + 1, M_SH1], meta[lvl + 1, M_SH2])
        for c in range(lane, meta[lvl + 1, M_NX] * cy * cz, bd):
            _restrict_cell(r, o, diag, b, oc, c, nx, ny, nz, cy, cz, shc, fold_lo, fold_hi)
        _block_sync()
    # coarsest level: symmetric Gauss-Seidel, forward (red, black) then backward (black, red)
    o = meta[last, M_OFFSET]
    nx = meta[last, M_NX]
    ny = meta[last, M_NY]
    nz = meta[last, M_NZ]
    hz = meta[last, M_HALF_NZ]
    sh = wp.vec3i(meta[last, M_SH0], meta[last, M_SH1], meta[last, M_SH2])
    for t in range(lane, nx * ny * hz, bd):
        _smooth_first_cell(x, b, diag, o, t, nx, ny, nz, hz, sh, h2s[last])
    _block_sync()
    for _s in range(coarse_pairs - 1):
        _smooth_half_all(x, b, diag, meta, h2s, last, 0, lane, bd)
        _smooth_half_all(x, b, diag, meta, h2s, last, 1, lane, bd)
    for _s in range(coarse_pairs):
        _smooth_half_all(x, b, diag, meta, h2s, last, 1, lane, bd)
        _smooth_half_all(x, b, diag, meta, h2s, last, 0, lane, bd)
    for up in range(last):
        lvl = last - 1 - up
        o = meta[lvl, M_OFFSET]
        ny = meta[lvl, M_NY]
        nz = meta[lvl, M_NZ]
        hz = meta[lvl, M_HALF_NZ]
        sh = wp.vec3i(meta[lvl, M_SH0], meta[lvl, M_SH1], meta[lvl, M_SH2])
        oc = meta[lvl + 1, M_OFFSET]
        for t in range(lane, meta[lvl, M_NX] * ny * hz, bd):
            _prolong_cell(x, oc, diag, x, o, t, ny, nz, hz, sh, meta[lvl + 1, M_NX], meta[lvl + 1, M_NY],
                          meta[lvl + 1, M_NZ], fold_lo, fold_hi)
        _block_sync()
        for _s in range(sweeps):
            _smooth_half_all(x, b, diag, meta, h2s, lvl, 1, lane, bd)
            _smooth_half_all(x, b, diag, meta, h2s, lvl, 0, lane, bd)
