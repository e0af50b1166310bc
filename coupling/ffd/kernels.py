"""Warp kernels of the FFD value mapping and proxy deformation (paper 4 and 5).

One Warp module: mapping (solid surface cells -> proxy faces), stick eq. 1-3, sheet eq. 4-6,
spring projection (sheet relaxation, box lattice). Sizes are kernel arguments. Face slots are
``cell * 6 + face`` with faces ordered (+x, -x, +y, -y, +z, -z) of the local axes.
"""
from typing import Any

import warp as wp

from solid.levelset import EMPTY

wp.set_module_options({"enable_backward": False})

MODE_STICK = 0
MODE_SHEET = 1
MODE_BOX = 2


@wp.func
def axis_unit(ax: int):
    if ax == 0:
        return wp.vec3(1.0, 0.0, 0.0)
    if ax == 1:
        return wp.vec3(0.0, 1.0, 0.0)
    return wp.vec3(0.0, 0.0, 1.0)


@wp.func
def phi_clamped(phi: wp.array3d(dtype=float), i: int, j: int, k: int):
    ii = wp.clamp(i, 0, phi.shape[0] - 1)
    jj = wp.clamp(j, 0, phi.shape[1] - 1)
    kk = wp.clamp(k, 0, phi.shape[2] - 1)
    return phi[ii, jj, kk]


@wp.func
def is_outside(phi: wp.array3d(dtype=float), i: int, j: int, k: int, level: float):
    """True where (i, j, k) lies beyond the grid or holds no material (phi >= level, EMPTY dx)."""
    if i < 0 or j < 0 or k < 0:
        return True
    if i >= phi.shape[0] or j >= phi.shape[1] or k >= phi.shape[2]:
        return True
    return phi[i, j, k] >= level


# ---------------------------------------------------------------------------------------------
# Mapping (paper 4: cylindrical, paper 5: orthogonal top/bottom, box: by normal)
# ---------------------------------------------------------------------------------------------


@wp.kernel
def map_clear(t_sum: wp.array(dtype=float), p_sum: wp.array(dtype=float),
              count: wp.array(dtype=float)):
    s = wp.tid()
    t_sum[s] = 0.0
    p_sum[s] = 0.0
    count[s] = 0.0


