"""The multigrid V-cycle of the MGPCG pressure solver (McAdams, Sifakis & Teran 2010): red-black
Gauss-Seidel smoothing, residual, restriction and prolongation, one cell of each operation as a
function and one launch per operation and level as a kernel, and the small levels of the V-cycle
in one launch of one block (``vcycle_small``). A level's arrays may be a slice of longer buffers
that hold several levels (``vcycle_small``): ``o`` is the level's first element there (0 for
arrays of their own), and c the cell's index within the level. Flat indexing as in
``fluid/pressure/stencil.py``.
"""
from __future__ import annotations

import warp as wp
from fluid.pressure.stencil import _decode_fast, _nsum

wp.set_module_options({"enable_backward": False})


@wp.func
def _first_red(b: wp.array(dtype=float), diag: wp.array(dtype=wp.uint8), n: int, on: bool, h2: float) -> float:
    """The value the first red half sweep gives red cell n: h^2 b / n_c, 0 if inactive or if
    ``on`` is false (n outside the grid: cell n is then any valid cell, loaded and dropped)."""
    dn = float(diag[n])
    v = h2 * b[n] / wp.max(dn, 1.0)
    return wp.where(on and dn > 0.0, v, 0.0)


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


# capped at 80 registers (the fastest cap measured; 64 and 96 were slower; docs/performance.md);
# the CPU ignores the cap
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
