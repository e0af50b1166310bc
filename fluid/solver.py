"""The world-space fire solver (``FluidSolver``) and pure-function operators on its grid.

A fractional-step smoke/fire solver on a MAC grid (Fedkiw, Stam & Jensen 2001; Nguyen, Fedkiw &
Jensen 2002), one ``step(dt)`` per substep:

1. fuel found inside solid cells (pyrolysis splats) moves to the neighbouring gas cells;
2. advection of velocity, temperature, fuel, smoke and flame with the velocity at the start of
   the step: semi-Lagrangian with an RK2 backtrace, or MacCormack with the clamping limiter
   (Selle et al. 2008), per field; the fuel optionally gets a global conservative correction;
3. combustion (heat release, smoke, flame, expansion source S) and cooling/dissipation;
4. forces: ideal-gas buoyancy and smoke weight against the gravity vector, vorticity confinement,
   applied on the faces in the same pass that imposes the face boundary conditions (0 on walls,
   the solid's velocity on faces touching a solid);
5. projection: div u = S with solids and walls Neumann (their faces keep the values of step 4)
   and open domain faces Dirichlet (p = 0 outside), solved by ``fluid.pressure.PressureSolver``;
6. the temperature is extended one cell into solids (for coupling's surface sampling).

The step holds no host reads and keeps every array's identity (``coupling`` holds references to
``fuel``, ``solid``...): intermediate results live in scratch buffers and each stage writes back
into the canonical arrays, so the step can be captured as a graph and replayed.

The module-level functions ``advect_scalar``, ``advect_velocity``, ``divergence`` and ``project``
run the same kernels on arrays a test hands in (PhiFlow style).
"""
from __future__ import annotations

import numpy as np
import warp as wp

from . import kernels as K
from .grid import FluidGrid
from .params import FluidParams
from .reduce import launch_reduce

_ORDER = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")


def _launch(kernel, arr, inputs, device):
    wp.launch(kernel, dim=arr.size, inputs=inputs, device=device)


def _reduce(kernel, arr, inputs, device):
    """A reduction kernel over the items of ``arr`` (fluid/reduce.py)."""
    launch_reduce(kernel, arr.size, inputs, device)


def _face_shapes(shape):
    nx, ny, nz = shape
    return ((nx + 1, ny, nz), (nx, ny + 1, nz), (nx, ny, nz + 1))


def _check_scheme(scheme):
    if scheme not in ("semi_lagrangian", "maccormack"):
        raise ValueError(f"advection scheme {scheme!r} must be 'semi_lagrangian' or 'maccormack'")