@wp.kernel
def map_accumulate(phi: wp.array3d(dtype=float), temperature: wp.array3d(dtype=float),
                   pyrolysis: wp.array3d(dtype=float), origin: wp.vec3, dx: float,
                   centre_offset: float, lat_lo: wp.vec3, lat_cell: wp.vec3, nx: int, ny: int,
                   nz: int, mode: int, long_axis: int, normal_axis: int,
                   t_sum: wp.array(dtype=float), p_sum: wp.array(dtype=float),
                   count: wp.array(dtype=float)):
    """Adds each solid surface cell's temperature [K] and pyrolysis rate [kg/(m^2 s)] to one face.

    A surface cell holds material (phi < EMPTY dx, solid/'s ``is_material``) and has at least one
    of its 6 neighbours empty (phi >= EMPTY dx) or beyond the grid, so every cell with a pyrolysis
    rate is mapped. The level is solid/'s on purpose: a face lying on cell faces (a sheet's, in its
    local grid) leaves phi = dx/2 up to round-off in the empty layer beside it, and a bare dx/2
    took such a layer for material (the empty cells, never heated, then cooled the face's mean and
    drove or stopped the fold by the last digit of phi; docs/ffd.md). count accumulates the
    (possibly half) weights.
    """
    i, j, k = wp.tid()
    level = EMPTY * dx
    if phi[i, j, k] >= level:
        return
    surface = (is_outside(phi, i - 1, j, k, level) or is_outside(phi, i + 1, j, k, level)
               or is_outside(phi, i, j - 1, k, level) or is_outside(phi, i, j + 1, k, level)
               or is_outside(phi, i, j, k - 1, level) or is_outside(phi, i, j, k + 1, level))
    if not surface:
        return
    x = origin + wp.vec3(float(i) + centre_offset, float(j) + centre_offset,
                         float(k) + centre_offset) * dx
    # outward normal direction: grad phi (central differences, clamped at the grid border)
    g = wp.vec3(phi_clamped(phi, i + 1, j, k) - phi_clamped(phi, i - 1, j, k),
                phi_clamped(phi, i, j + 1, k) - phi_clamped(phi, i, j - 1, k),
                phi_clamped(phi, i, j, k + 1) - phi_clamped(phi, i, j, k - 1))
    rel = x - lat_lo
    ci = wp.clamp(int(wp.floor(rel[0] / lat_cell[0])), 0, nx - 1)
    cj = wp.clamp(int(wp.floor(rel[1] / lat_cell[1])), 0, ny - 1)
    ck = wp.clamp(int(wp.floor(rel[2] / lat_cell[2])), 0, nz - 1)
    cell = ci + nx * (cj + ny * ck)
    face = int(-1)
    if mode == MODE_STICK:
        # cylindrical mapping: the side face the offset from the stick axis points at,
        # offsets measured in half-widths so a non-square cross-section is fair; a cell on a
        # diagonal (a tie) counts half on each of the two faces
        a = (long_axis + 1) % 3
        b = (long_axis + 2) % 3
        oa = (rel[a] - 0.5 * lat_cell[a]) / (0.5 * lat_cell[a])
        ob = (rel[b] - 0.5 * lat_cell[b]) / (0.5 * lat_cell[b])
        fa = 2 * a
        if oa < 0.0:
            fa = fa + 1
        fb = 2 * b
        if ob < 0.0:
            fb = fb + 1
        wa = float(1.0)
        if wp.abs(wp.abs(oa) - wp.abs(ob)) <= 1.0e-4 * wp.max(wp.abs(oa), wp.abs(ob)):
            wa = 0.5
        elif wp.abs(oa) < wp.abs(ob):
            wa = 0.0
        if wa > 0.0:
            wp.atomic_add(t_sum, cell * 6 + fa, wa * temperature[i, j, k])
            wp.atomic_add(p_sum, cell * 6 + fa, wa * pyrolysis[i, j, k])
            wp.atomic_add(count, cell * 6 + fa, wa)
        if wa < 1.0:
            wb = 1.0 - wa
            wp.atomic_add(t_sum, cell * 6 + fb, wb * temperature[i, j, k])
            wp.atomic_add(p_sum, cell * 6 + fb, wb * pyrolysis[i, j, k])
            wp.atomic_add(count, cell * 6 + fb, wb)
        return
    elif mode == MODE_SHEET:
        # orthogonal mapping: top or bottom by the sign of the normal's thin-axis component;
        # edge cells (normal nearly in-plane) by their side of the mid-plane
        s = g[normal_axis]
        if wp.abs(s) <= 1.0e-3 * wp.length(g):
            s = rel[normal_axis] - 0.5 * lat_cell[normal_axis]
        face = 2 * normal_axis
        if s < 0.0:
            face = face + 1
    else:
        ax = int(0)
        if wp.abs(g[1]) > wp.abs(g[ax]):
            ax = 1
        if wp.abs(g[2]) > wp.abs(g[ax]):
            ax = 2
        if g[ax] == 0.0:
            return
        face = 2 * ax
        if g[ax] < 0.0:
            face = face + 1
    slot = cell * 6 + face
    wp.atomic_add(t_sum, slot, temperature[i, j, k])
    wp.atomic_add(p_sum, slot, pyrolysis[i, j, k])
    wp.atomic_add(count, slot, 1.0)


@wp.kernel
def map_finalize(t_sum: wp.array(dtype=float), p_sum: wp.array(dtype=float),
                 count: wp.array(dtype=float), face_t: wp.array(dtype=float),
                 face_p: wp.array(dtype=float)):
    """Face averages; a face nothing maps to reads 0 K and 0 (it fails every threshold)."""
    s = wp.tid()
    n = count[s]
    if n > 0.0:
        face_t[s] = t_sum[s] / n
        face_p[s] = p_sum[s] / n
    else:
        face_t[s] = 0.0
        face_p[s] = 0.0


# ---------------------------------------------------------------------------------------------
# Eq. 1-3: the rotation rate of a pair of opposing faces
# ---------------------------------------------------------------------------------------------


@wp.func
def eq3_rate(ti: float, tj: float, pi: float, pj: float, alpha: float, beta: float,
             t_thresh: float, p_thresh: float):
    """dD/dt = alpha (T_i - T_j) + beta (P_i - P_j) when both faces pass both thresholds [rad/s]."""
    if ti >= t_thresh and tj >= t_thresh and pi >= p_thresh and pj >= p_thresh:
        return alpha * (ti - tj) + beta * (pi - pj)
    return 0.0


