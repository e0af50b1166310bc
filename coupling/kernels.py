"""Warp kernels of the exchange between the world-space fluid and the local-space solids.

Frames: a solid's rest (local) point x_l maps to the deformed-local point x_d = F(x_l) by the
tetrahedral FFD (coupling/ffd) and to the world by the rigid pose, x_w = R x_d + t. The pose
lives in device arrays (``pose_R[0]``; ``pose_v[0]`` = t, ``pose_v[1]`` = linear velocity,
``pose_v[2]`` = angular velocity) so the kernels never need host values that change in time.
"""
import warp as wp

from fluid.sampling import cell_stencil, decode, sample_cell_centred, sample_velocity

from solid.levelset import outward_normal as grad_phi  # noqa: F401  (coupling.rigid imports it from here)

from .ffd.kernels_tet import forward_point, inverse_point

wp.set_module_options({"enable_backward": False})

TIE = wp.constant(1.0e-4)
"""A point closer than this to a fluid cell face [cells] is on it (``inject_fuel`` splits it)."""


@wp.func
def clamp_to_box(x: wp.vec3, lo: wp.vec3, hi: wp.vec3):
    return wp.vec3(wp.clamp(x[0], lo[0], hi[0]), wp.clamp(x[1], lo[1], hi[1]), wp.clamp(x[2], lo[2], hi[2]))


@wp.func
def surface_frame_world(p: wp.vec3, n: wp.vec3, d: float, s_dx: float, offset: float,
                        lat_lo: wp.vec3, lat_hi: wp.vec3, lat_cell: wp.vec3, lnx: int, lny: int, lnz: int,
                        tet_v: wp.array2d(dtype=wp.int32), rest_inv: wp.array(dtype=wp.mat33),
                        rest_x0: wp.array(dtype=wp.vec3), deformed: wp.array(dtype=wp.vec3),
                        R: wp.mat33, t: wp.vec3):
    """(World position ``offset`` [m] outside the surface point nearest the local point p (phi d,
    outward normal n), the outward unit normal there in the world): the surface point is
    forward-mapped, the normal is carried through the deformation by mapping a second point one cell
    inside, and the offset is taken in the world, so it does not depend on how far the lattice
    reaches beyond the solid. The normal is zero where n is."""
    ps = clamp_to_box(p - n * d, lat_lo, lat_hi)
    pi = clamp_to_box(ps - n * s_dx, lat_lo, lat_hi)
    x0, t0, b0 = forward_point(ps, lat_lo, lat_cell, lnx, lny, lnz, 1.0e-3, tet_v, rest_inv, rest_x0, deformed)
    x1, t1, b1 = forward_point(pi, lat_lo, lat_cell, lnx, lny, lnz, 1.0e-3, tet_v, rest_inv, rest_x0, deformed)
    nd = x0 - x1
    ln = wp.length(nd)
    if ln > 0.0:
        nd = nd / ln
    return R * (x0 + nd * offset) + t, R * nd


@wp.func
def surface_point_world(p: wp.vec3, n: wp.vec3, d: float, s_dx: float, offset: float,
                        lat_lo: wp.vec3, lat_hi: wp.vec3, lat_cell: wp.vec3, lnx: int, lny: int, lnz: int,
                        tet_v: wp.array2d(dtype=wp.int32), rest_inv: wp.array(dtype=wp.mat33),
                        rest_x0: wp.array(dtype=wp.vec3), deformed: wp.array(dtype=wp.vec3),
                        R: wp.mat33, t: wp.vec3):
    """The position of ``surface_frame_world``: ``offset`` [m] outside the surface point nearest p."""
    x, nw = surface_frame_world(p, n, d, s_dx, offset, lat_lo, lat_hi, lat_cell, lnx, lny, lnz, tet_v, rest_inv,
                                rest_x0, deformed, R, t)
    return x


@wp.kernel
def world_bounds_reset(aabb: wp.array(dtype=wp.vec3)):
    aabb[0] = wp.vec3(1.0e30)
    aabb[1] = wp.vec3(-1.0e30)


