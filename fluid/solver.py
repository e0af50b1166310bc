"""The world-space fire solver (``FluidSolver``) and pure-function operators on its grid.

A fractional-step smoke/fire solver on a MAC grid (Fedkiw, Stam & Jensen 2001; Nguyen, Fedkiw &
Jensen 2002), one ``step(dt)`` per substep:

1. fuel found inside solid cells (pyrolysis splats) moves to the neighbouring gas cells;
2. advection of velocity, temperature, fuel, smoke and flame with the velocity at the start of
   the step: semi-Lagrangian with an RK2 backtrace, or MacCormack with the clamping limiter
   (Selle et al. 2008), per field, its correction made only where both traces stay inside the
   domain; fuel and smoke, densities, in conservative form (diluted locally by the expansion,
   exp(-div u dt)); the fuel optionally gets a global conservative correction of what the
   interpolation loses or gains; the far field beyond open faces is ambient air at rest;
3. molecular diffusion of heat, fuel and smoke (``fluid.diffusion``; the laminar flame's mixing);
   combustion (heat release, smoke, flame, expansion source S) and cooling/dissipation;
4. forces: ideal-gas buoyancy and smoke weight against the gravity vector, vorticity confinement,
   applied on the faces in the same pass that imposes the face boundary conditions (0 on walls,
   the solid's velocity on faces touching a solid);
5. projection: div u = S with solids and walls Neumann (their faces keep the values of step 4)
   and open domain faces Dirichlet (p = 0 outside), solved by ``fluid.pressure.PressureSolver``;
6. the temperature is extended one cell into solids (for coupling's surface sampling).

The step holds no host reads and keeps every array's identity (``coupling`` holds references to
``fuel``, ``solid``...): intermediate results live in scratch buffers and each stage writes back
into the canonical arrays, so the step can be captured as a graph and replayed.

The stages live beside their kernels: ``fluid.advection`` (``Advector``), ``fluid.combustion``,
``fluid.forces``, ``fluid.diffusion``, ``fluid.boundary``, ``fluid.projection`` (``Projector``, around
``fluid.pressure.PressureSolver``), ``fluid.diagnostics``; this module orchestrates them. The
arrays that define a run are ``FluidSolver.state`` (``fluid.state.FluidState``), the buffers a
substep recomputes ``FluidSolver.scratch``, and coupling sees only ``FluidSolver.port``.

The functions ``advect_scalar``, ``advect_velocity`` (``fluid.advection``), ``divergence`` and
``project`` (``fluid.projection``) run the same kernels on arrays a test hands in (PhiFlow style);
they are importable from here too.
"""
from __future__ import annotations

import numpy as np
import warp as wp
from scipy.constants import sigma as STEFAN_BOLTZMANN

from . import boundary as B
from . import combustion as C
from . import diagnostics as D
from . import diffusion as Dif
from . import forces as F
from .advection import Advector, advect_scalar, advect_velocity
from .grid import FluidGrid
from .params import DEFAULT_AMBIENT_TEMPERATURE, DEFAULT_GRAVITY, FluidParams
from .projection import Projector, divergence, project
from .reduce import launch, launch_reduce, launch_reduce_over
from .state import FluidPort, FluidScratch, FluidState

__all__ = ["FluidSolver", "advect_scalar", "advect_velocity", "divergence", "project"]

