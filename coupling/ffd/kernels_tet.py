"""Warp functions and kernels of the tetrahedral FFD map (paper 3.4 and 4, fig. 6).

``forward_point`` and ``inverse_point`` are ``@wp.func`` so that coupling's exchange kernels can
map single points inside their own kernels; TetMap (tetmap.py) wraps them in batch kernels.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def tet_bary(x: wp.vec3, x0: wp.vec3, minv: wp.mat33):
    """Barycentric weights (b0, b1, b2, b3) of x in the tet with vertex 0 at x0 and
    minv = inverse([x1 - x0, x2 - x0, x3 - x0]) (columns)."""
    l = minv * (x - x0)
    return wp.vec4(1.0 - l[0] - l[1] - l[2], l[0], l[1], l[2])


@wp.func
def bary_min(b: wp.vec4):
    return wp.min(wp.min(b[0], b[1]), wp.min(b[2], b[3]))


@wp.func
def bary_eval(b: wp.vec4, t: int, tet_v: wp.array2d(dtype=wp.int32),
              pos: wp.array(dtype=wp.vec3)):
    return (pos[tet_v[t, 0]] * b[0] + pos[tet_v[t, 1]] * b[1] + pos[tet_v[t, 2]] * b[2]
            + pos[tet_v[t, 3]] * b[3])


@wp.func
def forward_point(x: wp.vec3, lat_lo: wp.vec3, lat_cell: wp.vec3, nx: int, ny: int, nz: int,
                  tol: float, tet_v: wp.array2d(dtype=wp.int32),
                  rest_inv: wp.array(dtype=wp.mat33), rest_x0: wp.array(dtype=wp.vec3),
                  deformed: wp.array(dtype=wp.vec3)):
    """Local (rest) point x [m] -> deformed-local point [m], tet index (-1 outside), weights.

    The rest cell comes straight from the regular rest grid; of its 5 tets the one where x has
    the largest smallest barycentric weight is used. Outside the lattice (beyond tol cells)
    returns (x, -1, 0).
    """
    f = wp.cw_div(x - lat_lo, lat_cell)
    if f[0] < -tol or f[1] < -tol or f[2] < -tol:
        return x, -1, wp.vec4(0.0)
    if f[0] > float(nx) + tol or f[1] > float(ny) + tol or f[2] > float(nz) + tol:
        return x, -1, wp.vec4(0.0)
    ci = wp.clamp(int(wp.floor(f[0])), 0, nx - 1)
    cj = wp.clamp(int(wp.floor(f[1])), 0, ny - 1)
    ck = wp.clamp(int(wp.floor(f[2])), 0, nz - 1)
    cell = ci + nx * (cj + ny * ck)
    best = int(-1)
    best_m = float(-1.0e30)
    best_b = wp.vec4(0.0)
    for q in range(5):
        t = cell * 5 + q
        b = tet_bary(x, rest_x0[t], rest_inv[t])
        m = bary_min(b)
        if m > best_m:
            best_m = m
            best = t
            best_b = b
    return bary_eval(best_b, best, tet_v, deformed), best, best_b


@wp.func
def inverse_point(x: wp.vec3, tet_count: int, tol: float, tet_v: wp.array2d(dtype=wp.int32),
                  def_inv: wp.array(dtype=wp.mat33), def_x0: wp.array(dtype=wp.vec3),
                  def_valid: wp.array(dtype=wp.int32), rest: wp.array(dtype=wp.vec3),
                  bvh: wp.uint64, use_bvh: int):
    """Deformed-local point x [m] -> rest point [m], tet index (-1 not found), weights.

    Point location among the deformed tets: every tet (use_bvh 0) or the tets whose bounding
    boxes a BVH query returns (use_bvh 1); the tet with the largest smallest barycentric weight
    wins and counts as containing x when that weight is >= -tol. The same weights evaluated on
    the rest tet give the rest point. Not found returns (x, -1, 0).
    """
    best = int(-1)
    best_m = float(-1.0e30)
    best_b = wp.vec4(0.0)
    if use_bvh != 0:
        query = wp.bvh_query_aabb(bvh, x, x)
        t = int(0)
        while wp.bvh_query_next(query, t):
            if def_valid[t] != 0:
                b = tet_bary(x, def_x0[t], def_inv[t])
                m = bary_min(b)
                if m > best_m:
                    best_m = m
                    best = t
                    best_b = b
    else:
        for t in range(tet_count):
            if def_valid[t] != 0:
                b = tet_bary(x, def_x0[t], def_inv[t])
                m = bary_min(b)
                if m > best_m:
                    best_m = m
                    best = t
                    best_b = b
    if best < 0 or best_m < -tol:
        return x, -1, wp.vec4(0.0)
    return bary_eval(best_b, best, tet_v, rest), best, best_b


@wp.kernel
def tet_update(tet_v: wp.array2d(dtype=wp.int32), pos: wp.array(dtype=wp.vec3),
               pad: float, inv: wp.array(dtype=wp.mat33), x0: wp.array(dtype=wp.vec3),
               valid: wp.array(dtype=wp.int32), lowers: wp.array(dtype=wp.vec3),
               uppers: wp.array(dtype=wp.vec3)):
    """Per tet: inverse edge matrix, first vertex, validity, padded bounds.

    Valid means oriented as at rest (the rest tets are positive, ``tetrahedralize``) and not
    degenerate: det > 1e-9 scale^3 for the longest edge from vertex 0, scale [m]. An inverted tet
    is invalid, so the inverse map never locates a point in it.
    """
    t = wp.tid()
    a = pos[tet_v[t, 0]]
    b = pos[tet_v[t, 1]]
    c = pos[tet_v[t, 2]]
    d = pos[tet_v[t, 3]]
    m = wp.matrix_from_cols(b - a, c - a, d - a)
    det = wp.determinant(m)
    scale = wp.max(wp.max(wp.length(b - a), wp.length(c - a)), wp.length(d - a))
    x0[t] = a
    if det > 1.0e-9 * scale * scale * scale:
        inv[t] = wp.inverse(m)
        valid[t] = 1
    else:
        inv[t] = wp.mat33(0.0)
        valid[t] = 0
    lo = wp.min(wp.min(a, b), wp.min(c, d))
    hi = wp.max(wp.max(a, b), wp.max(c, d))
    p = wp.vec3(pad * scale)
    lowers[t] = lo - p
    uppers[t] = hi + p


@wp.kernel
def forward_batch(points: wp.array(dtype=wp.vec3), lat_lo: wp.vec3, lat_cell: wp.vec3,
                  nx: int, ny: int, nz: int, tol: float, tet_v: wp.array2d(dtype=wp.int32),
                  rest_inv: wp.array(dtype=wp.mat33), rest_x0: wp.array(dtype=wp.vec3),
                  deformed: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3),
                  out_tet: wp.array(dtype=wp.int32), out_bary: wp.array(dtype=wp.vec4)):
    i = wp.tid()
    y, t, b = forward_point(points[i], lat_lo, lat_cell, nx, ny, nz, tol, tet_v, rest_inv,
                            rest_x0, deformed)
    out[i] = y
    out_tet[i] = t
    out_bary[i] = b


@wp.kernel
def inverse_batch(points: wp.array(dtype=wp.vec3), tet_count: int, tol: float,
                  tet_v: wp.array2d(dtype=wp.int32), def_inv: wp.array(dtype=wp.mat33),
                  def_x0: wp.array(dtype=wp.vec3), def_valid: wp.array(dtype=wp.int32),
                  rest: wp.array(dtype=wp.vec3), bvh: wp.uint64, use_bvh: int,
                  out: wp.array(dtype=wp.vec3), out_tet: wp.array(dtype=wp.int32),
                  out_bary: wp.array(dtype=wp.vec4)):
    i = wp.tid()
    y, t, b = inverse_point(points[i], tet_count, tol, tet_v, def_inv, def_x0, def_valid, rest,
                            bvh, use_bvh)
    out[i] = y
    out_tet[i] = t
    out_bary[i] = b


# ---------------------------------------------------------------------------------------------
# Lattice quality: orientation and edge lengths of the deformed tets (every FFD update)
# ---------------------------------------------------------------------------------------------


@wp.func
def tet_det(a: wp.vec3, b: wp.vec3, c: wp.vec3, d: wp.vec3):
    """6 x the signed volume [m^3] of the tet (a, b, c, d)."""
    return wp.determinant(wp.matrix_from_cols(b - a, c - a, d - a))


@wp.func
def tet_edge_ratio(a: wp.vec3, b: wp.vec3, c: wp.vec3, d: wp.vec3, ra: wp.vec3, rb: wp.vec3,
                   rc: wp.vec3, rd: wp.vec3):
    """Smallest ratio of the tet's 6 edge lengths (a..d) to their rest lengths (ra..rd)."""
    r = wp.length(b - a) / wp.length(rb - ra)
    r = wp.min(r, wp.length(c - a) / wp.length(rc - ra))
    r = wp.min(r, wp.length(d - a) / wp.length(rd - ra))
    r = wp.min(r, wp.length(c - b) / wp.length(rc - rb))
    r = wp.min(r, wp.length(d - b) / wp.length(rd - rb))
    return wp.min(r, wp.length(d - c) / wp.length(rd - rc))


