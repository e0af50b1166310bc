"""Warp kernels of the fluid solver (everything except the pressure solve).

Conventions:
* Grids are ``wp.array3d`` in (i, j, k) order. Kernels are launched flat (``dim = size``) and
  decode (i, j, k) from the thread id with k fastest (the memory order), which coalesces on CUDA.
  Reductions (sums, maxima) are tiled grid-stride launches with one atomic per block
  (fluid/reduce.py, ``launch_reduce``): their last two arguments are ``n`` and ``blocks``.
* Positions inside kernels are continuous *cell-index coordinates*: world position =
  origin + p * dx, so cell (i, j, k) has its centre at p = (i + 0.5, j + 0.5, k + 0.5) and the
  u face (i, j, k) sits at p = (i, j + 0.5, k + 0.5).
* ``solid > 0.5`` marks a solid cell. Velocities are in m/s; ``dtdx = dt / dx`` converts them
  to cells per substep.
* ``open_lo`` / ``open_hi`` hold 1 for an open and 0 for a wall domain face on the low / high
  side of each axis.
"""
import warp as wp

from fluid.reduce import block_max, block_sum, grid_stride

STEFAN_BOLTZMANN = 5.670374419e-8  # [W/(m^2 K^4)]


# ------------------------------------------------------------------------------------------------
# index helpers

