"""The coupling of the free solids' rigid motion (``solid.rigid.RigidWorld``) with the solid and the
gas, all Warp kernels (no host reads):

* ``mass_moments``: each solid cell's remaining mass at its FFD-mapped (deformed-local) centre ->
  the body's mass, first and second moments (so the rigid body's mass, centre of mass and inertia
  follow the burn and the bend);
* ``pressure_force``: the gas pressure [Pa] on every fluid face between one of the solid's
  resolved fluid cells (occupancy above one half) and a gas cell: ``p dx^2`` pushing into the solid;
* ``drag_force``: the sub-grid normal drag on each of the solid's windward surface cells (those the
  gas flows into, u_rel . n < 0), ``0.5 rho C_d (u_rel . n)^2 A`` along -n, with u_rel the gas velocity one fluid cell outside
  the forward-mapped surface point minus the surface's rigid velocity there, n the outward normal
  in the world and A the cell's exposed area (the solid's resolution, not the fluid's, so a solid
  thinner than a fluid cell, a match or a sheet, still feels the gas); a face with no gas in front
  of it (its sample point outside the domain or below the ground: lying on the table) gets none;
* ``box_transforms``: each collision box to its deformed lattice cell (centre, and the frame of its
  edges).

Both forces add their torque about the body frame's origin. What moves the gas back: the solid's
boundary velocity (rigid and FFD) in the fluid's projection, as for any pose; the drag's reaction
on the gas is not applied (it is a sub-grid force the grid does not resolve).
"""
from __future__ import annotations

import warp as wp

from fluid.sampling import sample_velocity

from .ffd.kernels_tet import forward_point
from .kernels import clamp_to_box, grad_phi, surface_frame_world

wp.set_module_options({"enable_backward": False})


@wp.kernel
def mass_moments(s_origin: wp.vec3, s_dx: float, sx: int, sy: int, sz: int, mass: wp.array3d(dtype=wp.float64),
                 lat_lo: wp.vec3, lat_hi: wp.vec3, lat_cell: wp.vec3, lnx: int, lny: int, lnz: int,
                 tet_v: wp.array2d(dtype=wp.int32), rest_inv: wp.array(dtype=wp.mat33),
                 rest_x0: wp.array(dtype=wp.vec3), deformed: wp.array(dtype=wp.vec3),
                 vertex_velocity: wp.array(dtype=wp.vec3), b: int, acc: wp.array2d(dtype=wp.float64)):
    """acc[b] += (m, m x, m x x^T, m dx^2 / 6, m v) of each cell with mass, x its deformed-local centre
    and v the FFD's velocity there (the lattice vertices' last motion through the same weights)."""
    c = wp.tid()
    k = c % sz
    j = (c // sz) % sy
    i = c // (sz * sy)
    m = mass[i, j, k]
    if m <= wp.float64(0.0):
        return
    p = clamp_to_box(s_origin + wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5) * s_dx, lat_lo, lat_hi)
    x, t, bw = forward_point(p, lat_lo, lat_cell, lnx, lny, lnz, 1.0e-3, tet_v, rest_inv, rest_x0, deformed)
    x0 = wp.float64(x[0])
    x1 = wp.float64(x[1])
    x2 = wp.float64(x[2])
    wp.atomic_add(acc, b, 0, m)
    wp.atomic_add(acc, b, 1, m * x0)
    wp.atomic_add(acc, b, 2, m * x1)
    wp.atomic_add(acc, b, 3, m * x2)
    wp.atomic_add(acc, b, 4, m * x0 * x0)
    wp.atomic_add(acc, b, 5, m * x1 * x1)
    wp.atomic_add(acc, b, 6, m * x2 * x2)
    wp.atomic_add(acc, b, 7, m * x0 * x1)
    wp.atomic_add(acc, b, 8, m * x0 * x2)
    wp.atomic_add(acc, b, 9, m * x1 * x2)
    wp.atomic_add(acc, b, 10, m * wp.float64(s_dx * s_dx / 6.0))
    if t >= 0:
        vl = (vertex_velocity[tet_v[t, 0]] * bw[0] + vertex_velocity[tet_v[t, 1]] * bw[1]
              + vertex_velocity[tet_v[t, 2]] * bw[2] + vertex_velocity[tet_v[t, 3]] * bw[3])
        wp.atomic_add(acc, b, 11, m * wp.float64(vl[0]))
        wp.atomic_add(acc, b, 12, m * wp.float64(vl[1]))
        wp.atomic_add(acc, b, 13, m * wp.float64(vl[2]))


@wp.func
def add_force(acc: wp.array2d(dtype=float), b: int, f: wp.vec3, r: wp.vec3):
    tau = wp.cross(r, f)
    wp.atomic_add(acc, b, 0, f[0])
    wp.atomic_add(acc, b, 1, f[1])
    wp.atomic_add(acc, b, 2, f[2])
    wp.atomic_add(acc, b, 3, tau[0])
    wp.atomic_add(acc, b, 4, tau[1])
    wp.atomic_add(acc, b, 5, tau[2])