@wp.kernel
def quality_reset(out: wp.array(dtype=float)):
    """out = (min volume ratio, bad tet count, min edge ratio) before ``tet_quality``."""
    out[0] = 1.0e30
    out[1] = 0.0
    out[2] = 1.0e30


@wp.kernel
def tet_quality(tet_v: wp.array2d(dtype=wp.int32), rest: wp.array(dtype=wp.vec3),
                pos: wp.array(dtype=wp.vec3), bound: float, out: wp.array(dtype=float)):
    """Per tet the signed volume ratio r = det(deformed edges) / det(rest edges) [1] (negative:
    inverted) and the smallest edge ratio deformed / rest length [1]: out[0] = min r,
    out[1] += 1 for every tet with r <= bound (inverted or nearly flat; NaN counts too),
    out[2] = min edge ratio (atomics; ``quality_reset`` first)."""
    t = wp.tid()
    i0 = tet_v[t, 0]
    i1 = tet_v[t, 1]
    i2 = tet_v[t, 2]
    i3 = tet_v[t, 3]
    r = tet_det(pos[i0], pos[i1], pos[i2], pos[i3]) / tet_det(rest[i0], rest[i1], rest[i2],
                                                             rest[i3])
    e = tet_edge_ratio(pos[i0], pos[i1], pos[i2], pos[i3], rest[i0], rest[i1], rest[i2],
                       rest[i3])
    wp.atomic_min(out, 0, r)
    wp.atomic_min(out, 2, e)
    if not (r > bound):
        wp.atomic_add(out, 1, 1.0)


@wp.kernel
def quality_accumulate(out: wp.array(dtype=float), worst: wp.array(dtype=float)):
    """worst = the worst of ``worst`` and this update's ``out`` (one thread)."""
    worst[0] = wp.min(worst[0], out[0])
    worst[1] = wp.max(worst[1], out[1])
    worst[2] = wp.min(worst[2], out[2])