@wp.kernel
def stick_rate(face_t: wp.array(dtype=float), face_p: wp.array(dtype=float), long_axis: int,
               alpha: float, beta: float, t_thresh: float, p_thresh: float, max_rate: float,
               max_angle: float, dt: float, theta: wp.array(dtype=wp.vec2)):
    """Integrates the two bend angles [rad] of each stick segment (eq. 1-3).

    theta[s][0] bends toward +a, theta[s][1] toward +b, a = (L+1)%3, b = (L+2)%3.
    """
    s = wp.tid()
    a = (long_axis + 1) % 3
    b = (long_axis + 2) % 3
    base = s * 6  # the other lattice dims are 1, so segment s is cell s
    ra = eq3_rate(face_t[base + 2 * a], face_t[base + 2 * a + 1], face_p[base + 2 * a],
                  face_p[base + 2 * a + 1], alpha, beta, t_thresh, p_thresh)
    rb = eq3_rate(face_t[base + 2 * b], face_t[base + 2 * b + 1], face_p[base + 2 * b],
                  face_p[base + 2 * b + 1], alpha, beta, t_thresh, p_thresh)
    rate = wp.vec2(ra, rb)
    rl = wp.length(rate)
    if rl > max_rate:
        rate = rate * (max_rate / rl)
    th = theta[s] + rate * dt
    tl = wp.length(th)
    if tl > max_angle:
        th = th * (max_angle / tl)
    theta[s] = th


@wp.func
def quat_exp(omega: wp.vec3):
    ang = wp.length(omega)
    if ang < 1.0e-12:
        return wp.quat_identity()
    return wp.quat_from_axis_angle(omega / ang, ang)


@wp.kernel
def stick_chain(theta: wp.array(dtype=wp.vec2), seg_count: int, long_axis: int,
                axis_origin: wp.vec3, seg_len: float, anchor: int,
                station_rot: wp.array(dtype=wp.mat33), station_pos: wp.array(dtype=wp.vec3)):
    """Chains the rigid segment rotations (fig. 5) into station frames; one thread.

    Station s (the cross-section at axial index s) gets a rotation R_s and an axis point p_s.
    Segment s is bent about its centre: from station s go half a segment along the frame's axis,
    turn by the segment's rotation, go the other half. The chain is built from the tail; the
    anchor then fixes the tail (1), the head (2), or (0) the |theta|-weighted centre of the
    active segments with half the total turn undone, so that a single active segment turns the
    tail side by -theta/2 and the head side by +theta/2 about its own centre.
    """
    e = axis_unit(long_axis)
    ea = axis_unit((long_axis + 1) % 3)
    eb = axis_unit((long_axis + 2) % 3)
    q = wp.quat_identity()
    p = axis_origin
    station_rot[0] = wp.quat_to_matrix(q)
    station_pos[0] = p
    half = 0.5 * seg_len
    wsum = float(0.0)
    pd = wp.vec3(0.0)
    p0 = wp.vec3(0.0)
    for s in range(seg_count):
        th = theta[s]
        # bend toward +a: rotation about e x a = b; toward +b: about e x b = -a
        omega = eb * th[0] - ea * th[1]
        c = p + wp.quat_rotate(q, e * half)
        c0 = axis_origin + e * (seg_len * (float(s) + 0.5))
        w = wp.length(omega)
        wsum += w
        pd += c * w
        p0 += c0 * w
        q = wp.normalize(q * quat_exp(omega))
        p = c + wp.quat_rotate(q, e * half)
        station_rot[s + 1] = wp.quat_to_matrix(q)
        station_pos[s + 1] = p
    rc = wp.quat_identity()
    pa = wp.vec3(0.0)
    pb = wp.vec3(0.0)
    if anchor == 2:
        rc = wp.quat_inverse(q)
        pa = p
        pb = axis_origin + e * (seg_len * float(seg_count))
    elif anchor == 0 and wsum > 0.0:
        r = wp.quat_inverse(q)
        if r[3] < 0.0:
            r = wp.quat(-r[0], -r[1], -r[2], -r[3])
        rc = wp.normalize(wp.quat(r[0], r[1], r[2], r[3] + 1.0))  # half of r
        pa = pd / wsum
        pb = p0 / wsum
    if anchor != 1:
        m = wp.quat_to_matrix(rc)
        for s in range(seg_count + 1):
            station_rot[s] = m * station_rot[s]
            station_pos[s] = m * (station_pos[s] - pa) + pb


@wp.kernel
def stick_vertices(rest: wp.array(dtype=wp.vec3), nx: int, ny: int, long_axis: int,
                   axis_origin: wp.vec3, seg_len: float, station_rot: wp.array(dtype=wp.mat33),
                   station_pos: wp.array(dtype=wp.vec3), deformed: wp.array(dtype=wp.vec3)):
    """Places each lattice vertex rigidly with its station: x_d = p_s + R_s (x - p_s^0)."""
    v = wp.tid()
    i = v % (nx + 1)
    j = (v / (nx + 1)) % (ny + 1)
    k = v / ((nx + 1) * (ny + 1))
    s = i
    if long_axis == 1:
        s = j
    elif long_axis == 2:
        s = k
    ps0 = axis_origin + axis_unit(long_axis) * (seg_len * float(s))
    deformed[v] = station_pos[s] + station_rot[s] * (rest[v] - ps0)


