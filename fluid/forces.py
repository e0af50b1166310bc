"""Body forces on the gas: ideal-gas buoyancy and smoke weight against the scene's gravity vector,
and vorticity confinement (Fedkiw, Stam & Jensen 2001), computed at cell centres and applied on
the faces in the same pass that imposes the face boundary conditions. Accelerations in m/s^2.
``FluidSolver.step`` launches them.
"""
from __future__ import annotations

import warp as wp
from fluid.boundary import face_boundary
from fluid.sampling import axis_unit, cells_along, component, decode, face_sides

wp.set_module_options({"enable_backward": False})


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
    # every load issued before the tests (a dependent load waits for the one before it)
    q, qa, ca = face_sides(c, comp, n)
    fq = force[qa[0], qa[1], qa[2]]
    fc = force[ca[0], ca[1], ca[2]]
    acc = wp.where(a > 0, fq, 0.0) + wp.where(a < n, fc, 0.0)
    cnt = wp.where(a > 0, 1.0, 0.0) + wp.where(a < n, 1.0, 0.0)
    f_out[c[0], c[1], c[2]] = face_boundary(damping * f_in[c[0], c[1], c[2]] + dt * acc / cnt, solid,
                                            solid_velocity, c, comp, wall_lo, wall_hi)