class _Advector:
    """Scratch buffers and launch sequence of the advection stage on one grid."""

    def __init__(self, grid: FluidGrid, device, cell_mc: bool, face_mc: bool):
        self.device = device
        self.shape = grid.shape
        lo, hi = grid.open_flags()
        self.open_lo = wp.vec3i(*lo)
        self.open_hi = wp.vec3i(*hi)
        z3 = lambda s: wp.zeros(s, dtype=float, device=device)  # noqa: E731
        mc_shape = grid.shape if cell_mc else (1, 1, 1)
        self.cell_lo = wp.zeros(mc_shape, dtype=wp.vec4, device=device)
        """Smallest of the four fields over the stencil at each cell centre's departure point,
        packed (MacCormack's clamp; the semi-Lagrangian step traces inside its kernel)."""
        self.cell_hi = wp.zeros(mc_shape, dtype=wp.vec4, device=device)
        """Largest of the four fields there, packed."""
        self.dep_cell_fwd = wp.zeros(mc_shape, dtype=wp.vec3, device=device)
        """Forward-traced points of the cell centres (MacCormack's reverse step)."""
        self.packed = wp.zeros(grid.shape, dtype=wp.vec4, device=device)
        """The four advected fields packed per cell (``kernels.pack4``), shape (nx, ny, nz), vec4."""
        self.cell_hat = wp.zeros(mc_shape, dtype=wp.vec4, device=device)
        """Forward semi-Lagrangian results of the four fields, packed (MacCormack)."""
        fs = _face_shapes(grid.shape)
        # the semi-Lagrangian velocity traces each face inside its advection kernel
        self.dep_face = [wp.zeros(s, dtype=wp.vec3, device=device) for s in fs] if face_mc else None
        self.dep_face_fwd = [wp.zeros(s, dtype=wp.vec3, device=device) for s in fs] if face_mc else None
        self.face_hat = [z3(s) for s in fs] if face_mc else None
        self.face_bar = [z3(s) for s in fs] if face_mc else None

    def cells(self, u, v, w, dtdx, ins, outs, schemes, solid, ambients):
        """Advect four cell-centred fields ins -> outs with the MAC velocity (u, v, w) at the start
        of the step; ``schemes`` and ``ambients`` (inflow value through open faces) per field.
        The four fields are first packed per cell (``kernels.pack4``). Then, semi-Lagrangian only:
        one launch (trace and step); with a MacCormack field: two, the forward step (storing its
        result, the range of its stencil and the forward point) and the reverse step with the
        clamped correction."""
        lo, hi, d = self.open_lo, self.open_hi, self.device
        amb = wp.vec4(*[float(a) for a in ambients])
        mc = [1.0 if sc == "maccormack" else 0.0 for sc in schemes]
        a, hat = self.packed, self.cell_hat
        _launch(K.pack4, a, [*ins, a], d)
        if not any(mc):
            _launch(K.advect_cells_traced, a, [u, v, w, a, *outs, hat, self.cell_lo, self.cell_hi, self.dep_cell_fwd,
                                               solid, lo, hi, amb, dtdx, 0], d)
            return
        _launch(K.advect_cells_traced, a, [u, v, w, a, *outs, hat, self.cell_lo, self.cell_hi, self.dep_cell_fwd,
                                           solid, lo, hi, amb, dtdx, 1], d)
        _launch(K.advect_cells_mc2, a, [a, hat, *outs, self.cell_lo, self.cell_hi, self.dep_cell_fwd, solid, lo, hi,
                                        amb, wp.vec4(*mc)], d)

    def velocity(self, u, v, w, outs, dtdx, scheme):
        """Self-advection of the MAC velocity (u, v, w) -> outs."""
        d = self.device
        mc = scheme == "maccormack"
        comps = (u, v, w)
        if not mc:
            for c in range(3):
                _launch(K.advect_face_traced, comps[c], [u, v, w, comps[c], outs[c], c, dtdx], d)
            return
        for c in range(3):
            _launch(K.trace_kernel, self.dep_face[c],
                    [u, v, w, self.dep_face[c], self.dep_face_fwd[c], c, dtdx, 1], d)
        for c in range(3):
            f = comps[c]
            hat, bar = self.face_hat[c], self.face_bar[c]
            _launch(K.advect_face_sl, f, [f, hat, self.dep_face[c], c], d)
            _launch(K.advect_face_sl, f, [hat, bar, self.dep_face_fwd[c], c], d)
            _launch(K.advect_face_mc, f, [f, hat, bar, outs[c], self.dep_face[c], c], d)