# ---------------------------------------------------------------------------------------------
# Eq. 4-6: sheet folding
# ---------------------------------------------------------------------------------------------


@wp.kernel
def sheet_rate(face_t: wp.array(dtype=float), face_p: wp.array(dtype=float), normal_axis: int,
               alpha: float, beta: float, t_thresh: float, p_thresh: float, max_rate: float,
               max_amount: float, dt: float, amount: wp.array(dtype=float)):
    """Integrates each sheet cell's fold amount D_i [rad] from its top (+n) and bottom faces."""
    c = wp.tid()
    top = c * 6 + 2 * normal_axis
    r = eq3_rate(face_t[top], face_t[top + 1], face_p[top], face_p[top + 1], alpha, beta,
                 t_thresh, p_thresh)
    r = wp.clamp(r, -max_rate, max_rate)
    amount[c] = wp.clamp(amount[c] + r * dt, -max_amount, max_amount)


@wp.func
def sheet_plane_axes(normal_axis: int):
    """The sheet's two in-plane lattice axes (p0 < p1) for its normal axis."""
    p0 = (normal_axis + 1) % 3
    p1 = (normal_axis + 2) % 3
    if p1 < p0:
        return p1, p0
    return p0, p1


@wp.kernel
def sheet_displace(rest: wp.array(dtype=wp.vec3), amount: wp.array(dtype=float), nx: int,
                   ny: int, cell_count: int, normal_axis: int, lat_lo: wp.vec3,
                   lat_cell: wp.vec3, fold_gain: float, pull_gain: float, falloff_cells: float,
                   edge_side: int, deformed: wp.array(dtype=wp.vec3)):
    """V'_j = V_j + sum_i D_i dist_u(i,j) (D1_ij n + D2_ij (-v)) (eq. 4-6), from the rest lattice.

    Cell i's fold axis u is the lattice axis p0 when its in-plane parity is even, else p1 (the
    strip along u rotates about the cell, like the stick); v is the other in-plane axis.
    dist_u = |(V_j - c_i).u| [m] (``edge_side`` 0); with ``edge_side`` 1 only the part of the strip
    toward the sheet's nearer edge along u moves, dist_u = max(0, (V_j - c_i).u s_i) with s_i = -1
    when the cell lies nearer the lower edge, +1 the upper, and half of |(V_j - c_i).u| on both
    sides for a cell midway; t = (pi/2) |(V_j - c_i).v| / R with R = falloff_cells cells;
    D1 = fold_gain cos(t) moves along the sheet normal n toward the contracting face;
    D2 = pull_gain t cos(t) pulls in-plane toward the axis (never past it). Both vanish for t >=
    pi/2.
    """
    vid = wp.tid()
    x = rest[vid]
    p0, p1 = sheet_plane_axes(normal_axis)
    n_hat = axis_unit(normal_axis)
    dims = wp.vec3(float(nx), float(ny), float(cell_count / (nx * ny)))
    disp = wp.vec3(0.0)
    for c in range(cell_count):
        d = amount[c]
        if d == 0.0:
            continue
        ci = c % nx
        cj = (c / nx) % ny
        ck = c / (nx * ny)
        centre = lat_lo + wp.cw_mul(wp.vec3(float(ci) + 0.5, float(cj) + 0.5, float(ck) + 0.5),
                                    lat_cell)
        idx = wp.vec3i(ci, cj, ck)
        parity = (idx[p0] + idx[p1]) % 2
        u = p0
        va = p1
        if parity == 1:
            u = p1
            va = p0
        du = wp.abs(x[u] - centre[u])
        if edge_side != 0:
            below = centre[u] - lat_lo[u]  # distance to the lower edge along u [m]
            above = lat_lo[u] + dims[u] * lat_cell[u] - centre[u]
            off = x[u] - centre[u]
            if below < above - 1.0e-6 * lat_cell[u]:
                du = wp.max(-off, 0.0)
            elif above < below - 1.0e-6 * lat_cell[u]:
                du = wp.max(off, 0.0)
            else:
                du = 0.5 * du
        dv = x[va] - centre[va]
        radius = falloff_cells * lat_cell[va]
        t = 0.5 * wp.pi * wp.abs(dv) / radius
        if t >= 0.5 * wp.pi:
            continue
        w = wp.cos(t)
        disp += n_hat * (d * du * fold_gain * w)
        pull = wp.min(wp.abs(d) * du * pull_gain * t * w, wp.abs(dv))
        if dv > 0.0:
            disp -= axis_unit(va) * pull
        elif dv < 0.0:
            disp += axis_unit(va) * pull
    deformed[vid] = x + disp