@wp.func
def decode(tid: int, sy: int, sz: int) -> wp.vec3i:
    """(i, j, k) of flat thread ``tid`` in an array of shape (*, sy, sz)."""
    k = tid % sz
    t = tid // sz
    return wp.vec3i(t // sy, t % sy, k)


@wp.func
def axis_unit(comp: int) -> wp.vec3i:
    if comp == 0:
        return wp.vec3i(1, 0, 0)
    if comp == 1:
        return wp.vec3i(0, 1, 0)
    return wp.vec3i(0, 0, 1)


@wp.func
def face_offset(comp: int) -> wp.vec3:
    """Position of face (0, 0, 0) of component ``comp`` in cell-index coordinates."""
    if comp == 0:
        return wp.vec3(0.0, 0.5, 0.5)
    if comp == 1:
        return wp.vec3(0.5, 0.0, 0.5)
    return wp.vec3(0.5, 0.5, 0.0)


@wp.func
def component(v: wp.vec3i, comp: int) -> int:
    """v[comp] by selects: a runtime index into a vector would put the vector in local memory on
    CUDA (the face kernels get ``comp`` as an argument)."""
    return wp.where(comp == 0, v[0], wp.where(comp == 1, v[1], v[2]))


@wp.func
def component_f(v: wp.vec3, comp: int) -> float:
    """v[comp] by selects (see ``component``)."""
    return wp.where(comp == 0, v[0], wp.where(comp == 1, v[1], v[2]))


@wp.func
def cells_along(f: wp.array3d(dtype=float), comp: int) -> int:
    """f.shape[comp] by selects (see ``component``)."""
    return component(wp.vec3i(f.shape[0], f.shape[1], f.shape[2]), comp)


@wp.func
def face_sides(c: wp.vec3i, comp: int, n: int):
    """The two cells beside face c of component ``comp`` (n cells along that axis): the low-side
    cell q = c - e_comp, and both sides clamped into the grid (qa: q, or c at a == 0; ca: c, or q
    at a == n), so that a kernel can load both before it tests which side exists."""
    q = c - axis_unit(comp)
    a = component(c, comp)
    return q, wp.where(a > 0, q, c), wp.where(a < n, c, q)


# ------------------------------------------------------------------------------------------------
# interpolation

@wp.func
def clamped_corner(f: wp.array3d(dtype=float), x: float, y: float, z: float):
    """The trilinear stencil of ``f`` at array-index coordinates (x, y, z), clamped to the array:
    its lowest corner (i, j, k) and the fractions toward the next cells."""
    sx = f.shape[0]
    sy = f.shape[1]
    sz = f.shape[2]
    x = wp.clamp(x, 0.0, float(sx - 1))
    y = wp.clamp(y, 0.0, float(sy - 1))
    z = wp.clamp(z, 0.0, float(sz - 1))
    i = wp.min(int(x), sx - 2)
    j = wp.min(int(y), sy - 2)
    k = wp.min(int(z), sz - 2)
    return wp.vec3i(i, j, k), wp.vec3(x - float(i), y - float(j), z - float(k))


@wp.func
def lerp_clamped(f: wp.array3d(dtype=float), x: float, y: float, z: float) -> float:
    """Trilinear value of ``f`` at array-index coordinates (x, y, z), clamped to the array."""
    corner, frac = clamped_corner(f, x, y, z)
    i = corner[0]
    j = corner[1]
    k = corner[2]
    fx = frac[0]
    fy = frac[1]
    fz = frac[2]
    c00 = wp.lerp(f[i, j, k], f[i + 1, j, k], fx)
    c10 = wp.lerp(f[i, j + 1, k], f[i + 1, j + 1, k], fx)
    c01 = wp.lerp(f[i, j, k + 1], f[i + 1, j, k + 1], fx)
    c11 = wp.lerp(f[i, j + 1, k + 1], f[i + 1, j + 1, k + 1], fx)
    return wp.lerp(wp.lerp(c00, c10, fy), wp.lerp(c01, c11, fy), fz)


@wp.func
def lerp_clamped_mm(f: wp.array3d(dtype=float), x: float, y: float, z: float) -> wp.vec3:
    """(value, min, max) of the trilinear stencil of ``f`` at (x, y, z) (MacCormack limiter)."""
    corner, frac = clamped_corner(f, x, y, z)
    i = corner[0]
    j = corner[1]
    k = corner[2]
    fx = frac[0]
    fy = frac[1]
    fz = frac[2]
    a = f[i, j, k]
    b = f[i + 1, j, k]
    c = f[i, j + 1, k]
    d = f[i + 1, j + 1, k]
    e = f[i, j, k + 1]
    g = f[i + 1, j, k + 1]
    h = f[i, j + 1, k + 1]
    m = f[i + 1, j + 1, k + 1]
    lo = wp.min(wp.min(wp.min(a, b), wp.min(c, d)), wp.min(wp.min(e, g), wp.min(h, m)))
    hi = wp.max(wp.max(wp.max(a, b), wp.max(c, d)), wp.max(wp.max(e, g), wp.max(h, m)))
    val = wp.lerp(wp.lerp(wp.lerp(a, b, fx), wp.lerp(c, d, fx), fy),
                  wp.lerp(wp.lerp(e, g, fx), wp.lerp(h, m, fx), fy), fz)
    return wp.vec3(val, lo, hi)


@wp.func
def sample_velocity(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                    p: wp.vec3) -> wp.vec3:
    """MAC velocity [m/s] at cell-index position ``p`` (constant extrapolation outside)."""
    return wp.vec3(lerp_clamped(u, p[0], p[1] - 0.5, p[2] - 0.5),
                   lerp_clamped(v, p[0] - 0.5, p[1], p[2] - 0.5),
                   lerp_clamped(w, p[0] - 0.5, p[1] - 0.5, p[2]))


@wp.func
def bilerp_xy(f: wp.array3d(dtype=float), x: float, y: float, k: int) -> float:
    """``lerp_clamped(f, x, y, k)`` for an integer k inside the array, the same value with half
    the loads: the z fraction is 0 (or 1 at the last layer), so its other four corners drop out."""
    sx = f.shape[0]
    sy = f.shape[1]
    x = wp.clamp(x, 0.0, float(sx - 1))
    y = wp.clamp(y, 0.0, float(sy - 1))
    i = wp.min(int(x), sx - 2)
    j = wp.min(int(y), sy - 2)
    fx = x - float(i)
    return wp.lerp(wp.lerp(f[i, j, k], f[i + 1, j, k], fx), wp.lerp(f[i, j + 1, k], f[i + 1, j + 1, k], fx),
                   y - float(j))


@wp.func
def bilerp_xz(f: wp.array3d(dtype=float), x: float, j: int, z: float) -> float:
    """``lerp_clamped(f, x, j, z)`` for an integer j inside the array (as ``bilerp_xy``)."""
    sx = f.shape[0]
    sz = f.shape[2]
    x = wp.clamp(x, 0.0, float(sx - 1))
    z = wp.clamp(z, 0.0, float(sz - 1))
    i = wp.min(int(x), sx - 2)
    k = wp.min(int(z), sz - 2)
    fx = x - float(i)
    return wp.lerp(wp.lerp(f[i, j, k], f[i + 1, j, k], fx), wp.lerp(f[i, j, k + 1], f[i + 1, j, k + 1], fx),
                   z - float(k))


@wp.func
def bilerp_yz(f: wp.array3d(dtype=float), i: int, y: float, z: float) -> float:
    """``lerp_clamped(f, i, y, z)`` for an integer i inside the array (as ``bilerp_xy``)."""
    sy = f.shape[1]
    sz = f.shape[2]
    y = wp.clamp(y, 0.0, float(sy - 1))
    z = wp.clamp(z, 0.0, float(sz - 1))
    j = wp.min(int(y), sy - 2)
    k = wp.min(int(z), sz - 2)
    fy = y - float(j)
    return wp.lerp(wp.lerp(f[i, j, k], f[i, j + 1, k], fy), wp.lerp(f[i, j, k + 1], f[i, j + 1, k + 1], fy),
                   z - float(k))


@wp.func
def cell_centre_velocity(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                         i: int, j: int, k: int) -> wp.vec3:
    """``sample_velocity`` at the centre of cell (i, j, k), the same value from 6 loads instead
    of 24: there every fraction but the own axis' 0.5 is 0, so the trilinear stencils reduce to
    the two faces of the cell per axis (lerp(a, b, 0) = a exactly: a*(1-t) + b*t)."""
    return wp.vec3(wp.lerp(u[i, j, k], u[i + 1, j, k], 0.5), wp.lerp(v[i, j, k], v[i, j + 1, k], 0.5),
                   wp.lerp(w[i, j, k], w[i, j, k + 1], 0.5))


@wp.func
def face_centre_velocity(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                         c: wp.vec3i, comp: int) -> wp.vec3:
    """``sample_velocity`` at face c of component ``comp``, the same value from 9 loads instead of
    24: the own component is the face's value, the other two are bilinear in a plane."""
    i = c[0]
    j = c[1]
    k = c[2]
    fi = float(i)
    fj = float(j)
    fk = float(k)
    if comp == 0:
        return wp.vec3(u[i, j, k], bilerp_xy(v, fi - 0.5, fj + 0.5, k), bilerp_xz(w, fi - 0.5, j, fk + 0.5))
    if comp == 1:
        return wp.vec3(bilerp_xy(u, fi + 0.5, fj - 0.5, k), v[i, j, k], bilerp_yz(w, i, fj - 0.5, fk + 0.5))
    return wp.vec3(bilerp_xz(u, fi + 0.5, j, fk - 0.5), bilerp_yz(v, i, fj + 0.5, fk - 0.5), w[i, j, k])


@wp.func
def ghost_index(c: int, n: int, open_lo: int, open_hi: int) -> int:
    """Cell index along one axis, clamped at a wall; -1 marks the ambient air beyond an open face."""
    if c < 0:
        if open_lo == 1:
            return -1
        return 0
    if c > n - 1:
        if open_hi == 1:
            return -1
        return n - 1
    return c


@wp.func
def stencil4(a: wp.array3d(dtype=wp.vec4), solid: wp.array3d(dtype=float), p: wp.vec3,
             open_lo: wp.vec3i, open_hi: wp.vec3i, ambient: wp.vec4, fallback: wp.vec4):
    """(value, min, max) of four cell-centred scalars, packed per cell in ``a`` (``pack4``), at
    cell-index position ``p`` (vec4 each).

    Trilinear over the fluid cells only: solid corners drop out and the weights are renormalised
    (the fields are extended into solids by their fluid neighbours, a Neumann condition), so the
    backtrace never picks up values from inside a solid. Beyond an open domain face the ghost
    cells hold ``ambient`` (inflow of ambient air); at a wall the last cell is repeated. Where
    every corner is solid, ``fallback`` is returned. The weights are computed once for all four,
    and a corner's four values are one 16-byte load.
    """
    nx = a.shape[0]
    ny = a.shape[1]
    nz = a.shape[2]
    gx = wp.clamp(p[0] - 0.5, -1.0, float(nx))
    gy = wp.clamp(p[1] - 0.5, -1.0, float(ny))
    gz = wp.clamp(p[2] - 0.5, -1.0, float(nz))
    i0 = int(wp.floor(gx))
    j0 = int(wp.floor(gy))
    k0 = int(wp.floor(gz))
    fx = gx - float(i0)
    fy = gy - float(j0)
    fz = gz - float(k0)
    acc = wp.vec4(0.0)
    wsum = float(0.0)
    lo = wp.vec4(1.0e30)
    hi = wp.vec4(-1.0e30)
    # branch-free over the corners: every load goes to a valid (clamped) cell and is issued
    # whatever the corner turns out to be, so the loads of all eight overlap; the corner's
    # kind (ambient ghost, solid, fluid) only selects afterwards what it contributes
    for corner in range(8):
        di = corner & 1
        dj = (corner >> 1) & 1
        dk = (corner >> 2) & 1
        wx = wp.where(di == 1, fx, 1.0 - fx)
        wy = wp.where(dj == 1, fy, 1.0 - fy)
        wz = wp.where(dk == 1, fz, 1.0 - fz)
        wgt = wx * wy * wz
        ci = ghost_index(i0 + di, nx, open_lo[0], open_hi[0])
        cj = ghost_index(j0 + dj, ny, open_lo[1], open_hi[1])
        ck = ghost_index(k0 + dk, nz, open_lo[2], open_hi[2])
        ghost = ci < 0 or cj < 0 or ck < 0
        li = wp.max(ci, 0)
        lj = wp.max(cj, 0)
        lk = wp.max(ck, 0)
        fluid = solid[li, lj, lk] <= 0.5
        sample = wp.where(ghost, ambient, a[li, lj, lk])
        if wgt > 0.0 and (ghost or fluid):
            acc += wgt * sample
            wsum += wgt
            lo = wp.min(lo, sample)
            hi = wp.max(hi, sample)
    if wsum > 1.0e-6:
        return acc / wsum, lo, hi
    return fallback, fallback, fallback


# ------------------------------------------------------------------------------------------------
# advection

@wp.kernel
def pack4(a0: wp.array3d(dtype=float), a1: wp.array3d(dtype=float), a2: wp.array3d(dtype=float),
          a3: wp.array3d(dtype=float), out: wp.array3d(dtype=wp.vec4)):
    """out = (a0, a1, a2, a3) per cell: the four advected scalars side by side, so that each
    corner of the advection stencils is one 16-byte load instead of four scattered ones."""
    c = decode(wp.tid(), out.shape[1], out.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    out[i, j, k] = wp.vec4(a0[i, j, k], a1[i, j, k], a2[i, j, k], a3[i, j, k])


@wp.kernel
def trace_kernel(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                 dep: wp.array3d(dtype=wp.vec3), fwd: wp.array3d(dtype=wp.vec3), comp: int,
                 dtdx: float, both: int):
    """RK2 (midpoint) trace of face (i, j, k) of component ``comp``: ``dep`` = departure point
    after ``dt`` (backward in time); with ``both`` = 1 also ``fwd`` = the point reached forward in
    time (MacCormack's reverse step). The first velocity sample is shared."""
    tid = wp.tid()
    c = decode(tid, dep.shape[1], dep.shape[2])
    p = wp.vec3(float(c[0]), float(c[1]), float(c[2])) + face_offset(comp)
    v0 = face_centre_velocity(u, v, w, c, comp)
    v1 = sample_velocity(u, v, w, p - (0.5 * dtdx) * v0)
    dep[c[0], c[1], c[2]] = p - dtdx * v1
    if both == 1:
        v2 = sample_velocity(u, v, w, p + (0.5 * dtdx) * v0)
        fwd[c[0], c[1], c[2]] = p + dtdx * v2


# The two cell-advection kernels carry a register cap: left alone, the compiler gives them 162-186
# registers a thread (12 % occupancy on an H100, latency-bound gathers); capped at 128 they run
# 1.5 times faster there (256^3: 6.20 -> 4.02 ms for the pair, 128^3: 0.79 -> 0.52 ms; 96 gave
# 5.84 ms and 64 15.3 ms, spilling; docs/bench/h100_variants_1.txt). The CPU ignores the cap.
ADVECT_MAX_REGISTERS = 128


@wp.kernel(cuda_max_registers=ADVECT_MAX_REGISTERS)
def advect_cells_traced(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                        a: wp.array3d(dtype=wp.vec4), o0: wp.array3d(dtype=float), o1: wp.array3d(dtype=float),
                        o2: wp.array3d(dtype=float), o3: wp.array3d(dtype=float), hat: wp.array3d(dtype=wp.vec4),
                        lo4: wp.array3d(dtype=wp.vec4), hi4: wp.array3d(dtype=wp.vec4),
                        fwd: wp.array3d(dtype=wp.vec3),
                        solid: wp.array3d(dtype=float), open_lo: wp.vec3i, open_hi: wp.vec3i, ambient: wp.vec4,
                        dtdx: float, store: int):
    """The RK2 trace of each cell centre and the semi-Lagrangian step of four cell-centred
    scalars (packed in ``a``, ``pack4``) in one launch. ``store`` = 0 writes the result to
    o0..o3; ``store`` = 1 writes it packed to ``hat`` together with the range of the stencil it
    came from (``lo4``, ``hi4``: the clamp of the MacCormack correction) and the forward point
    ``fwd`` (for ``advect_cells_mc2``, the second MacCormack pass). Solid cells keep their value
    (and their own value as the range). The first velocity sample, at the cell centre, reads the
    cell's six faces (``cell_centre_velocity``)."""
    tid = wp.tid()
    c = decode(tid, a.shape[1], a.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    p = wp.vec3(float(i), float(j), float(k)) + wp.vec3(0.5, 0.5, 0.5)
    v0 = cell_centre_velocity(u, v, w, i, j, k)
    v1 = sample_velocity(u, v, w, p - (0.5 * dtdx) * v0)
    back = p - dtdx * v1
    own = a[i, j, k]
    val = own
    lo = own
    hi = own
    if solid[i, j, k] <= 0.5:
        val, lo, hi = stencil4(a, solid, back, open_lo, open_hi, ambient, own)
    if store == 1:
        v2 = sample_velocity(u, v, w, p + (0.5 * dtdx) * v0)
        fwd[i, j, k] = p + dtdx * v2
        hat[i, j, k] = val
        lo4[i, j, k] = lo
        hi4[i, j, k] = hi
    else:
        o0[i, j, k] = val[0]
        o1[i, j, k] = val[1]
        o2[i, j, k] = val[2]
        o3[i, j, k] = val[3]


@wp.kernel(cuda_max_registers=ADVECT_MAX_REGISTERS)
def advect_cells_mc2(a: wp.array3d(dtype=wp.vec4), h: wp.array3d(dtype=wp.vec4),
                     o0: wp.array3d(dtype=float), o1: wp.array3d(dtype=float), o2: wp.array3d(dtype=float),
                     o3: wp.array3d(dtype=float), lo4: wp.array3d(dtype=wp.vec4), hi4: wp.array3d(dtype=wp.vec4),
                     fwd: wp.array3d(dtype=wp.vec3),
                     solid: wp.array3d(dtype=float), open_lo: wp.vec3i, open_hi: wp.vec3i, ambient: wp.vec4,
                     use_mc: wp.vec4):
    """The second MacCormack pass (Selle et al. 2008), the reverse step and the clamped
    correction in one launch: b = the semi-Lagrangian step of the packed forward result h from
    the forward point, o = clamp(h + (a - b)/2, [lo4, hi4]) for the fields with use_mc = 1, o = h
    for the others (a packed by ``pack4``; lo4 and hi4 the range of the stencil of a at the
    departure point, stored by the forward pass, so that this pass interpolates once). The reverse
    step needs no array of its own: b is interpolated where the correction needs it."""
    tid = wp.tid()
    c = decode(tid, a.shape[1], a.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    own = a[i, j, k]
    res = own
    if solid[i, j, k] <= 0.5:
        hat = h[i, j, k]
        bar, blo, bhi = stencil4(h, solid, fwd[i, j, k], open_lo, open_hi, ambient, hat)
        corr = wp.min(wp.max(hat + 0.5 * (own - bar), lo4[i, j, k]), hi4[i, j, k])
        res = hat + wp.cw_mul(use_mc, corr - hat)
    o0[i, j, k] = res[0]
    o1[i, j, k] = res[1]
    o2[i, j, k] = res[2]
    o3[i, j, k] = res[3]


@wp.kernel
def advect_face_sl(f_in: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float),
                   dep: wp.array3d(dtype=wp.vec3), comp: int):
    """Semi-Lagrangian step of one MAC velocity component."""
    tid = wp.tid()
    c = decode(tid, f_in.shape[1], f_in.shape[2])
    q = dep[c[0], c[1], c[2]] - face_offset(comp)
    f_out[c[0], c[1], c[2]] = lerp_clamped(f_in, q[0], q[1], q[2])


@wp.kernel
def advect_face_traced(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                       f_in: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float), comp: int, dtdx: float):
    """Semi-Lagrangian step of the MAC velocity component ``comp`` (``f_in`` is u, v or w) with
    the RK2 trace of each face done in place: ``trace_kernel`` and ``advect_face_sl`` in one
    launch, without the departure-point array between them (24 bytes per face less traffic)."""
    tid = wp.tid()
    c = decode(tid, f_in.shape[1], f_in.shape[2])
    off = face_offset(comp)
    p = wp.vec3(float(c[0]), float(c[1]), float(c[2])) + off
    v0 = face_centre_velocity(u, v, w, c, comp)
    v1 = sample_velocity(u, v, w, p - (0.5 * dtdx) * v0)
    q = p - dtdx * v1 - off
    f_out[c[0], c[1], c[2]] = lerp_clamped(f_in, q[0], q[1], q[2])


@wp.kernel
def advect_face_mc(f_orig: wp.array3d(dtype=float), f_hat: wp.array3d(dtype=float),
                   f_bar: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float),
                   dep: wp.array3d(dtype=wp.vec3), comp: int):
    """MacCormack correction with clamping of one MAC velocity component."""
    tid = wp.tid()
    c = decode(tid, f_orig.shape[1], f_orig.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    q = dep[i, j, k] - face_offset(comp)
    s = lerp_clamped_mm(f_orig, q[0], q[1], q[2])
    val = f_hat[i, j, k] + 0.5 * (f_orig[i, j, k] - f_bar[i, j, k])
    f_out[i, j, k] = wp.clamp(val, s[1], s[2])


# ------------------------------------------------------------------------------------------------
# fuel bookkeeping

@wp.kernel
def release_solid_fuel(fuel: wp.array3d(dtype=float), solid: wp.array3d(dtype=float)):
    """Fuel found in a solid cell (pyrolysis splatted onto the surface) moves, mass-conserving,
    to the cell's fluid face neighbours in equal shares; without fluid neighbours it stays."""
    tid = wp.tid()
    nx = fuel.shape[0]
    ny = fuel.shape[1]
    nz = fuel.shape[2]
    c = decode(tid, ny, nz)
    i = c[0]
    j = c[1]
    k = c[2]
    if solid[i, j, k] <= 0.5:
        return
    m = fuel[i, j, k]
    if m == 0.0:
        return
    count = int(0)
    for n in range(6):
        d = axis_unit(n // 2)
        if n % 2 == 0:
            d = -d
        q = c + d
        if q[0] >= 0 and q[0] < nx and q[1] >= 0 and q[1] < ny and q[2] >= 0 and q[2] < nz:
            if solid[q[0], q[1], q[2]] <= 0.5:
                count += 1
    if count == 0:
        return
    share = m / float(count)
    for n in range(6):
        d = axis_unit(n // 2)
        if n % 2 == 0:
            d = -d
        q = c + d
        if q[0] >= 0 and q[0] < nx and q[1] >= 0 and q[1] < ny and q[2] >= 0 and q[2] < nz:
            if solid[q[0], q[1], q[2]] <= 0.5:
                wp.atomic_add(fuel, q[0], q[1], q[2], share)
    fuel[i, j, k] = 0.0


@wp.kernel
def fuel_budget(fuel: wp.array3d(dtype=float), solid: wp.array3d(dtype=float),
                u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                open_lo: wp.vec3i, open_hi: wp.vec3i, cell_volume: float, face_dt: float,
                acc: wp.array(dtype=wp.float64), n: int, blocks: int):
    """Before advection: acc[0] += fuel mass of the fluid cells [kg]; acc[1] += fuel that the
    outflow through open domain faces carries away in this substep [kg] (upwind estimate;
    ``face_dt = dx^2 * dt``). Inflow through open faces is ambient air without fuel. A reduction
    (``launch_reduce``)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    nx = fuel.shape[0]
    ny = fuel.shape[1]
    nz = fuel.shape[2]
    mass = wp.float64(0.0)
    gone = wp.float64(0.0)
    for tid in range(gs[0], n, gs[1]):
        c = decode(tid, ny, nz)
        i = c[0]
        j = c[1]
        k = c[2]
        f = fuel[i, j, k]
        if f == 0.0 or solid[i, j, k] > 0.5:
            continue
        mass += wp.float64(f * cell_volume)
        out = float(0.0)
        if i == 0 and open_lo[0] == 1:
            out += wp.max(-u[0, j, k], 0.0)
        if i == nx - 1 and open_hi[0] == 1:
            out += wp.max(u[nx, j, k], 0.0)
        if j == 0 and open_lo[1] == 1:
            out += wp.max(-v[i, 0, k], 0.0)
        if j == ny - 1 and open_hi[1] == 1:
            out += wp.max(v[i, ny, k], 0.0)
        if k == 0 and open_lo[2] == 1:
            out += wp.max(-w[i, j, 0], 0.0)
        if k == nz - 1 and open_hi[2] == 1:
            out += wp.max(w[i, j, nz], 0.0)
        gone += wp.float64(f * out * face_dt)
    block_sum(acc, 0, mass)
    block_sum(acc, 1, gone)


@wp.kernel
def fuel_sum(fuel: wp.array3d(dtype=float), solid: wp.array3d(dtype=float), cell_volume: float,
             acc: wp.array(dtype=wp.float64), slot: int, n: int, blocks: int):
    """acc[slot] += fuel mass of the fluid cells [kg]. A reduction (``launch_reduce``)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    mass = wp.float64(0.0)
    for tid in range(gs[0], n, gs[1]):
        c = decode(tid, fuel.shape[1], fuel.shape[2])
        if solid[c[0], c[1], c[2]] <= 0.5:
            mass += wp.float64(fuel[c[0], c[1], c[2]] * cell_volume)
    block_sum(acc, slot, mass)


@wp.func
def fuel_correction(acc: wp.array(dtype=wp.float64)) -> float:
    """Scale of the advected fuel that restores (mass before) - (outflow); 1 without fuel.
    Bounded to [0.5, 2] so that a degenerate case (nearly all fuel leaving) cannot blow up."""
    after = acc[2]
    if after <= wp.float64(1.0e-30):
        return 1.0
    target = wp.max(acc[0] - acc[1], wp.float64(0.0))
    return wp.clamp(float(target / after), 0.5, 2.0)


# ------------------------------------------------------------------------------------------------
# combustion and cooling

@wp.kernel
def react_and_cool(t_in: wp.array3d(dtype=float), f_in: wp.array3d(dtype=float),
                   d_in: wp.array3d(dtype=float), l_in: wp.array3d(dtype=float),
                   t_out: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float),
                   d_out: wp.array3d(dtype=float), l_out: wp.array3d(dtype=float),
                   source: wp.array3d(dtype=float), solid: wp.array3d(dtype=float),
                   acc: wp.array(dtype=wp.float64), conserve: int, dt: float, t_amb: float,
                   t_ign: float, t_ad: float, burn_rate: float, heat_per_fuel: float,
                   smoke_yield: float, flame_rate_inv: float, expansion: float,
                   smoke_decay: float, flame_decay: float, cooling_rate: float, rad_coeff: float):
    """Combustion, smoke and flame production, expansion source, then cooling.

    ``heat_per_fuel`` = heat_of_combustion / (air_density * specific_heat) [K m^3/kg];
    ``rad_coeff`` = 4 kappa sigma / (air_density * specific_heat) [1/(K^3 s)];
    ``flame_rate_inv`` = 1 / flame_reference_rate [(m^3 s)/kg]. ``source`` receives the
    divergence source S = expansion * (dT_comb/dt) / T [1/s].
    """
    tid = wp.tid()
    c = decode(tid, t_in.shape[1], t_in.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    # every load issued before the solid test (see apply_face_force); a solid cell keeps its
    # temperature and fuel and has no smoke, flame or source
    in_solid = solid[i, j, k] > 0.5
    t0 = t_in[i, j, k]
    f0 = f_in[i, j, k]
    d0 = d_in[i, j, k]
    l0 = l_in[i, j, k]
    temp = t0
    fuel = f0
    if conserve == 1:
        fuel = fuel * fuel_correction(acc)
    burnt = float(0.0)
    if temp > t_ign and fuel > 0.0 and burn_rate > 0.0:
        burnt = fuel * (1.0 - wp.exp(-burn_rate * dt))
        if heat_per_fuel > 0.0:
            # oxygen-limited: the reaction cannot heat the cell above the adiabatic flame temperature
            burnt = wp.min(burnt, wp.max(t_ad - temp, 0.0) / heat_per_fuel)
    rise = burnt * heat_per_fuel
    s = float(0.0)
    if rise > 0.0:
        s = expansion * rise / (dt * (temp + 0.5 * rise))
    temp = temp + rise
    fuel = fuel - burnt
    smoke = d0 * wp.exp(-smoke_decay * dt) + smoke_yield * burnt
    flame = wp.max(l0 * wp.exp(-flame_decay * dt), wp.min(burnt * flame_rate_inv / dt, 1.0))
    # Newtonian cooling, exact for the linear law
    temp = t_amb + (temp - t_amb) * wp.exp(-cooling_rate * dt)
    # optically thin radiation, linearised implicit step (stable for any dt), never below ambient
    if rad_coeff > 0.0 and temp > t_amb:
        t3 = temp * temp * temp
        r = rad_coeff * (t3 * temp - t_amb * t_amb * t_amb * t_amb)
        temp = wp.max(t_amb, temp - dt * r / (1.0 + dt * 4.0 * rad_coeff * t3))
    t_out[i, j, k] = wp.where(in_solid, t0, temp)
    f_out[i, j, k] = wp.where(in_solid, f0, wp.max(fuel, 0.0))
    d_out[i, j, k] = wp.where(in_solid, 0.0, smoke)
    l_out[i, j, k] = wp.where(in_solid, 0.0, flame)
    source[i, j, k] = wp.where(in_solid, 0.0, s)


@wp.kernel
def extrapolate_into_solid(f: wp.array3d(dtype=float), solid: wp.array3d(dtype=float)):
    """A solid cell with fluid face neighbours takes their mean (one layer of extension), so that
    interpolation near a surface (coupling's gas temperature) sees gas values."""
    tid = wp.tid()
    nx = f.shape[0]
    ny = f.shape[1]
    nz = f.shape[2]
    c = decode(tid, ny, nz)
    if solid[c[0], c[1], c[2]] <= 0.5:
        return
    acc = float(0.0)
    count = int(0)
    for n in range(6):
        d = axis_unit(n // 2)
        if n % 2 == 0:
            d = -d
        q = c + d
        if q[0] >= 0 and q[0] < nx and q[1] >= 0 and q[1] < ny and q[2] >= 0 and q[2] < nz:
            if solid[q[0], q[1], q[2]] <= 0.5:
                acc += f[q[0], q[1], q[2]]
                count += 1
    if count > 0:
        f[c[0], c[1], c[2]] = acc / float(count)


@wp.kernel
def hot_region(temperature: wp.array3d(dtype=float), lo: wp.vec3, hi: wp.vec3, t_hot: float):
    """Raise the temperature to at least ``t_hot`` in cells whose centre lies in the box [lo, hi]
    (cell-index coordinates), or that contain the box centre (a box smaller than a cell)."""
    tid = wp.tid()
    c = decode(tid, temperature.shape[1], temperature.shape[2])
    p = wp.vec3(float(c[0]) + 0.5, float(c[1]) + 0.5, float(c[2]) + 0.5)
    inside = p[0] >= lo[0] and p[0] <= hi[0] and p[1] >= lo[1] and p[1] <= hi[1] and p[2] >= lo[2] and p[2] <= hi[2]
    m = 0.5 * (lo + hi)
    contains = (m[0] >= float(c[0]) and m[0] < float(c[0] + 1) and m[1] >= float(c[1])
                and m[1] < float(c[1] + 1) and m[2] >= float(c[2]) and m[2] < float(c[2] + 1))
    if inside or contains:
        temperature[c[0], c[1], c[2]] = wp.max(temperature[c[0], c[1], c[2]], t_hot)


# ------------------------------------------------------------------------------------------------
# forces

@wp.func
def cell_velocity_at(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                     i: int, j: int, k: int) -> wp.vec3:
    """Cell-centred velocity [m/s] of cell (i, j, k): the mean of its two faces per axis."""
    return wp.vec3(0.5 * (u[i, j, k] + u[i + 1, j, k]), 0.5 * (v[i, j, k] + v[i, j + 1, k]),
                   0.5 * (w[i, j, k] + w[i, j, k + 1]))


@wp.func
def central_diff_vel(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                     c: wp.vec3i, axis: int, n: int, inv_dx: float) -> wp.vec3:
    """d u_cell / d x_axis at cell c (n cells along that axis): central difference of the
    cell-centred velocity, one-sided at the domain ends."""
    d = axis_unit(axis)
    a = wp.max(c[axis] - 1, 0)
    b = wp.min(c[axis] + 1, n - 1)
    pa = c + d * (a - c[axis])
    pb = c + d * (b - c[axis])
    return (cell_velocity_at(u, v, w, pb[0], pb[1], pb[2]) - cell_velocity_at(u, v, w, pa[0], pa[1], pa[2])) * (
        inv_dx / float(b - a))


@wp.kernel
def vorticity(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
              omega: wp.array3d(dtype=wp.vec3), inv_dx: float):
    """Cell-centred vorticity curl(u) [1/s] of the cell-centred velocity, computed from the MAC
    faces in one pass (no cell-velocity array between)."""
    tid = wp.tid()
    nx = omega.shape[0]
    ny = omega.shape[1]
    nz = omega.shape[2]
    c = decode(tid, ny, nz)
    dx_ = central_diff_vel(u, v, w, c, 0, nx, inv_dx)
    dy_ = central_diff_vel(u, v, w, c, 1, ny, inv_dx)
    dz_ = central_diff_vel(u, v, w, c, 2, nz, inv_dx)
    omega[c[0], c[1], c[2]] = wp.vec3(dy_[2] - dz_[1], dz_[0] - dx_[2], dx_[1] - dy_[0])


@wp.func
def omega_norm_diff(omega: wp.array3d(dtype=wp.vec3), c: wp.vec3i, axis: int) -> float:
    d = axis_unit(axis)
    n = omega.shape[axis]
    a = wp.max(c[axis] - 1, 0)
    b = wp.min(c[axis] + 1, n - 1)
    pa = c + d * (a - c[axis])
    pb = c + d * (b - c[axis])
    return (wp.length(omega[pb[0], pb[1], pb[2]]) - wp.length(omega[pa[0], pa[1], pa[2]])) / float(b - a)


@wp.kernel
def cell_force(temperature: wp.array3d(dtype=float), smoke: wp.array3d(dtype=float),
               omega: wp.array3d(dtype=wp.vec3), solid: wp.array3d(dtype=float),
               fx: wp.array3d(dtype=float), fy: wp.array3d(dtype=float), fz: wp.array3d(dtype=float),
               gravity: wp.vec3, t_amb: float, thermal: float, smoke_over_rho: float, eps_dx: float,
               confine: int):
    """Cell-centred acceleration [m/s^2] (fx, fy, fz: one array per component, so that each face
    kernel reads one coalesced array): ideal-gas buoyancy -g * thermal * (T - T_amb)/T_amb,
    smoke weight g * smoke * smoke_over_rho, and vorticity confinement eps*dx*(N x omega)."""
    tid = wp.tid()
    c = decode(tid, fx.shape[1], fx.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    # every load issued before the solid test (see apply_face_force); a solid cell gets no force
    in_solid = solid[i, j, k] > 0.5
    f = gravity * (smoke[i, j, k] * smoke_over_rho - thermal * (temperature[i, j, k] - t_amb) / t_amb)
    if confine == 1:
        g = wp.vec3(omega_norm_diff(omega, c, 0), omega_norm_diff(omega, c, 1), omega_norm_diff(omega, c, 2))
        gl = wp.length(g)
        if gl > 1.0e-12:
            f = f + eps_dx * wp.cross(g / gl, omega[i, j, k])
    f = wp.where(in_solid, wp.vec3(0.0), f)
    fx[i, j, k] = f[0]
    fy[i, j, k] = f[1]
    fz[i, j, k] = f[2]


@wp.kernel
def apply_face_force(f_in: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float),
                     force: wp.array3d(dtype=float), comp: int, damping: float, dt: float,
                     solid: wp.array3d(dtype=float), solid_velocity: wp.array3d(dtype=wp.vec3),
                     wall_lo: int, wall_hi: int):
    """f_out = damping * f_in + dt * (force averaged onto the face), one velocity component
    (``force``: that component of the cell-centred acceleration), then the face's boundary
    condition (``face_boundary``: walls and solid faces), so that the projection needs no pass
    of its own to impose it."""
    c = decode(wp.tid(), f_in.shape[1], f_in.shape[2])
    n = cells_along(force, comp)
    a = component(c, comp)
    # every load issued before the tests (a dependent load waits for the one before it). On an
    # H100 at 256^3 this ran 0.52 -> 0.41 ms a component timed alone on the scene's arrays
    # (docs/bench/h100_variants_3.txt), but inside the benchmark's substep the three launches
    # take the same time as before (1.544 -> 1.542 ms, docs/bench/h100_ab_7_*.txt): not a gain there
    q, qa, ca = face_sides(c, comp, n)
    fq = force[qa[0], qa[1], qa[2]]
    fc = force[ca[0], ca[1], ca[2]]
    acc = wp.where(a > 0, fq, 0.0) + wp.where(a < n, fc, 0.0)
    cnt = wp.where(a > 0, 1.0, 0.0) + wp.where(a < n, 1.0, 0.0)
    f_out[c[0], c[1], c[2]] = face_boundary(damping * f_in[c[0], c[1], c[2]] + dt * acc / cnt, solid,
                                            solid_velocity, c, comp, wall_lo, wall_hi)


# ------------------------------------------------------------------------------------------------
# projection

@wp.func
def face_boundary(value: float, solid: wp.array3d(dtype=float), solid_velocity: wp.array3d(dtype=wp.vec3),
                  c: wp.vec3i, comp: int, wall_lo: int, wall_hi: int) -> float:
    """The velocity [m/s] of face c of component ``comp`` after its boundary condition: 0 on a
    wall; on a face touching a solid cell the solid's normal velocity (the mean over the solid
    cells beside the face); ``value`` elsewhere."""
    n = cells_along(solid, comp)
    a = component(c, comp)
    # both solid loads issued at once (see apply_face_force); an off-grid side loads the other
    q, qa, ca = face_sides(c, comp, n)
    sq = solid[qa[0], qa[1], qa[2]]
    sc = solid[ca[0], ca[1], ca[2]]
    in_q = a > 0 and sq > 0.5
    in_c = a < n and sc > 0.5
    res = value
    if in_q or in_c:
        acc = float(0.0)
        cnt = float(0.0)
        if in_q:
            acc += component_f(solid_velocity[q[0], q[1], q[2]], comp)
            cnt += 1.0
        if in_c:
            acc += component_f(solid_velocity[c[0], c[1], c[2]], comp)
            cnt += 1.0
        res = acc / cnt
    if (a == 0 and wall_lo == 1) or (a == n and wall_hi == 1):
        res = 0.0
    return res


@wp.kernel
def enforce_boundary_faces(f: wp.array3d(dtype=float), solid: wp.array3d(dtype=float),
                           solid_velocity: wp.array3d(dtype=wp.vec3), comp: int,
                           wall_lo: int, wall_hi: int):
    """Faces on a wall get 0; faces touching a solid cell get the solid's normal velocity (the
    mean over the solid cells beside the face). Other faces are left alone (``face_boundary``)."""
    tid = wp.tid()
    c = decode(tid, f.shape[1], f.shape[2])
    old = f[c[0], c[1], c[2]]
    new = face_boundary(old, solid, solid_velocity, c, comp, wall_lo, wall_hi)
    if new != old:
        f[c[0], c[1], c[2]] = new


@wp.func
def cell_divergence(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                    i: int, j: int, k: int, inv_dx: float) -> float:
    return (u[i + 1, j, k] - u[i, j, k] + v[i, j + 1, k] - v[i, j, k] + w[i, j, k + 1] - w[i, j, k]) * inv_dx


@wp.kernel
def divergence_rhs(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                   source: wp.array3d(dtype=float), solid: wp.array3d(dtype=float),
                   rhs: wp.array3d(dtype=float), inv_dx: float, scale: float, closed: int,
                   acc: wp.array(dtype=wp.float64), n: int, blocks: int):
    """rhs = scale * (D - S) on fluid cells (scale = -rho/dt), 0 in solids. In a closed domain
    acc[0] += rhs and acc[1] += 1 over the fluid cells, for the compatibility shift. A reduction
    (``launch_reduce``)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    total = wp.float64(0.0)
    count = wp.float64(0.0)
    for tid in range(gs[0], n, gs[1]):
        c = decode(tid, rhs.shape[1], rhs.shape[2])
        i = c[0]
        j = c[1]
        k = c[2]
        if solid[i, j, k] > 0.5:
            rhs[i, j, k] = 0.0
            continue
        r = scale * (cell_divergence(u, v, w, i, j, k, inv_dx) - source[i, j, k])
        rhs[i, j, k] = r
        total += wp.float64(r)
        count += wp.float64(1.0)
    if closed == 1:
        block_sum(acc, 0, total)
        block_sum(acc, 1, count)


@wp.func
def mean_shift(acc: wp.array(dtype=wp.float64)) -> float:
    if acc[1] > wp.float64(0.0):
        return float(acc[0] / acc[1])
    return 0.0


@wp.kernel
def remove_mean(rhs: wp.array3d(dtype=float), solid: wp.array3d(dtype=float), acc: wp.array(dtype=wp.float64)):
    """Closed domain: the all-Neumann problem needs sum(rhs) = 0 (a uniform compression that no
    flow can relieve); subtract the mean over the fluid cells."""
    tid = wp.tid()
    c = decode(tid, rhs.shape[1], rhs.shape[2])
    if solid[c[0], c[1], c[2]] > 0.5:
        return
    rhs[c[0], c[1], c[2]] = rhs[c[0], c[1], c[2]] - mean_shift(acc)


@wp.kernel
def pressure_correct_face(f: wp.array3d(dtype=float), p: wp.array3d(dtype=float),
                          solid: wp.array3d(dtype=float), comp: int, coef: float,
                          wall_lo: int, wall_hi: int):
    """u_f -= coef * (p_R - p_L) on faces between two fluid cells and on open domain faces
    (ghost pressure 0 outside); coef = dt / (rho dx). Wall and solid faces are left as set."""
    c = decode(wp.tid(), f.shape[1], f.shape[2])
    n = cells_along(p, comp)
    a = component(c, comp)
    # every load issued before the tests (see apply_face_force; alone 0.32 -> 0.20 ms a component
    # at 256^3 on an H100, in the substep unchanged); an off-grid side loads the other side's cell
    # and is selected away
    q, qa, ca = face_sides(c, comp, n)
    sq = solid[qa[0], qa[1], qa[2]]
    sc = solid[ca[0], ca[1], ca[2]]
    pq = p[qa[0], qa[1], qa[2]]
    pc = p[ca[0], ca[1], ca[2]]
    fv = f[c[0], c[1], c[2]]
    pr = wp.where(a < n, pc, 0.0)  # ghost pressure 0 beyond an open face
    pl = wp.where(a > 0, pq, 0.0)
    fluid_q = a == 0 or sq <= 0.5
    fluid_c = a == n or sc <= 0.5
    wall = (a == 0 and wall_lo == 1) or (a == n and wall_hi == 1)
    if fluid_q and fluid_c and not wall:
        f[c[0], c[1], c[2]] = fv - coef * (pr - pl)


@wp.kernel
def divergence_error(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                     source: wp.array3d(dtype=float), solid: wp.array3d(dtype=float),
                     div_out: wp.array3d(dtype=float), inv_dx: float, shift: float, closed: int,
                     acc: wp.array(dtype=wp.float64), max_out: wp.array(dtype=float), n: int, blocks: int):
    """div_out = D - S' on fluid cells (0 in solids) and max_out[0] = max |D - S'| [1/s], with
    S' the source after the compatibility shift of a closed domain (shift = 1/scale). A
    reduction (``launch_reduce``); max_out[0] must be 0 before."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    largest = float(0.0)
    for tid in range(gs[0], n, gs[1]):
        c = decode(tid, div_out.shape[1], div_out.shape[2])
        i = c[0]
        j = c[1]
        k = c[2]
        if solid[i, j, k] > 0.5:
            div_out[i, j, k] = 0.0
            continue
        e = cell_divergence(u, v, w, i, j, k, inv_dx) - source[i, j, k]
        if closed == 1:
            e = e - shift * mean_shift(acc)
        div_out[i, j, k] = e
        largest = wp.max(largest, wp.abs(e))
    block_max(max_out, 0, largest, lane)


# ------------------------------------------------------------------------------------------------
# statistics

@wp.kernel
def field_stats(temperature: wp.array3d(dtype=float), fuel: wp.array3d(dtype=float),
                smoke: wp.array3d(dtype=float), solid: wp.array3d(dtype=float), cell_volume: float,
                max_out: wp.array(dtype=float), sums: wp.array(dtype=wp.float64), n: int, blocks: int):
    """max_out[0] = max gas temperature [K] (0 before: temperatures are > 0); sums[0] = fuel [kg],
    sums[1] = smoke [kg] (all cells). A reduction (``launch_reduce``)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    tmax = float(0.0)
    fsum = wp.float64(0.0)
    ssum = wp.float64(0.0)
    for tid in range(gs[0], n, gs[1]):
        c = decode(tid, fuel.shape[1], fuel.shape[2])
        i = c[0]
        j = c[1]
        k = c[2]
        if solid[i, j, k] <= 0.5:
            tmax = wp.max(tmax, temperature[i, j, k])
        fsum += wp.float64(fuel[i, j, k] * cell_volume)
        ssum += wp.float64(smoke[i, j, k] * cell_volume)
    block_max(max_out, 0, tmax, lane)
    block_sum(sums, 0, fsum)
    block_sum(sums, 1, ssum)


@wp.kernel
def max_cell_speed(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                   sy: int, sz: int, max_out: wp.array(dtype=float), n: int, blocks: int):
    """max_out[0] = max over cells of |(max|u|, max|v|, max|w|) over the cell's faces| [m/s]
    (0 before). A reduction (``launch_reduce``)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    largest = float(0.0)
    for tid in range(gs[0], n, gs[1]):
        c = decode(tid, sy, sz)
        i = c[0]
        j = c[1]
        k = c[2]
        a = wp.max(wp.abs(u[i, j, k]), wp.abs(u[i + 1, j, k]))
        b = wp.max(wp.abs(v[i, j, k]), wp.abs(v[i, j + 1, k]))
        e = wp.max(wp.abs(w[i, j, k]), wp.abs(w[i, j, k + 1]))
        largest = wp.max(largest, wp.sqrt(a * a + b * b + e * e))
    block_max(max_out, 0, largest, lane)