#: Which of the advected (temperature, fuel, smoke, flame) are densities [kg/m^3] that the gas's
#: expansion dilutes (``fluid.advection.pack4``): fuel and smoke.
DENSITY_FIELDS = (0.0, 1.0, 1.0, 0.0)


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

    def __init__(self, grid: FluidGrid, params: FluidParams | None = None, gravity=DEFAULT_GRAVITY,
                 ambient_temperature: float = DEFAULT_AMBIENT_TEMPERATURE, device="cpu"):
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
        self.state = FluidState.allocate(grid, self.ambient_temperature, d)
        """The arrays that define the run (``fluid.state.FluidState``): what a checkpoint saves."""
        self.scratch = FluidScratch.allocate(grid, d)
        """Buffers each substep rewrites before reading (``fluid.state.FluidScratch``)."""
        self.port = FluidPort(grid=grid, gravity=gravity, temperature=self.state.temperature, fuel=self.state.fuel,
                              flame=self.state.flame, u=self.state.u, v=self.state.v, w=self.state.w, solid=self.scratch.solid, solid_velocity=self.scratch.solid_velocity,
                              pressure=self.state.pressure, smoke=self.state.density, air_density=float(params.air_density))
        """What coupling reads and writes (``fluid.state.FluidPort``)."""
        self.confine = params.vorticity_confinement > 0.0
        """Whether the vorticity confinement force is on."""
        self.schemes = params.schemes()
        """Advection scheme per field ("velocity", "temperature", "fuel", "density", "flame")."""
        sch = self.schemes
        cell_mc = any(sch[f] == "maccormack" for f in ("temperature", "fuel", "density", "flame"))
        self.advector = Advector(grid, d, cell_mc, sch["velocity"] == "maccormack")
        """The advection stage (``fluid.advection.Advector``) and its buffers."""
        self.projector = Projector(grid, d, params.pressure_tolerance, params.pressure_max_iterations)
        """The projection stage (``fluid.projection.Projector``) and its buffers."""
        self.pressure_solver = self.projector.solver
        """The ``fluid.pressure.PressureSolver`` of the projection."""

    # -- the state's arrays by name (read-only views of ``state`` and the coupling inputs) -----------
    u = property(lambda self: self.state.u, doc="x velocity on the x faces [m/s], (nx+1, ny, nz).")
    v = property(lambda self: self.state.v, doc="y velocity on the y faces [m/s], (nx, ny+1, nz).")
    w = property(lambda self: self.state.w, doc="z velocity on the z faces [m/s], (nx, ny, nz+1).")
    temperature = property(lambda self: self.state.temperature, doc="Gas temperature [K], (nx, ny, nz).")
    fuel = property(lambda self: self.state.fuel, doc="Fuel gas density [kg/m^3], (nx, ny, nz).")
    density = property(lambda self: self.state.density, doc="Smoke density [kg/m^3], (nx, ny, nz).")
    flame = property(lambda self: self.state.flame, doc="Flame (reaction intensity) [0..1], (nx, ny, nz).")
    pressure = property(lambda self: self.state.pressure, doc="Pressure (deviation from ambient) [Pa], (nx, ny, nz).")
    solid = property(lambda self: self.scratch.solid, doc="Solid occupancy [0..1], (nx, ny, nz); written by coupling.")
    solid_velocity = property(lambda self: self.scratch.solid_velocity,
                              doc="Solid velocity [m/s], vec3 (nx, ny, nz); written by coupling.")
    source = property(lambda self: self.scratch.source, doc="Expansion source S [1/s] of the last substep, (nx, ny, nz).")

    # -- the substep ------------------------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advance one substep of ``dt`` [s]; launches only (no host reads, graph-capturable)."""
        for _, run in self.stages(dt):
            run()

    def stages(self, dt: float) -> list:
        """The substep of ``dt`` [s] as named stages in order, [(name, run)], so that a tool can
        time them one by one (``step`` runs them): "advection" (fuel out of solids, advection),
        "combustion_forces" (combustion, cooling, forces), "projection", "solid_boundary" (the gas
        temperature extended into the solid cells)."""
        dt = float(dt)
        if not dt > 0.0:
            raise ValueError(f"FluidSolver.step: dt = {dt!r} [s] must be > 0")
        return [("advection", lambda: self._advect(dt)), ("combustion_forces", lambda: self._react_and_force(dt)),
                ("projection", lambda: self._project(dt)), ("solid_boundary", self._solid_boundary)]

    def _advect(self, dt: float) -> None:
        p, g, d = self.params, self.grid, self.device
        s, x = self.state, self.scratch
        dtdx = dt / g.dx
        adv = self.advector
        conserve = 1 if p.conserve_fuel else 0
        # 1. fuel inside solid cells moves out to the gas
        launch(C.release_solid_fuel, s.fuel, [s.fuel, x.solid], d)
        if conserve:
            x.fuel_acc.zero_()
            launch_reduce_over(C.fuel_budget, s.fuel, [s.fuel, x.solid, s.u, s.v, s.w, adv.open_lo, adv.open_hi,
                                                       g.cell_volume, g.dx * g.dx * dt, x.fuel_acc], d)

        # 2. advection with the velocity at the start of the step
        sch = self.schemes
        adv.cells(s.u, s.v, s.w, dtdx, (s.temperature, s.fuel, s.density, s.flame),
                  (x.t_adv, x.f_adv, x.d_adv, x.l_adv),
                  (sch["temperature"], sch["fuel"], sch["density"], sch["flame"]),
                  x.solid, (self.ambient_temperature, 0.0, 0.0, 0.0), DENSITY_FIELDS)
        if conserve:
            launch_reduce_over(C.fuel_sum, x.f_adv, [x.f_adv, x.solid, g.cell_volume, x.fuel_acc, 2], d)
        adv.velocity(s.u, s.v, s.w, (x.u_adv, x.v_adv, x.w_adv), dtdx, sch["velocity"])

    def _react_and_force(self, dt: float) -> None:
        p, g, d = self.params, self.grid, self.device
        s, x = self.state, self.scratch
        conserve = 1 if p.conserve_fuel else 0

        # 3. molecular diffusion of heat, fuel and smoke, and the viscous term: an even count of sweeps
        # (each within the explicit bound for the larger of D and nu) through the state's buffers,
        # which steps 4 and 5 rewrite anyway, so the results end in the advected buffers
        n = Dif.sweeps(p.gas_diffusivity * max(1.0, p.gas_prandtl_number), p.gas_diffusivity_exponent,
                       self.ambient_temperature, p.adiabatic_flame_temperature, dt, g.dx)
        if n:
            lam = p.gas_diffusivity * (dt / n) / (g.dx * g.dx)
            t_amb, t_cap, expo = self.ambient_temperature, p.adiabatic_flame_temperature, p.gas_diffusivity_exponent
            bufs = ((x.t_adv, x.f_adv, x.d_adv), (s.temperature, s.fuel, s.density))
            for i in range(n):
                launch(Dif.diffuse, s.temperature, [*bufs[i % 2], *bufs[(i + 1) % 2], x.solid, lam, expo, t_amb, t_cap], d)
            if p.gas_prandtl_number > 0.0:
                proj = self.projector
                for c, faces in enumerate(((x.u_adv, s.u), (x.v_adv, s.v), (x.w_adv, s.w))):
                    for i in range(n):
                        launch(Dif.diffuse_face, faces[0],
                               [faces[i % 2], faces[(i + 1) % 2], x.t_adv, x.solid, x.solid_velocity,
                                proj.walls_lo[c], proj.walls_hi[c], c, p.gas_prandtl_number * lam, expo, t_amb,
                                t_cap], d)

        # 4. combustion, cooling, dissipation -> canonical scalar fields and the source S
        rho_cp = p.air_density * p.specific_heat
        launch(C.react_and_cool, s.temperature,
               [x.t_adv, x.f_adv, x.d_adv, x.l_adv,
                s.temperature, s.fuel, s.density, s.flame, x.source, x.solid,
                x.fuel_acc, conserve, dt, self.ambient_temperature, p.ignition_temperature,
                p.adiabatic_flame_temperature, p.burn_rate, p.heat_of_combustion / rho_cp, p.smoke_yield,
                1.0 / p.flame_reference_rate, p.expansion, p.smoke_dissipation, p.flame_dissipation,
                p.cooling_rate, 4.0 * p.radiative_absorption * STEFAN_BOLTZMANN / rho_cp], d)

        # 5. forces: buoyancy, smoke weight, vorticity confinement -> canonical velocity
        if self.confine:
            launch(F.vorticity, x.omega, [x.u_adv, x.v_adv, x.w_adv, x.omega, 1.0 / g.dx], d)
        launch(F.cell_force, s.temperature,
               [s.temperature, s.density, x.omega, x.solid, *x.force, wp.vec3(*self.gravity),
                self.ambient_temperature, p.buoyancy_thermal, p.buoyancy_smoke / p.air_density,
                p.vorticity_confinement * g.dx, int(self.confine)], d)
        damping = float(np.exp(-p.velocity_dissipation * dt))
        proj = self.projector
        for c, (fin, fout) in enumerate(((x.u_adv, s.u), (x.v_adv, s.v), (x.w_adv, s.w))):
            launch(F.apply_face_force, fin, [fin, fout, x.force[c], c, damping, dt, x.solid,
                                             x.solid_velocity, proj.walls_lo[c], proj.walls_hi[c]], d)

    def _project(self, dt: float) -> None:
        p, s, x = self.params, self.state, self.scratch
        proj = self.projector
        # 6. projection: div u = S
        proj.project((s.u, s.v, s.w), x.source, x.solid, x.solid_velocity, s.pressure, dt,
                     p.air_density, enforced=True)

    def _solid_boundary(self) -> None:
        s, x = self.state, self.scratch
        # 6. gas temperature extended into the solid cells beside the gas
        launch(B.extrapolate_into_solid, s.temperature, [s.temperature, x.solid], self.device)

    # -- sources ----------------------------------------------------------------------------------
    def apply_hot_region(self, lo, hi, temperature: float) -> None:
        """Raise the gas temperature to at least ``temperature`` [K] in the world box [lo, hi] [m]
        (cells whose centre lies inside, or the cell holding the box centre). No host reads."""
        g = self.grid
        lo_i = (np.asarray(lo, dtype=float) - g.lower) / g.dx
        hi_i = (np.asarray(hi, dtype=float) - g.lower) / g.dx
        launch(C.hot_region, self.temperature,
                [self.temperature, wp.vec3(*lo_i), wp.vec3(*hi_i), float(temperature)], self.device)

    def burner(self, shape: str, center, extent, heat_release_rate: float, thickness: float | None = None,
               fuel_temperature: float | None = None, pilot_temperature: float | None = None):
        """A gas burner on this solver's grid (``fluid.sources.Burner``) that injects fuel at
        ``heat_release_rate / heat_of_combustion`` [kg/s] into this solver's ``fuel``. ``shape``:
        "disc" (perpendicular to ``gravity``, ``extent`` its diameter, the layer of ``thickness``
        above it; None: one cell) or "box" (``extent`` its edge lengths) [m]; ``fuel_temperature``
        [K] (None: ambient); ``pilot_temperature`` [K] (None: ``ignition_temperature`` + 100 K).
        The caller runs ``inject(dt)`` once per substep and sets its window with ``switch``."""
        from .sources import Burner, up_vector

        p = self.params
        if not float(heat_release_rate) >= 0.0:
            raise ValueError(f"burner heat_release_rate = {heat_release_rate!r} [W] must be >= 0")
        if not p.heat_of_combustion > 0.0:
            raise ValueError("a burner needs heat_of_combustion > 0 (its fuel rate is heat_release_rate / "
                             "heat_of_combustion)")
        up = up_vector(self.gravity) if shape == "disc" else None
        return Burner(self.grid, self.state.fuel, self.state.temperature, shape, center, extent, thickness, up,
                      float(heat_release_rate) / p.heat_of_combustion,
                      self.ambient_temperature if fuel_temperature is None else fuel_temperature,
                      p.ignition_temperature + 100.0 if pilot_temperature is None else pilot_temperature,
                      p.air_density, p.specific_heat, self.device)

    # -- once per frame ---------------------------------------------------------------------------
    def max_speed(self) -> float:
        """Largest gas speed [m/s] (host read; once per frame for the CFL substep count)."""
        x = self.scratch
        x.stat_max.zero_()
        nx, ny, nz = self.grid.shape
        launch_reduce(D.max_cell_speed, nx * ny * nz, [self.u, self.v, self.w, ny, nz, x.stat_max], self.device)
        return float(x.stat_max.numpy()[0])

    def stats(self) -> dict:
        """Frame statistics (host reads): ``max_temperature`` [K] over gas cells,
        ``max_divergence`` [1/s] = max |D - S| over gas cells after the last projection,
        ``pressure_iterations``, ``pressure_residual``, ``fuel_total`` [kg], ``smoke_total`` [kg],
        ``top_max_temperature`` [K]: the hottest gas in the layer of cells at the domain face most
        against gravity (None without gravity), which shows whether the flame reaches the top."""
        x = self.scratch
        x.stat_max.zero_()
        x.stat_sum.zero_()
        top_axis, top_index = self._top_layer()
        launch_reduce_over(D.field_stats, self.fuel, [self.temperature, self.fuel, self.density, self.solid,
                                                      self.grid.cell_volume, top_axis, top_index, x.stat_max,
                                                      x.stat_sum], self.device)
        mx = x.stat_max.numpy()
        sums = x.stat_sum.numpy()
        ps = self.pressure_solver.stats()
        return {"max_temperature": float(mx[0]),
                "max_divergence": float(self.projector.max_div.numpy()[0]),
                "pressure_iterations": int(ps["iterations"]),
                "pressure_residual": float(ps["residual"]),
                "fuel_total": float(sums[0]),
                "smoke_total": float(sums[1]),
                "top_max_temperature": float(mx[1]) if top_axis >= 0 else None}

    def _top_layer(self) -> tuple:
        """(axis, index) of the layer of cells at the domain face most against gravity, (-1, -1)
        without gravity."""
        g = np.asarray(self.gravity, dtype=float)
        if not np.any(g):
            return -1, -1
        axis = int(np.argmax(np.abs(g)))
        return axis, (self.grid.shape[axis] - 1 if g[axis] < 0.0 else 0)

    def divergence_error(self) -> wp.array:
        """D - S on the gas cells after the last projection [1/s], shape (nx, ny, nz)."""
        return self.projector.div_error