# ---------------------------------------------------------------------------------------------
# Springs: Jacobi position projection (sheet relaxation, box lattice)
# ---------------------------------------------------------------------------------------------


@wp.func
def spring_correction(corr: wp.array(dtype=wp.vec3), cnt: wp.array(dtype=float), i: int, j: int,
                      d: wp.vec3, l: float, target: float):
    """Accumulates the position-based correction that brings spring (i, j) of vector d = x[j] - x[i]
    and length l [m] to length ``target`` [m], half to each end, and counts it for both."""
    delta = d * (0.5 * (l - target) / l)
    wp.atomic_add(corr, i, delta)
    wp.atomic_sub(corr, j, delta)
    wp.atomic_add(cnt, i, 1.0)
    wp.atomic_add(cnt, j, 1.0)


@wp.kernel
def spring_project(x: wp.array(dtype=wp.vec3), pairs: wp.array2d(dtype=wp.int32),
                   rest_len: wp.array(dtype=float), stretch_only: int, max_stretch: float,
                   corr: wp.array(dtype=wp.vec3), cnt: wp.array(dtype=float)):
    """Each spring's half correction toward its target length, accumulated per vertex.

    stretch_only: 1 projects only springs longer than (1 + max_stretch) rest_len back to that
    length (sheet relaxation: a stretch limiter, not a volume preserver); 0 projects every spring
    to rest_len (box lattice equilibrium).
    """
    s = wp.tid()
    i = pairs[s, 0]
    j = pairs[s, 1]
    d = x[j] - x[i]
    l = wp.length(d)
    if l < 1.0e-20:
        return
    target = rest_len[s]
    if stretch_only != 0:
        target = rest_len[s] * (1.0 + max_stretch)
        if l <= target:
            return
    spring_correction(corr, cnt, i, j, d, l, target)


@wp.kernel
def spring_apply(x: wp.array(dtype=wp.vec3), corr: wp.array(dtype=wp.vec3),
                 cnt: wp.array(dtype=float), omega: float):
    """x += omega * (mean correction of the vertex's active springs); clears the accumulators."""
    v = wp.tid()
    n = cnt[v]
    if n > 0.0:
        x[v] = x[v] + corr[v] * (omega / n)
    corr[v] = wp.vec3(0.0)
    cnt[v] = 0.0


@wp.kernel
def spring_residual(x: wp.array(dtype=wp.vec3), pairs: wp.array2d(dtype=wp.int32),
                    rest_len: wp.array(dtype=float), ref_len: wp.array(dtype=float),
                    out: wp.array(dtype=float)):
    """out[0] = max |l/rest_len - 1|, out[1] = max (l/ref_len - 1) over the springs."""
    s = wp.tid()
    l = wp.length(x[pairs[s, 1]] - x[pairs[s, 0]])
    wp.atomic_max(out, 0, wp.abs(l / rest_len[s] - 1.0))
    wp.atomic_max(out, 1, l / ref_len[s] - 1.0)


@wp.kernel
def fill_float(a: wp.array(dtype=float), value: float):
    a[wp.tid()] = value


# ---------------------------------------------------------------------------------------------
# General (box) lattice: permanent contraction of springs near pyrolysing faces (paper 3.3)
# ---------------------------------------------------------------------------------------------


@wp.kernel
def box_strain_rate(face_t: wp.array(dtype=float), face_p: wp.array(dtype=float),
                    alpha: float, beta: float, t_thresh: float, p_thresh: float, cap: float,
                    dt: float, strain: wp.array(dtype=float)):
    """Face contraction strain += (alpha (T - T_thresh) + beta P) dt above both thresholds."""
    s = wp.tid()
    t = face_t[s]
    p = face_p[s]
    if t >= t_thresh and p >= p_thresh:
        rate = alpha * (t - t_thresh) + beta * p
        strain[s] = wp.min(strain[s] + wp.max(rate, 0.0) * dt, cap)