@wp.kernel
def pressure_force(f_origin: wp.vec3, f_dx: float, nx: int, ny: int, nz: int, solid: wp.array3d(dtype=float),
                   world_phi: wp.array3d(dtype=float), pressure: wp.array3d(dtype=float),
                   pose_v: wp.array(dtype=wp.vec3), b: int, acc: wp.array2d(dtype=float)):
    """The gas pressure on the solid's resolved fluid cells: on each face to a gas cell inside the
    domain, p_gas dx^2 along the face's normal into the solid, at the face's centre."""
    c = wp.tid()
    i = c % nx
    j = (c // nx) % ny
    k = c // (nx * ny)
    if solid[i, j, k] <= 0.5 or world_phi[i, j, k] >= 0.0:
        return
    x = f_origin + wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5) * f_dx
    area = f_dx * f_dx
    for q in range(6):
        ax = q // 2
        s = 2 * (q % 2) - 1  # -1, +1
        ii = i
        jj = j
        kk = k
        if ax == 0:
            ii = i + s
        elif ax == 1:
            jj = j + s
        else:
            kk = k + s
        if ii < 0 or jj < 0 or kk < 0 or ii >= nx or jj >= ny or kk >= nz:
            continue
        if solid[ii, jj, kk] > 0.5:
            continue
        d = wp.vec3(0.0)
        d[ax] = float(s)
        # the gas on the +s side pushes along -s
        f = d * (-pressure[ii, jj, kk] * area)
        add_force(acc, b, f, x + d * (0.5 * f_dx) - pose_v[0])


@wp.kernel
def drag_force(s_origin: wp.vec3, s_dx: float, sx: int, sy: int, sz: int, phi: wp.array3d(dtype=float),
               surface_area: wp.array3d(dtype=float), offset: float,
               lat_lo: wp.vec3, lat_hi: wp.vec3, lat_cell: wp.vec3, lnx: int, lny: int, lnz: int,
               tet_v: wp.array2d(dtype=wp.int32), rest_inv: wp.array(dtype=wp.mat33),
               rest_x0: wp.array(dtype=wp.vec3), deformed: wp.array(dtype=wp.vec3),
               pose_R: wp.array(dtype=wp.mat33), pose_v: wp.array(dtype=wp.vec3),
               f_origin: wp.vec3, f_dx: float, f_hi: wp.vec3, u: wp.array3d(dtype=float), v: wp.array3d(dtype=float),
               w: wp.array3d(dtype=float), up: wp.vec3, ground: float, has_ground: int,
               half_rho_cd: float, b: int, acc: wp.array2d(dtype=float)):
    """The sub-grid normal drag 0.5 rho C_d (u_rel . n)^2 A into each windward surface cell. A face
    whose gas sample point lies outside the domain or below the ground plane has no gas in front of
    it (it lies on the floor or against a wall): no drag."""
    c = wp.tid()
    k = c % sz
    j = (c // sz) % sy
    i = c // (sz * sy)
    area = surface_area[i, j, k]
    if area <= 0.0:
        return
    p = s_origin + wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5) * s_dx
    n = grad_phi(phi, i, j, k, sx, sy, sz)
    x, nw = surface_frame_world(p, n, phi[i, j, k], s_dx, offset, lat_lo, lat_hi, lat_cell, lnx, lny, lnz, tet_v,
                                rest_inv, rest_x0, deformed, pose_R[0], pose_v[0])
    if x[0] < f_origin[0] or x[1] < f_origin[1] or x[2] < f_origin[2] or x[0] > f_hi[0] or x[1] > f_hi[1] or x[2] > f_hi[2]:
        return
    if has_ground != 0 and wp.dot(x, up) < ground:
        return
    ug = sample_velocity(u, v, w, (x - f_origin) / f_dx)
    r = x - nw * offset - pose_v[0]  # the surface point, from the body frame's origin
    us = pose_v[1] + wp.cross(pose_v[2], r)
    un = wp.dot(ug - us, nw)
    if un >= 0.0:  # a leeward face (the gas leaves it, e.g. the flame rising off a burning top): no push
        return
    add_force(acc, b, nw * (half_rho_cd * un * wp.abs(un) * area), r)


@wp.kernel
def box_transforms(deformed: wp.array(dtype=wp.vec3), lnx: int, lny: int, cells: wp.array(dtype=wp.int32),
                   offsets: wp.array(dtype=wp.vec3), start: int, shape_transform: wp.array(dtype=wp.transform)):
    """Collision box ``start + n`` to lattice cell c = cells[n]: the cell's frame from its mean x and y
    edges (Gram-Schmidt) and its centre the mean of its 8 deformed corners; the box sits at its rest
    ``offsets[n]`` from that centre, turned with the frame."""
    n = wp.tid()
    c = cells[n]
    ci = c % lnx
    cj = (c // lnx) % lny
    ck = c // (lnx * lny)
    centre = wp.vec3(0.0)
    ex = wp.vec3(0.0)
    ey = wp.vec3(0.0)
    for q in range(8):
        a = q & 1
        bb = (q >> 1) & 1
        cc = (q >> 2) & 1
        x = deformed[(ci + a) + (lnx + 1) * ((cj + bb) + (lny + 1) * (ck + cc))]
        centre += x * 0.125
        ex += x * (float(2 * a - 1) * 0.25)
        ey += x * (float(2 * bb - 1) * 0.25)
    e0 = wp.normalize(ex)
    e1 = ey - e0 * wp.dot(ey, e0)
    e1 = wp.normalize(e1)
    e2 = wp.cross(e0, e1)
    M = wp.matrix_from_cols(e0, e1, e2)
    shape_transform[start + n] = wp.transform(centre + M * offsets[n], wp.quat_from_matrix(M))
