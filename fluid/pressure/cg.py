"""The conjugate-gradient half of the MGPCG pressure solver: its reductions, updates, convergence test
and rounding polish.

Reductions accumulate in float64 into a small ``scalars`` array (slot indices below): tiled
launches with a grid-stride loop and one atomic add per block (fluid/reduce.py), so a reduction
keeps the GPU's memory system as busy as a plain stencil does.
"""
from __future__ import annotations

import warp as wp
from fluid.pressure.stencil import _decode_fast, _nsum, _nsum64
from fluid.reduce import block_sum, grid_stride

wp.set_module_options({"enable_backward": False})


# Slots of the float64 ``scalars`` array shared by the kernels and fluid/pressure/solver.py.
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


# capped at 48 registers (the fastest cap measured: more warps in flight; docs/performance.md);
# the CPU ignores the cap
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
        # loads wait for diag's)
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
    correctly rounded exact solution of the 256^3 Poisson problem of the benchmark has a relative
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