@wp.kernel
def box_vertex_strain(strain: wp.array(dtype=float), nx: int, ny: int,
                      vstrain: wp.array(dtype=float)):
    """Each vertex takes the largest strain of the faces it lies on."""
    slot = wp.tid()
    e = strain[slot]
    if e <= 0.0:
        return
    c = slot / 6
    f = slot % 6
    ax = f / 2
    side = 1 - f % 2
    ci = c % nx
    cj = (c / nx) % ny
    ck = c / (nx * ny)
    for m in range(4):
        b0 = m % 2
        b1 = m / 2
        off = wp.vec3i(0, 0, 0)
        if ax == 0:
            off = wp.vec3i(side, b0, b1)
        elif ax == 1:
            off = wp.vec3i(b0, side, b1)
        else:
            off = wp.vec3i(b0, b1, side)
        v = (ci + off[0]) + (nx + 1) * ((cj + off[1]) + (ny + 1) * (ck + off[2]))
        wp.atomic_max(vstrain, v, e)


@wp.kernel
def box_rest_lengths(pairs: wp.array2d(dtype=wp.int32), rest0: wp.array(dtype=float),
                     vstrain: wp.array(dtype=float), cap: float,
                     rest_len: wp.array(dtype=float)):
    """rest_len = L0 (1 - min(cap, mean of the two end vertices' strains))."""
    s = wp.tid()
    e = 0.5 * (vstrain[pairs[s, 0]] + vstrain[pairs[s, 1]])
    rest_len[s] = rest0[s] * (1.0 - wp.min(cap, e))


# ---------------------------------------------------------------------------------------------
# Keeping the lattice valid (docs/ffd.md): soft projections inside the spring iterations and a
# per-vertex step limit after them
# ---------------------------------------------------------------------------------------------


@wp.func
def tet_det6(a: wp.vec3, b: wp.vec3, c: wp.vec3, d: wp.vec3):
    """6 x the signed volume [m^3] of the tet (a, b, c, d)."""
    return wp.determinant(wp.matrix_from_cols(b - a, c - a, d - a))


@wp.kernel
def spring_min_project(x: wp.array(dtype=wp.vec3), pairs: wp.array2d(dtype=wp.int32),
                       rest0: wp.array(dtype=float), min_ratio: float,
                       corr: wp.array(dtype=wp.vec3), cnt: wp.array(dtype=float)):
    """Each spring shorter than min_ratio of its initial length rest0 [m]: half the shortfall
    from each end, accumulated per vertex (applied by spring_apply); longer springs add nothing."""
    s = wp.tid()
    i = pairs[s, 0]
    j = pairs[s, 1]
    d = x[j] - x[i]
    l = wp.length(d)
    target = rest0[s] * min_ratio
    if l >= target or l < 1.0e-20:
        return
    spring_correction(corr, cnt, i, j, d, l, target)


@wp.kernel
def spring_project_limited(x: wp.array(dtype=wp.vec3), pairs: wp.array2d(dtype=wp.int32),
                           rest_len: wp.array(dtype=float), stretch_only: int,
                           max_stretch: float, rest0: wp.array(dtype=float), min_ratio: float,
                           corr: wp.array(dtype=wp.vec3), cnt: wp.array(dtype=float)):
    """``spring_project`` and ``spring_min_project`` in one launch: each spring's correction
    toward its target, then, when it is shorter than min_ratio of its initial length rest0 [m],
    the correction that lengthens it to that (the same arithmetic as the two kernels)."""
    s = wp.tid()
    i = pairs[s, 0]
    j = pairs[s, 1]
    d = x[j] - x[i]
    l = wp.length(d)
    if l < 1.0e-20:
        return
    target = rest_len[s]
    project = 1
    if stretch_only != 0:
        target = rest_len[s] * (1.0 + max_stretch)
        if l <= target:
            project = 0
    if project != 0:
        spring_correction(corr, cnt, i, j, d, l, target)
    low = rest0[s] * min_ratio
    if l < low:
        spring_correction(corr, cnt, i, j, d, l, low)