@wp.kernel
def world_bounds(deformed: wp.array(dtype=wp.vec3), pose_R: wp.array(dtype=wp.mat33),
                 pose_v: wp.array(dtype=wp.vec3), margin: float, aabb: wp.array(dtype=wp.vec3)):
    """World bounding box of the deformed lattice, padded by ``margin`` [m] (atomic min/max)."""
    v = wp.tid()
    x = pose_R[0] * deformed[v] + pose_v[0]
    wp.atomic_min(aabb, 0, x - wp.vec3(margin))
    wp.atomic_max(aabb, 1, x + wp.vec3(margin))


@wp.kernel
def lattice_outside_domain(deformed: wp.array(dtype=wp.vec3), pose_R: wp.array(dtype=wp.mat33),
                           pose_v: wp.array(dtype=wp.vec3), lo: wp.vec3, hi: wp.vec3,
                           count: wp.array(dtype=wp.int32)):
    """count[0] += 1 for every lattice vertex whose world position lies outside the fluid domain
    [lo, hi] [m] (on its boundary counts as inside)."""
    v = wp.tid()
    x = pose_R[0] * deformed[v] + pose_v[0]
    if x[0] < lo[0] or x[1] < lo[1] or x[2] < lo[2] or x[0] > hi[0] or x[1] > hi[1] or x[2] > hi[2]:
        wp.atomic_add(count, 0, 1)


@wp.kernel
def lattice_velocity(deformed: wp.array(dtype=wp.vec3), previous: wp.array(dtype=wp.vec3), inv_dt: float,
                     velocity: wp.array(dtype=wp.vec3)):
    """Velocity of the lattice vertices in the deformed-local frame [m/s]; keeps the new positions."""
    v = wp.tid()
    velocity[v] = (deformed[v] - previous[v]) * inv_dt
    previous[v] = deformed[v]


@wp.kernel
def solid_geometry(
    # fluid grid
    f_origin: wp.vec3, f_dx: float, nx: int, ny: int, nz: int,
    # pose and bounds
    pose_R: wp.array(dtype=wp.mat33), pose_v: wp.array(dtype=wp.vec3), aabb: wp.array(dtype=wp.vec3),
    # inverse FFD
    tet_count: int, tol: float, tet_v: wp.array2d(dtype=wp.int32), def_inv: wp.array(dtype=wp.mat33),
    def_x0: wp.array(dtype=wp.vec3), def_valid: wp.array(dtype=wp.int32), rest: wp.array(dtype=wp.vec3),
    bvh: wp.uint64, use_bvh: int, vertex_velocity: wp.array(dtype=wp.vec3),
    # the solid's local level set
    s_origin: wp.vec3, s_dx: float, sx: int, sy: int, sz: int, phi: wp.array3d(dtype=float),
    band: float,
    # outputs
    solid: wp.array3d(dtype=float), solid_velocity: wp.array3d(dtype=wp.vec3),
    world_phi: wp.array3d(dtype=float),
):
    """Step 1 of the substep: each fluid cell inside the deformed lattice's world bounds takes
    occupancy (from phi at the inverse-mapped positions of 8 sub-cell points), boundary velocity
    (at its inverse-mapped centre) and ``world_phi`` (the solid's level set there, at most
    ``band``). Cells outside the bounds write nothing: the caller fills ``world_phi`` with
    ``band`` and zeroes ``solid`` and ``solid_velocity`` before (coalesced fills)."""
    c = wp.tid()
    # i fastest on purpose: a warp then covers 32 cells along x, and only the cells inside the
    # lattice's bounds do the costly inverse mapping (measured faster on a GPU for a match along
    # x than k fastest, whose warps straddle the thin bounds across z). In this order a write is
    # one sector per cell, so the cells outside the bounds (almost all) write nothing
    i = c % nx
    j = (c // nx) % ny
    k = c // (nx * ny)
    x = f_origin + wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5) * f_dx
    lo = aabb[0]
    hi = aabb[1]
    if x[0] < lo[0] or x[1] < lo[1] or x[2] < lo[2] or x[0] > hi[0] or x[1] > hi[1] or x[2] > hi[2]:
        return
    R = pose_R[0]
    RT = wp.transpose(R)
    # occupancy: the share of the cell inside the solid, from 2x2x2 sub-cell samples; a cell is
    # solid when more than half of it is, so a solid thinner than a fluid cell (a 2 mm match in
    # 2 mm cells) does not block the gas as if it filled whole cells
    inside = int(0)
    for q in range(8):
        o = wp.vec3(float(q & 1) - 0.5, float((q >> 1) & 1) - 0.5, float((q >> 2) & 1) - 0.5) * (0.5 * f_dx)
        xq, tq, bq = inverse_point(RT * (x + o - pose_v[0]), tet_count, tol, tet_v, def_inv, def_x0, def_valid,
                                   rest, bvh, use_bvh)
        if tq >= 0:
            if sample_cell_centred(phi, s_origin, s_dx, sx, sy, sz, xq) < 0.0:
                inside += 1
    xd = RT * (x - pose_v[0])
    xr, t, b = inverse_point(xd, tet_count, tol, tet_v, def_inv, def_x0, def_valid, rest, bvh, use_bvh)
    if t < 0:
        return
    d = sample_cell_centred(phi, s_origin, s_dx, sx, sy, sz, xr)
    world_phi[i, j, k] = wp.min(d, band)
    if inside > 4:
        solid[i, j, k] = 1.0
        vl = (vertex_velocity[tet_v[t, 0]] * b[0] + vertex_velocity[tet_v[t, 1]] * b[1]
              + vertex_velocity[tet_v[t, 2]] * b[2] + vertex_velocity[tet_v[t, 3]] * b[3])
        solid_velocity[i, j, k] = R * vl + pose_v[1] + wp.cross(pose_v[2], x - pose_v[0])


