"""Pressure projection of the MAC velocity onto div u = S: the divergence and correction kernels and
the host stage (``Projector``) around the Poisson solve (``fluid.pressure.PressureSolver``).

Solid cells and wall domain faces are Neumann (their faces keep the velocity the force stage
imposed); open domain faces are Dirichlet (p = 0 [Pa] outside). S [1/s] is the combustion's
expansion source. ``divergence`` and ``project`` run the same kernels on arrays a caller hands in
(for tests and tools; each call allocates its buffers).
"""
from __future__ import annotations

import warp as wp

from fluid.boundary import enforce_boundary_faces
from fluid.grid import FluidGrid, zeros_like_grid
from fluid.pressure import PressureSolver
from fluid.reduce import launch, launch_reduce_over
from fluid.sampling import cells_along, component, decode, face_sides
from fluid.reduce import block_max, block_sum, grid_stride

wp.set_module_options({"enable_backward": False})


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
    # every load issued before the tests (see apply_face_force); an off-grid side loads the other
    # side's cell and is selected away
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


# ----------------------------------------------------------------------------------------------
# host stage

class Projector:
    """Buffers and launch sequence of the pressure projection div u = S on one grid."""

    def __init__(self, grid: FluidGrid, device, tolerance, max_iterations):
        self.grid = grid
        self.device = device
        self.walls_lo = [int(not grid.is_open(f)) for f in ("x_min", "y_min", "z_min")]
        self.walls_hi = [int(not grid.is_open(f)) for f in ("x_max", "y_max", "z_max")]
        self.closed = int(grid.closed)
        self.solver = PressureSolver(shape=grid.shape, dx=grid.dx, boundary=dict(grid.boundary), device=device,
                                     tolerance=float(tolerance), max_iterations=int(max_iterations))
        """The pressure solver (``fluid.pressure.PressureSolver``)."""
        self.rhs = wp.zeros(grid.shape, dtype=float, device=device)
        """Right-hand side -(rho/dt)(D - S) [Pa/m^2], shape (nx, ny, nz)."""
        self.div_error = wp.zeros(grid.shape, dtype=float, device=device)
        """D - S after the projection [1/s], shape (nx, ny, nz); 0 in solids."""
        self.acc = wp.zeros(2, dtype=wp.float64, device=device)
        """Sum of the rhs and count of fluid cells (closed-domain compatibility shift)."""
        self.max_div = wp.zeros(1, dtype=float, device=device)
        """max |D - S| over fluid cells after the last projection [1/s], shape (1,)."""

    def enforce(self, vel, solid, solid_velocity):
        for c in range(3):
            launch(enforce_boundary_faces, vel[c],
                    [vel[c], solid, solid_velocity, c, self.walls_lo[c], self.walls_hi[c]], self.device)

    def project(self, vel, source, solid, solid_velocity, pressure, dt, rho, enforced=False):
        """``enforced``: the faces already hold their boundary values (``apply_face_force`` of
        the step imposes them), else they are imposed first."""
        g, d = self.grid, self.device
        u, v, w = vel
        inv_dx = 1.0 / g.dx
        scale = -rho / dt
        if not enforced:
            self.enforce(vel, solid, solid_velocity)
        self.acc.zero_()
        launch_reduce_over(divergence_rhs, self.rhs, [u, v, w, source, solid, self.rhs, inv_dx, scale, self.closed, self.acc], d)
        if self.closed:
            launch(remove_mean, self.rhs, [self.rhs, solid, self.acc], d)
        self.solver.solve(self.rhs, solid, pressure)
        coef = dt / (rho * g.dx)
        for c in range(3):
            launch(pressure_correct_face, vel[c],
                    [vel[c], pressure, solid, c, coef, self.walls_lo[c], self.walls_hi[c]], d)
        self.max_div.zero_()
        launch_reduce_over(divergence_error, self.div_error, [u, v, w, source, solid, self.div_error, inv_dx, 1.0 / scale,
                                                     self.closed, self.acc, self.max_div], d)


def divergence(u, v, w, grid: FluidGrid, source=None, solid=None):
    """Return D - S per cell [1/s] (D the face-flux divergence; 0 in solid cells)."""
    device = u.device
    solid = zeros_like_grid(grid, device) if solid is None else solid
    source = zeros_like_grid(grid, device) if source is None else source
    out = zeros_like_grid(grid, device)
    acc = wp.zeros(2, dtype=wp.float64, device=device)
    mx = wp.zeros(1, dtype=float, device=device)
    launch_reduce_over(divergence_error, out, [u, v, w, source, solid, out, 1.0 / grid.dx, 0.0, 0, acc, mx], device)
    return out


def project(u, v, w, dt: float, grid: FluidGrid, air_density: float = 1.2, solid=None, solid_velocity=None,
            source=None, pressure=None, tolerance: float = 1e-5, max_iterations: int = 200):
    """Return (u, v, w, pressure, info): copies of the MAC velocity made to satisfy div u = S.

    Walls and solid cells are Neumann (faces take the solid's velocity or 0); open faces have
    p = 0 outside. ``info`` holds ``max_divergence`` [1/s] (max |D - S| over fluid cells, after a
    closed domain's compatibility shift), ``iterations`` and ``residual`` (host reads).
    """
    device = u.device
    solid = zeros_like_grid(grid, device) if solid is None else solid
    solid_velocity = zeros_like_grid(grid, device, wp.vec3) if solid_velocity is None else solid_velocity
    source = zeros_like_grid(grid, device) if source is None else source
    pressure = zeros_like_grid(grid, device) if pressure is None else wp.clone(pressure)
    vel = (wp.clone(u), wp.clone(v), wp.clone(w))
    proj = Projector(grid, device, tolerance, max_iterations)
    proj.project(vel, source, solid, solid_velocity, pressure, float(dt), float(air_density))
    st = proj.solver.stats()
    info = {"max_divergence": float(proj.max_div.numpy()[0]), "iterations": int(st["iterations"]),
            "residual": float(st["residual"]), "divergence_error": proj.div_error}
    return vel[0], vel[1], vel[2], pressure, info