@wp.kernel
def tet_volume_project(tet_v: wp.array2d(dtype=wp.int32), rest: wp.array(dtype=wp.vec3),
                       x: wp.array(dtype=wp.vec3), min_ratio: float,
                       corr: wp.array(dtype=wp.vec3), cnt: wp.array(dtype=float)):
    """Each tet whose signed volume ratio (deformed / rest) is below min_ratio: the linearised
    position-based projection of its volume onto min_ratio x rest volume (every vertex moves
    along the volume's gradient, an inverted tet is turned back), accumulated per vertex; tets
    above add nothing."""
    t = wp.tid()
    i0 = tet_v[t, 0]
    i1 = tet_v[t, 1]
    i2 = tet_v[t, 2]
    i3 = tet_v[t, 3]
    a = x[i0]
    b = x[i1]
    c = x[i2]
    d = x[i3]
    target = min_ratio * tet_det6(rest[i0], rest[i1], rest[i2], rest[i3])
    det = tet_det6(a, b, c, d)
    if det >= target:
        return
    g1 = wp.cross(c - a, d - a)
    g2 = wp.cross(d - a, b - a)
    g3 = wp.cross(b - a, c - a)
    g0 = -(g1 + g2 + g3)
    w = wp.dot(g0, g0) + wp.dot(g1, g1) + wp.dot(g2, g2) + wp.dot(g3, g3)
    if w < 1.0e-30:
        return
    lam = (target - det) / w
    wp.atomic_add(corr, i0, g0 * lam)
    wp.atomic_add(corr, i1, g1 * lam)
    wp.atomic_add(corr, i2, g2 * lam)
    wp.atomic_add(corr, i3, g3 * lam)
    wp.atomic_add(cnt, i0, 1.0)
    wp.atomic_add(cnt, i1, 1.0)
    wp.atomic_add(cnt, i2, 1.0)
    wp.atomic_add(cnt, i3, 1.0)


@wp.func
def step_point(x_old: wp.vec3, x_new: wp.vec3, s: float):
    """The fraction s of the step from x_old to x_new; exactly x_new for s >= 1."""
    if s >= 1.0:
        return x_new
    return x_old + (x_new - x_old) * s


@wp.func
def limited_tet_ok(t: int, tet_v: wp.array2d(dtype=wp.int32), rest: wp.array(dtype=wp.vec3),
                   x_old: wp.array(dtype=wp.vec3), x_new: wp.array(dtype=wp.vec3),
                   s: wp.array(dtype=float), min_ratio: float, min_edge: float):
    """True when tet t, its vertices moved by their step fractions s, has a signed volume ratio
    > min_ratio and every edge >= min_edge of its rest length (min_edge 0: no edge bound)."""
    i0 = tet_v[t, 0]
    i1 = tet_v[t, 1]
    i2 = tet_v[t, 2]
    i3 = tet_v[t, 3]
    a = step_point(x_old[i0], x_new[i0], s[i0])
    b = step_point(x_old[i1], x_new[i1], s[i1])
    c = step_point(x_old[i2], x_new[i2], s[i2])
    d = step_point(x_old[i3], x_new[i3], s[i3])
    ra = rest[i0]
    rb = rest[i1]
    rc = rest[i2]
    rd = rest[i3]
    r = tet_det6(a, b, c, d) / tet_det6(ra, rb, rc, rd)
    if not (r > min_ratio):
        return False
    if min_edge > 0.0:
        e = wp.length(b - a) / wp.length(rb - ra)
        e = wp.min(e, wp.length(c - a) / wp.length(rc - ra))
        e = wp.min(e, wp.length(d - a) / wp.length(rd - ra))
        e = wp.min(e, wp.length(c - b) / wp.length(rc - rb))
        e = wp.min(e, wp.length(d - b) / wp.length(rd - rb))
        e = wp.min(e, wp.length(d - c) / wp.length(rd - rc))
        if not (e >= min_edge):
            return False
    return True


@wp.kernel
def step_limit_pass(tet_v: wp.array2d(dtype=wp.int32), rest: wp.array(dtype=wp.vec3),
                    x_old: wp.array(dtype=wp.vec3), x_new: wp.array(dtype=wp.vec3),
                    adj_start: wp.array(dtype=wp.int32), adj_tets: wp.array(dtype=wp.int32),
                    s_in: wp.array(dtype=float), min_ratio: float, min_edge: float, final: int,
                    s_out: wp.array(dtype=float)):
    """One pass of the step limit, per vertex: when any of its tets (adj_tets[adj_start[v] ..
    adj_start[v + 1]]) fails ``limited_tet_ok`` at the fractions s_in, the vertex's fraction
    becomes half the smallest fraction of a failing tet's vertices (0 when ``final``); else it
    keeps s_in. Reads s_in only, writes s_out: deterministic, no atomics."""
    v = wp.tid()
    s = s_in[v]
    lo = s
    bad = int(0)
    for q in range(adj_start[v], adj_start[v + 1]):
        t = adj_tets[q]
        if not limited_tet_ok(t, tet_v, rest, x_old, x_new, s_in, min_ratio, min_edge):
            bad = 1
            for m in range(4):
                lo = wp.min(lo, s_in[tet_v[t, m]])
    if bad != 0:
        if final != 0:
            s = 0.0
        else:
            s = 0.5 * lo
    s_out[v] = s