@wp.kernel
def inject_fuel(
    # the solid
    s_origin: wp.vec3, s_dx: float, sx: int, sy: int, sz: int, phi: wp.array3d(dtype=float),
    fuel_released: wp.array3d(dtype=float), material_id: wp.array3d(dtype=wp.int32),
    surface_temperature: wp.array3d(dtype=float), ignition_temperature: wp.array(dtype=float), offset: float,
    # forward FFD
    lat_lo: wp.vec3, lat_hi: wp.vec3, lat_cell: wp.vec3, lnx: int, lny: int, lnz: int,
    tet_v: wp.array2d(dtype=wp.int32), rest_inv: wp.array(dtype=wp.mat33), rest_x0: wp.array(dtype=wp.vec3),
    deformed: wp.array(dtype=wp.vec3),
    pose_R: wp.array(dtype=wp.mat33), pose_v: wp.array(dtype=wp.vec3),
    # the fluid
    f_origin: wp.vec3, f_dx: float, nx: int, ny: int, nz: int, solid: wp.array3d(dtype=float),
    fuel: wp.array3d(dtype=float), lit_temperature: wp.array3d(dtype=float), lit_fraction: wp.array3d(dtype=float),
    injected: wp.array(dtype=wp.float64), heating_time: wp.array(dtype=float), dt: float,
):
    """Step 5: the fuel gas each local cell released (``SolidState.fuel_released``), added to the fluid's fuel
    [kg/m^3] in the gas cell that holds its release point (the forward-mapped surface point, ``offset`` [m]
    outside), or, where that cell is solid, splatted trilinearly over the gas cells around it (weights
    renormalised to 1): mass exact either way. A trilinear splat everywhere would put the fuel, and the
    heat it releases as it burns, up to a fluid cell ahead of the burning surface, and the wood there
    would be preheated by a flame that is not over it (at 3.75 mm cells the splat ran the level match's
    front at 2.5 mm/s, this at 0.7, with a 2 mm sub-grid flame; docs/physics.md, "Resolution"). Volatiles from
    a surface at or above its ignition temperature heat the gas cells they enter toward the surface
    temperature: at once (``heating_time`` 0 s) or by 1 - exp(-dt / heating_time) of the difference. This
    kernel only records, per gas cell, the hottest such surface (``lit_temperature``) and the fastest
    fraction (``lit_fraction``); ``heat_lit_cells`` applies them, once per cell whatever the number of
    solid cells that feed it, and resets them."""
    c = wp.tid()
    # k fastest, the memory order of the (i, j, k) arrays: neighbouring threads touch
    # neighbouring addresses (coalesced on CUDA)
    k = c % sz
    j = (c // sz) % sy
    i = c // (sz * sy)
    gas = fuel_released[i, j, k]
    if gas <= 0.0:
        return
    mid = material_id[i, j, k]
    tau = heating_time[mid]
    heat_frac = float(1.0)
    if tau > 0.0:
        heat_frac = 1.0 - wp.exp(-dt / tau)
    # volatiles leaving a surface above its ignition temperature enter the gas already burning: the
    # cells that receive them are at least as hot as the surface (paper 6: "ignition")
    ts = surface_temperature[i, j, k]
    lit = ts >= ignition_temperature[mid]
    p = s_origin + wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5) * s_dx
    # release the gas just outside the surface, not inside the solid it came from
    n = grad_phi(phi, i, j, k, sx, sy, sz)
    x = surface_point_world(p, n, phi[i, j, k], s_dx, offset, lat_lo, lat_hi, lat_cell, lnx, lny, lnz, tet_v,
                            rest_inv, rest_x0, deformed, pose_R[0], pose_v[0])
    rho = gas / (f_dx * f_dx * f_dx)
    # into the gas cell that holds the release point: the flame the fuel feeds stands over the
    # surface that released it, not a cell ahead of it (a trilinear splat spreads the fuel, and the
    # heat it releases, a fluid cell along the surface)
    g = (x - f_origin) / f_dx
    # a release point on a cell face (within TIE of a cell: a solid cell centre that coincides with a
    # fluid face) is split evenly between the cells on either side, so that mirror-symmetric inputs
    # feed mirror-symmetric cells; floor() alone would pick a side by round-off
    lo = wp.vec3i(0)
    hi = wp.vec3i(0)
    top = wp.vec3i(nx - 1, ny - 1, nz - 1)
    for a in range(3):
        b = int(wp.floor(g[a]))
        f = g[a] - float(b)
        lo[a] = wp.clamp(b, 0, top[a])
        hi[a] = lo[a]
        if f < TIE:
            lo[a] = wp.clamp(b - 1, 0, top[a])
        elif f > 1.0 - TIE:
            hi[a] = wp.clamp(b + 1, 0, top[a])
    parts = float((hi[0] - lo[0] + 1) * (hi[1] - lo[1] + 1) * (hi[2] - lo[2] + 1))
    share = float(0.0)
    for q in range(8):
        ci = lo[0] + (q & 1)
        cj = lo[1] + ((q >> 1) & 1)
        ck = lo[2] + ((q >> 2) & 1)
        if ci <= hi[0] and cj <= hi[1] and ck <= hi[2]:
            if solid[ci, cj, ck] < 0.5:
                wp.atomic_add(fuel, ci, cj, ck, rho / parts)
                share += 1.0 / parts
                if lit:
                    wp.atomic_max(lit_temperature, ci, cj, ck, ts)
                    wp.atomic_max(lit_fraction, ci, cj, ck, heat_frac)
    if share > 1.0 - 1.0e-6:
        wp.atomic_add(injected, 0, wp.float64(gas))
        return
    # the share that fell on solid cells: splatted over the gas cells around the point
    rho = rho * (1.0 - share)
    c0, w0 = cell_stencil(f_origin, f_dx, nx, ny, nz, x)
    i0 = c0[0]
    j0 = c0[1]
    k0 = c0[2]
    fx = w0[0]
    fy = w0[1]
    fz = w0[2]
    # where that cell is solid: trilinear weights over the gas cells only (renormalised), so no fuel lands inside a solid
    wsum = float(0.0)
    for q in range(8):
        di = q & 1
        dj = (q >> 1) & 1
        dk = (q >> 2) & 1
        w = wp.where(di == 1, fx, 1.0 - fx) * wp.where(dj == 1, fy, 1.0 - fy) * wp.where(dk == 1, fz, 1.0 - fz)
        if solid[i0 + di, j0 + dj, k0 + dk] < 0.5:
            wsum += w
    for q in range(8):
        di = q & 1
        dj = (q >> 1) & 1
        dk = (q >> 2) & 1
        w = wp.where(di == 1, fx, 1.0 - fx) * wp.where(dj == 1, fy, 1.0 - fy) * wp.where(dk == 1, fz, 1.0 - fz)
        gas_cell = solid[i0 + di, j0 + dj, k0 + dk] < 0.5
        if wsum > 0.0:
            if gas_cell:
                wp.atomic_add(fuel, i0 + di, j0 + dj, k0 + dk, rho * w / wsum)
        else:
            wp.atomic_add(fuel, i0 + di, j0 + dj, k0 + dk, rho * w)
        if lit and gas_cell and w > 0.0:
            wp.atomic_max(lit_temperature, i0 + di, j0 + dj, k0 + dk, ts)
            wp.atomic_max(lit_fraction, i0 + di, j0 + dj, k0 + dk, heat_frac)
    wp.atomic_add(injected, 0, wp.float64(gas))  # float64: float32 totals drop increments below half an ulp