class _Projector:
    """Buffers and launch sequence of the pressure projection div u = S on one grid."""

    def __init__(self, grid: FluidGrid, device, tolerance, max_iterations):
        from .pressure import PressureSolver  # the other half of the projection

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
            _launch(K.enforce_boundary_faces, vel[c],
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
        _reduce(K.divergence_rhs, self.rhs, [u, v, w, source, solid, self.rhs, inv_dx, scale, self.closed, self.acc], d)
        if self.closed:
            _launch(K.remove_mean, self.rhs, [self.rhs, solid, self.acc], d)
        self.solver.solve(self.rhs, solid, pressure)
        coef = dt / (rho * g.dx)
        for c in range(3):
            _launch(K.pressure_correct_face, vel[c],
                    [vel[c], pressure, solid, c, coef, self.walls_lo[c], self.walls_hi[c]], d)
        self.max_div.zero_()
        _reduce(K.divergence_error, self.div_error, [u, v, w, source, solid, self.div_error, inv_dx, 1.0 / scale,
                                                     self.closed, self.acc, self.max_div], d)


class FluidSolver:
    """Grid fire solver in world space (MAC velocity, cell-centred scalars), see the module doc.

    Args:
        grid: the ``FluidGrid``.
        params: the ``FluidParams``.
        gravity: gravitational acceleration vector [m/s^2]; "up" is -gravity.
        ambient_temperature: temperature of the ambient air [K], > 0; inflow through open faces
            has this temperature.
        device: Warp device ("cpu", "cuda:0", ...).
    """

    def __init__(self, grid: FluidGrid, params: FluidParams | None = None, gravity=(0.0, -9.81, 0.0),
                 ambient_temperature: float = 293.15, device="cpu"):
        if not isinstance(grid, FluidGrid):
            raise ValueError(f"FluidSolver.grid must be a FluidGrid, got {type(grid).__name__}")
        params = FluidParams() if params is None else params
        if not isinstance(params, FluidParams):
            raise ValueError(f"FluidSolver.params must be FluidParams, got {type(params).__name__}")
        gravity = tuple(float(x) for x in gravity)
        if len(gravity) != 3 or not all(np.isfinite(gravity)):
            raise ValueError(f"FluidSolver.gravity must be three finite numbers [m/s^2], got {gravity!r}")
        if not float(ambient_temperature) > 0.0:
            raise ValueError(f"FluidSolver.ambient_temperature = {ambient_temperature!r} [K] must be > 0")
        self.grid = grid
        self.params = params
        self.gravity = gravity
        """Gravitational acceleration [m/s^2]."""
        self.ambient_temperature = float(ambient_temperature)
        """Ambient air temperature [K]."""
        self.device = wp.get_device(device)
        d = self.device
        shape = grid.shape
        fs = _face_shapes(shape)
        z = lambda s: wp.zeros(s, dtype=float, device=d)  # noqa: E731

        self.u = z(fs[0])
        """x velocity on the x faces [m/s], shape (nx+1, ny, nz)."""
        self.v = z(fs[1])
        """y velocity on the y faces [m/s], shape (nx, ny+1, nz)."""
        self.w = z(fs[2])
        """z velocity on the z faces [m/s], shape (nx, ny, nz+1)."""
        self.temperature = wp.full(shape, self.ambient_temperature, dtype=float, device=d)
        """Gas temperature [K], shape (nx, ny, nz)."""
        self.fuel = z(shape)
        """Fuel gas density [kg/m^3], shape (nx, ny, nz); coupling adds pyrolysis fuel here."""
        self.density = z(shape)
        """Smoke density [kg/m^3], shape (nx, ny, nz)."""
        self.flame = z(shape)
        """Flame (reaction intensity) [0..1], shape (nx, ny, nz)."""
        self.pressure = z(shape)
        """Pressure (deviation from ambient) [Pa], shape (nx, ny, nz); warm start of the next solve."""
        self.solid = z(shape)
        """Solid occupancy [1 inside a solid, 0 in gas], shape (nx, ny, nz); written by coupling."""
        self.solid_velocity = wp.zeros(shape, dtype=wp.vec3, device=d)
        """Velocity of the solid in each cell [m/s], shape (nx, ny, nz), vec3; written by coupling."""
        self.source = z(shape)
        """Divergence source S of the combustion expansion [1/s], shape (nx, ny, nz)."""

        # scratch: advected fields, forces
        self._u_adv, self._v_adv, self._w_adv = z(fs[0]), z(fs[1]), z(fs[2])
        self._t_adv, self._f_adv, self._d_adv, self._l_adv = z(shape), z(shape), z(shape), z(shape)
        self._force = [z(shape) for _ in range(3)]  # per component, [m/s^2]
        self._confine = params.vorticity_confinement > 0.0
        self._omega = wp.zeros(shape, dtype=wp.vec3, device=d)
        self._fuel_acc = wp.zeros(3, dtype=wp.float64, device=d)
        self._stat_max = wp.zeros(2, dtype=float, device=d)
        self._stat_sum = wp.zeros(2, dtype=wp.float64, device=d)

        sch = params.schemes()
        self._schemes = sch
        cell_mc = any(sch[f] == "maccormack" for f in ("temperature", "fuel", "density", "flame"))
        self._advector = _Advector(grid, d, cell_mc, sch["velocity"] == "maccormack")
        self._projector = _Projector(grid, d, params.pressure_tolerance, params.pressure_max_iterations)
        self.pressure_solver = self._projector.solver
        """The ``fluid.pressure.PressureSolver`` of the projection."""

    # -- the substep ------------------------------------------------------------------------------
    def step(self, dt: float, timer=None) -> None:
        """Advance one substep of ``dt`` [s]; launches only (no host reads, graph-capturable).

        ``timer`` (optional, for the benchmark; None costs nothing): called with the name of each
        stage as it begins: "advection" (fuel release and advection), "combustion_forces",
        "projection", "ffd_exchange" (the temperature extended into solids for coupling)."""
        dt = float(dt)
        if not dt > 0.0:
            raise ValueError(f"FluidSolver.step: dt = {dt!r} [s] must be > 0")
        p, g, d = self.params, self.grid, self.device
        dtdx = dt / g.dx
        adv = self._advector
        conserve = 1 if p.conserve_fuel else 0

        if timer:
            timer("advection")
        # 1. fuel inside solid cells moves out to the gas
        _launch(K.release_solid_fuel, self.fuel, [self.fuel, self.solid], d)
        if conserve:
            self._fuel_acc.zero_()
            _reduce(K.fuel_budget, self.fuel, [self.fuel, self.solid, self.u, self.v, self.w, adv.open_lo,
                                               adv.open_hi, g.cell_volume, g.dx * g.dx * dt, self._fuel_acc], d)

        # 2. advection with the velocity at the start of the step
        sch = self._schemes
        adv.cells(self.u, self.v, self.w, dtdx, (self.temperature, self.fuel, self.density, self.flame),
                  (self._t_adv, self._f_adv, self._d_adv, self._l_adv),
                  (sch["temperature"], sch["fuel"], sch["density"], sch["flame"]),
                  self.solid, (self.ambient_temperature, 0.0, 0.0, 0.0))
        if conserve:
            _reduce(K.fuel_sum, self._f_adv, [self._f_adv, self.solid, g.cell_volume, self._fuel_acc, 2], d)
        adv.velocity(self.u, self.v, self.w, (self._u_adv, self._v_adv, self._w_adv), dtdx, sch["velocity"])

        # 3. combustion, cooling, dissipation -> canonical scalar fields and the source S
        if timer:
            timer("combustion_forces")
        rho_cp = p.air_density * p.specific_heat
        _launch(K.react_and_cool, self.temperature,
                [self._t_adv, self._f_adv, self._d_adv, self._l_adv,
                 self.temperature, self.fuel, self.density, self.flame, self.source, self.solid,
                 self._fuel_acc, conserve, dt, self.ambient_temperature, p.ignition_temperature,
                 p.adiabatic_flame_temperature, p.burn_rate, p.heat_of_combustion / rho_cp, p.smoke_yield,
                 1.0 / p.flame_reference_rate, p.expansion, p.smoke_dissipation, p.flame_dissipation,
                 p.cooling_rate, 4.0 * p.radiative_absorption * K.STEFAN_BOLTZMANN / rho_cp], d)

        # 4. forces: buoyancy, smoke weight, vorticity confinement -> canonical velocity
        if self._confine:
            _launch(K.vorticity, self._omega, [self._u_adv, self._v_adv, self._w_adv, self._omega, 1.0 / g.dx], d)
        _launch(K.cell_force, self.temperature,
                [self.temperature, self.density, self._omega, self.solid, *self._force, wp.vec3(*self.gravity),
                 self.ambient_temperature, p.buoyancy_thermal, p.buoyancy_smoke / p.air_density,
                 p.vorticity_confinement * g.dx, int(self._confine)], d)
        damping = float(np.exp(-p.velocity_dissipation * dt))
        proj = self._projector
        for c, (fin, fout) in enumerate(((self._u_adv, self.u), (self._v_adv, self.v), (self._w_adv, self.w))):
            _launch(K.apply_face_force, fin, [fin, fout, self._force[c], c, damping, dt, self.solid,
                                              self.solid_velocity, proj.walls_lo[c], proj.walls_hi[c]], d)

        # 5. projection: div u = S
        if timer:
            timer("projection")
        proj.project((self.u, self.v, self.w), self.source, self.solid, self.solid_velocity, self.pressure, dt,
                     p.air_density, enforced=True)

        # 6. gas temperature extended into the solid cells beside the gas
        if timer:
            timer("ffd_exchange")
        _launch(K.extrapolate_into_solid, self.temperature, [self.temperature, self.solid], d)

    # -- sources ----------------------------------------------------------------------------------
    def apply_hot_region(self, lo, hi, temperature: float) -> None:
        """Raise the gas temperature to at least ``temperature`` [K] in the world box [lo, hi] [m]
        (cells whose centre lies inside, or the cell holding the box centre). No host reads."""
        g = self.grid
        lo_i = (np.asarray(lo, dtype=float) - g.lower) / g.dx
        hi_i = (np.asarray(hi, dtype=float) - g.lower) / g.dx
        _launch(K.hot_region, self.temperature,
                [self.temperature, wp.vec3(*lo_i), wp.vec3(*hi_i), float(temperature)], self.device)

    # -- once per frame ---------------------------------------------------------------------------
    def max_speed(self) -> float:
        """Largest gas speed [m/s] (host read; once per frame for the CFL substep count)."""
        self._stat_max.zero_()
        nx, ny, nz = self.grid.shape
        launch_reduce(K.max_cell_speed, nx * ny * nz, [self.u, self.v, self.w, ny, nz, self._stat_max], self.device)
        return float(self._stat_max.numpy()[0])

    def stats(self) -> dict:
        """Frame statistics (host reads): ``max_temperature`` [K] over gas cells,
        ``max_divergence`` [1/s] = max |D - S| over gas cells after the last projection,
        ``pressure_iterations``, ``pressure_residual``, ``fuel_total`` [kg], ``smoke_total`` [kg]."""
        self._stat_max.zero_()
        self._stat_sum.zero_()
        _reduce(K.field_stats, self.fuel, [self.temperature, self.fuel, self.density, self.solid,
                                           self.grid.cell_volume, self._stat_max, self._stat_sum], self.device)
        mx = self._stat_max.numpy()
        sums = self._stat_sum.numpy()
        ps = self.pressure_solver.stats()
        return {"max_temperature": float(mx[0]),
                "max_divergence": float(self._projector.max_div.numpy()[0]),
                "pressure_iterations": int(ps["iterations"]),
                "pressure_residual": float(ps["residual"]),
                "fuel_total": float(sums[0]),
                "smoke_total": float(sums[1])}

    def divergence_error(self) -> wp.array:
        """D - S on the gas cells after the last projection [1/s], shape (nx, ny, nz)."""
        return self._projector.div_error


# ------------------------------------------------------------------------------------------------
# pure-function operators (for tests and tools; each call allocates its buffers)

def _zeros_like_grid(grid, device, dtype=float):
    return wp.zeros(grid.shape, dtype=dtype, device=device)


def advect_scalar(field, u, v, w, dt: float, grid: FluidGrid, scheme: str = "semi_lagrangian",
                  solid=None, ambient: float = 0.0):
    """Return the cell-centred ``field`` carried by the MAC velocity (u, v, w) [m/s] over ``dt`` [s].

    ``ambient`` is the value flowing in through open domain faces; ``solid`` (optional occupancy)
    cells keep their value and are never sampled.
    """
    _check_scheme(scheme)
    device = field.device
    solid = _zeros_like_grid(grid, device) if solid is None else solid
    adv = _Advector(grid, device, scheme == "maccormack", False)
    outs = [_zeros_like_grid(grid, device) for _ in range(4)]
    adv.cells(u, v, w, float(dt) / grid.dx, (field, field, field, field), outs, (scheme,) * 4, solid, (ambient,) * 4)
    return outs[0]


def advect_velocity(u, v, w, dt: float, grid: FluidGrid, scheme: str = "semi_lagrangian"):
    """Return the MAC velocity (u, v, w) [m/s] advected by itself over ``dt`` [s]."""
    _check_scheme(scheme)
    device = u.device
    adv = _Advector(grid, device, False, scheme == "maccormack")
    outs = tuple(wp.zeros(s, dtype=float, device=device) for s in _face_shapes(grid.shape))
    adv.velocity(u, v, w, outs, float(dt) / grid.dx, scheme)
    return outs


def divergence(u, v, w, grid: FluidGrid, source=None, solid=None):
    """Return D - S per cell [1/s] (D the face-flux divergence; 0 in solid cells)."""
    device = u.device
    solid = _zeros_like_grid(grid, device) if solid is None else solid
    source = _zeros_like_grid(grid, device) if source is None else source
    out = _zeros_like_grid(grid, device)
    acc = wp.zeros(2, dtype=wp.float64, device=device)
    mx = wp.zeros(1, dtype=float, device=device)
    _reduce(K.divergence_error, out, [u, v, w, source, solid, out, 1.0 / grid.dx, 0.0, 0, acc, mx], device)
    return out


def project(u, v, w, dt: float, grid: FluidGrid, air_density: float = 1.2, solid=None, solid_velocity=None,
            source=None, pressure=None, tolerance: float = 1e-5, max_iterations: int = 200):
    """Return (u, v, w, pressure, info): copies of the MAC velocity made to satisfy div u = S.

    Walls and solid cells are Neumann (faces take the solid's velocity or 0); open faces have
    p = 0 outside. ``info`` holds ``max_divergence`` [1/s] (max |D - S| over fluid cells, after a
    closed domain's compatibility shift), ``iterations`` and ``residual`` (host reads).
    """
    device = u.device
    solid = _zeros_like_grid(grid, device) if solid is None else solid
    solid_velocity = _zeros_like_grid(grid, device, wp.vec3) if solid_velocity is None else solid_velocity
    source = _zeros_like_grid(grid, device) if source is None else source
    pressure = _zeros_like_grid(grid, device) if pressure is None else wp.clone(pressure)
    vel = (wp.clone(u), wp.clone(v), wp.clone(w))
    proj = _Projector(grid, device, tolerance, max_iterations)
    proj.project(vel, source, solid, solid_velocity, pressure, float(dt), float(air_density))
    st = proj.solver.stats()
    info = {"max_divergence": float(proj.max_div.numpy()[0]), "iterations": int(st["iterations"]),
            "residual": float(st["residual"]), "divergence_error": proj.div_error}
    return vel[0], vel[1], vel[2], pressure, info