@wp.kernel
def step_limit_apply(x_old: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3),
                     s: wp.array(dtype=float), limited: wp.array(dtype=wp.int32)):
    """x = x_old + s (x - x_old) where the step was cut (s < 1), counted in limited[0]; the
    other vertices keep x bit for bit."""
    v = wp.tid()
    if s[v] < 1.0:
        x[v] = step_point(x_old[v], x[v], s[v])
        wp.atomic_add(limited, 0, 1)


@wp.kernel
def step_limit_check(tet_v: wp.array2d(dtype=wp.int32), rest: wp.array(dtype=wp.vec3),
                     x_old: wp.array(dtype=wp.vec3), x_new: wp.array(dtype=wp.vec3),
                     s: wp.array(dtype=float), min_ratio: float, min_edge: float,
                     bad: wp.array(dtype=wp.int32)):
    """bad[0] = 1 when any tet fails ``limited_tet_ok`` at the step fractions s."""
    t = wp.tid()
    if not limited_tet_ok(t, tet_v, rest, x_old, x_new, s, min_ratio, min_edge):
        bad[0] = 1


@wp.kernel
def undo(bad: wp.array(dtype=wp.int32), old: wp.array(dtype=Any), a: wp.array(dtype=Any)):
    """a = old where bad[0] (an undone update); generic over the element type (float, vec2,
    vec3, mat33: one overload each)."""
    i = wp.tid()
    if bad[0] != 0:
        a[i] = old[i]


@wp.kernel
def count_undone(bad: wp.array(dtype=wp.int32), vertex_count: int,
                 limited: wp.array(dtype=wp.int32)):
    """limited[0] += vertex_count for an undone update (one thread)."""
    if bad[0] != 0:
        limited[0] = limited[0] + vertex_count


@wp.kernel
def mark_bad_cells(tet_v: wp.array2d(dtype=wp.int32), rest: wp.array(dtype=wp.vec3),
                   x_old: wp.array(dtype=wp.vec3), x_new: wp.array(dtype=wp.vec3),
                   s: wp.array(dtype=float), min_ratio: float, min_edge: float,
                   bad_cell: wp.array(dtype=wp.int32)):
    """bad_cell[c] = 1 for every lattice cell c holding a tet that fails ``limited_tet_ok`` (tet
    5 c + q belongs to cell c)."""
    t = wp.tid()
    if not limited_tet_ok(t, tet_v, rest, x_old, x_new, s, min_ratio, min_edge):
        bad_cell[t / 5] = 1


@wp.kernel
def sheet_revert_cells(bad_cell: wp.array(dtype=wp.int32), old: wp.array(dtype=float),
                       amount: wp.array(dtype=float), nx: int, ny: int, cell_count: int,
                       normal_axis: int, reach_cells: float, edge_side: int,
                       limited: wp.array(dtype=wp.int32)):
    """Undo this update's fold increment of every sheet cell whose fold moves a vertex of a cell
    marked in ``bad_cell``: cell i's strip (``sheet_displace``) moves the vertices less than
    falloff_cells from its centre across its fold axis, so it reaches cell b when their centres lie
    less than ``reach_cells`` (falloff_cells + 1/2) apart along i's in-plane axis v (and, with
    ``edge_side``, when b is i or lies on the side of i that its fold moves). Each undone cell adds
    its 8 vertices to ``limited``."""
    i = wp.tid()
    if amount[i] == old[i]:
        return
    p0, p1 = sheet_plane_axes(normal_axis)
    idx = wp.vec3i(i % nx, (i / nx) % ny, i / (nx * ny))
    va = p1
    u = p0
    if (idx[p0] + idx[p1]) % 2 == 1:
        va = p0
        u = p1
    dims = wp.vec3i(nx, ny, cell_count / (nx * ny))
    # the side of the strip that moves: -1 below the cell along u, +1 above, 0 both
    side = int(0)
    if edge_side != 0:
        twice = 2 * idx[u] + 1 - dims[u]  # twice the cell centre's offset from the sheet's middle
        if twice < 0:
            side = -1
        elif twice > 0:
            side = 1
    for b in range(cell_count):
        if bad_cell[b] != 0:
            bidx = wp.vec3i(b % nx, (b / nx) % ny, b / (nx * ny))
            ahead = bidx[u] - idx[u]
            if wp.abs(float(bidx[va] - idx[va])) < reach_cells and ahead * side >= 0:
                amount[i] = old[i]
                wp.atomic_add(limited, 0, 8)
                return