@wp.kernel
def sample_gas_temperature(
    s_origin: wp.vec3, s_dx: float, sx: int, sy: int, sz: int, phi: wp.array3d(dtype=float), near: float,
    offset: float,
    lat_lo: wp.vec3, lat_hi: wp.vec3, lat_cell: wp.vec3, lnx: int, lny: int, lnz: int,
    tet_v: wp.array2d(dtype=wp.int32), rest_inv: wp.array(dtype=wp.mat33), rest_x0: wp.array(dtype=wp.vec3),
    deformed: wp.array(dtype=wp.vec3),
    pose_R: wp.array(dtype=wp.mat33), pose_v: wp.array(dtype=wp.vec3),
    f_origin: wp.vec3, f_dx: float, nx: int, ny: int, nz: int, temperature: wp.array3d(dtype=float),
    flame: wp.array3d(dtype=float), u: wp.array3d(dtype=float), v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float), gas_temperature: wp.array3d(dtype=float), gas_flame: wp.array3d(dtype=float),
    gas_velocity: wp.array3d(dtype=wp.vec3), up: wp.vec3, surface_up: wp.array3d(dtype=float),
    gas_up: wp.array3d(dtype=wp.vec3), gas_point: wp.array3d(dtype=wp.vec3),
):
    """Step 3: the gas temperature [K], flame intensity [0..1] and velocity [m/s] next to each local
    cell inside the solid or within ``near`` [m] of its surface, sampled in the world at the
    forward-mapped position of the cell's nearest surface point pushed ``offset`` [m] outward; the
    velocity turned into the solid's local frame by the inverse of the rigid pose's rotation; the
    cosine between the surface's outward normal there, in the world, and ``up`` (a unit vector
    against gravity, or zero); ``up`` turned into the solid's local frame the same way; and the world
    sample point itself into ``gas_point`` [m] (``coupling.subgrid`` reads it)."""
    c = wp.tid()
    # k fastest, the memory order of the (i, j, k) arrays: neighbouring threads touch
    # neighbouring addresses (coalesced on CUDA)
    k = c % sz
    j = (c // sz) % sy
    i = c // (sz * sy)
    d = phi[i, j, k]
    if d > near:
        return
    p = s_origin + wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5) * s_dx
    n = grad_phi(phi, i, j, k, sx, sy, sz)
    x, nw = surface_frame_world(p, n, d, s_dx, offset, lat_lo, lat_hi, lat_cell, lnx, lny, lnz, tet_v,
                                rest_inv, rest_x0, deformed, pose_R[0], pose_v[0])
    surface_up[i, j, k] = wp.dot(nw, up)
    gas_point[i, j, k] = x
    gas_temperature[i, j, k] = sample_cell_centred(temperature, f_origin, f_dx, nx, ny, nz, x)
    gas_flame[i, j, k] = sample_cell_centred(flame, f_origin, f_dx, nx, ny, nz, x)
    gas_velocity[i, j, k] = wp.transpose(pose_R[0]) * sample_velocity(u, v, w, (x - f_origin) / f_dx)
    gas_up[i, j, k] = wp.transpose(pose_R[0]) * up


