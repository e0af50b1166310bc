"""Indexing and interpolation on the fluid's MAC grid: the Warp functions every fluid kernel (and
anything that samples the gas) builds on. Functions only, no kernels, so this module is never
compiled on its own: each kernel module that uses a function compiles it in.

Conventions (all fluid kernels):
* Grids are ``wp.array3d`` in (i, j, k) order. Kernels are launched flat (``dim = size``) and
  decode (i, j, k) from the thread id with k fastest (the memory order), which coalesces on CUDA.
* Positions are continuous *cell-index coordinates*: world position = origin + p * dx [m], so
  cell (i, j, k) has its centre at p = (i + 0.5, j + 0.5, k + 0.5) and the u face (i, j, k) sits
  at p = (i, j + 0.5, k + 0.5).
* ``solid > 0.5`` marks a solid cell. Velocities are in m/s; ``dtdx = dt / dx`` converts them to
  cells per substep.
* ``open_lo`` / ``open_hi`` hold 1 for an open and 0 for a wall domain face on the low / high side
  of each axis.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})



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
def beyond_open_face(p: wp.vec3, n: wp.vec3i, open_lo: wp.vec3i, open_hi: wp.vec3i, skip: int) -> bool:
    """Whether cell-index position ``p`` lies outside the domain [0, n] through an open face whose
    normal is not axis ``skip`` (-1: any open face): the far field, where the air is ambient and
    at rest."""
    out = False
    for a in range(3):
        if a != skip and ((p[a] < 0.0 and open_lo[a] == 1) or (p[a] > float(n[a]) and open_hi[a] == 1)):
            out = True
    return out


@wp.func
def touches_open_ghost(p: wp.vec3, n: wp.vec3i, open_lo: wp.vec3i, open_hi: wp.vec3i) -> bool:
    """Whether the trilinear cell-centred stencil at cell-index position ``p`` (``stencil4``) gives
    weight to an ambient ghost cell beyond an open domain face (n cells per axis)."""
    out = False
    for a in range(3):
        g = p[a] - 0.5
        if (g < 0.0 and open_lo[a] == 1) or (g > float(n[a] - 1) and open_hi[a] == 1):
            out = True
    return out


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


# ----------------------------------------------------------------------------------------------
# world-position sampling (the coupling layer reads and splats the gas through these)

@wp.func
def cell_stencil(origin: wp.vec3, dx: float, nx: int, ny: int, nz: int, x: wp.vec3):
    """The trilinear stencil of a cell-centred grid at world point x (clamped to the grid): its
    lowest cell (i, j, k) and the fractions (fx, fy, fz) toward the next cells."""
    g = (x - origin) / dx - wp.vec3(0.5)
    gx = wp.clamp(g[0], 0.0, float(nx - 1))
    gy = wp.clamp(g[1], 0.0, float(ny - 1))
    gz = wp.clamp(g[2], 0.0, float(nz - 1))
    i = wp.min(int(gx), nx - 2)
    j = wp.min(int(gy), ny - 2)
    k = wp.min(int(gz), nz - 2)
    return wp.vec3i(i, j, k), wp.vec3(gx - float(i), gy - float(j), gz - float(k))


@wp.func
def sample_cell_centred(f: wp.array3d(dtype=float), origin: wp.vec3, dx: float, nx: int, ny: int, nz: int,
                        x: wp.vec3):
    """Trilinear sample of a cell-centred grid at world point x (clamped to the grid)."""
    c, w = cell_stencil(origin, dx, nx, ny, nz, x)
    i = c[0]
    j = c[1]
    k = c[2]
    fx = w[0]
    fy = w[1]
    fz = w[2]
    c00 = f[i, j, k] * (1.0 - fx) + f[i + 1, j, k] * fx
    c10 = f[i, j + 1, k] * (1.0 - fx) + f[i + 1, j + 1, k] * fx
    c01 = f[i, j, k + 1] * (1.0 - fx) + f[i + 1, j, k + 1] * fx
    c11 = f[i, j + 1, k + 1] * (1.0 - fx) + f[i + 1, j + 1, k + 1] * fx
    return (c00 * (1.0 - fy) + c10 * fy) * (1.0 - fz) + (c01 * (1.0 - fy) + c11 * fy) * fz