@wp.kernel
def local_to_world(points: wp.array(dtype=wp.vec3), lat_lo: wp.vec3, lat_hi: wp.vec3, lat_cell: wp.vec3,
                   lnx: int, lny: int, lnz: int, tet_v: wp.array2d(dtype=wp.int32),
                   rest_inv: wp.array(dtype=wp.mat33), rest_x0: wp.array(dtype=wp.vec3),
                   deformed: wp.array(dtype=wp.vec3), pose_R: wp.array(dtype=wp.mat33),
                   pose_v: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
    """Rest points (mesh vertices) -> world: forward FFD (clamped into the lattice), then the pose."""
    v = wp.tid()
    p = clamp_to_box(points[v], lat_lo, lat_hi)
    xd, t, b = forward_point(p, lat_lo, lat_cell, lnx, lny, lnz, 1.0e-3, tet_v, rest_inv, rest_x0, deformed)
    out[v] = pose_R[0] * xd + pose_v[0]


@wp.kernel
def deformed_to_world(deformed: wp.array(dtype=wp.vec3), pose_R: wp.array(dtype=wp.mat33),
                      pose_v: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
    v = wp.tid()
    out[v] = pose_R[0] * deformed[v] + pose_v[0]


@wp.kernel
def heat_lit_cells(temperature: wp.array3d(dtype=float), lit_temperature: wp.array3d(dtype=float),
                   lit_fraction: wp.array3d(dtype=float)):
    """After ``inject_fuel``: a gas cell that received lit volatiles moves toward their surface
    temperature [K] by ``lit_fraction`` of the difference (1: to it), never down; both records are
    reset to 0 for the next substep."""
    c = decode(wp.tid(), temperature.shape[1], temperature.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    ts = lit_temperature[i, j, k]
    if ts <= 0.0:
        return
    t = temperature[i, j, k]
    if ts > t:
        fr = lit_fraction[i, j, k]
        temperature[i, j, k] = wp.where(fr >= 1.0, ts, t + (ts - t) * fr)
    lit_temperature[i, j, k] = 0.0
    lit_fraction[i, j, k] = 0.0


@wp.kernel
def splat_residue(
    s_origin: wp.vec3, s_dx: float, sx: int, sy: int, sz: int, residue: wp.array3d(dtype=float),
    lat_lo: wp.vec3, lat_hi: wp.vec3, lat_cell: wp.vec3, lnx: int, lny: int, lnz: int,
    tet_v: wp.array2d(dtype=wp.int32), rest_inv: wp.array(dtype=wp.mat33), rest_x0: wp.array(dtype=wp.vec3),
    deformed: wp.array(dtype=wp.vec3), pose_R: wp.array(dtype=wp.mat33), pose_v: wp.array(dtype=wp.vec3),
    f_origin: wp.vec3, f_dx: float, nx: int, ny: int, nz: int, smoke: wp.array3d(dtype=float),
    total: wp.array(dtype=wp.float64),
):
    """The residue [kg] of each released solid cell into the gas's smoke [kg/m^3] at the cell's
    forward-mapped world centre (trilinear weights summing to 1: mass exact); ``total`` += it."""
    c = wp.tid()
    k = c % sz
    j = (c // sz) % sy
    i = c // (sz * sy)
    r = residue[i, j, k]
    if r <= 0.0:
        return
    p = clamp_to_box(s_origin + wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5) * s_dx, lat_lo, lat_hi)
    xd, t, b = forward_point(p, lat_lo, lat_cell, lnx, lny, lnz, 1.0e-3, tet_v, rest_inv, rest_x0, deformed)
    x = pose_R[0] * xd + pose_v[0]
    c0, w0 = cell_stencil(f_origin, f_dx, nx, ny, nz, x)
    rho = r / (f_dx * f_dx * f_dx)
    for q in range(8):
        di = q & 1
        dj = (q >> 1) & 1
        dk = (q >> 2) & 1
        w = (wp.where(di == 1, w0[0], 1.0 - w0[0]) * wp.where(dj == 1, w0[1], 1.0 - w0[1])
             * wp.where(dk == 1, w0[2], 1.0 - w0[2]))
        wp.atomic_add(smoke, c0[0] + di, c0[1] + dj, c0[2] + dk, rho * w)
    wp.atomic_add(total, 0, wp.float64(r))
