"""The fluid's typed state, its scratch, and the contract with the coupling layer.

``FluidState`` holds exactly the arrays that carry a run from one substep to the next: what a
checkpoint saves and restores. ``FluidScratch`` holds the buffers a substep recomputes before it
reads them (advected copies, forces, reduction accumulators); a checkpoint leaves them out. Every
Warp array a ``FluidSolver`` owns is in one of the two (or in a stage object's own scratch: the
advection's, the projection's and the pressure solver's buffers), which a test checks, so an
array added to the solver must be classified.

``FluidPort`` is the written contract between coupling and fluid: the only arrays and facts of the
fluid that coupling reads or writes, so that another grid (a sparse or narrow-band one) can stand
behind the same port.
"""
from __future__ import annotations

from dataclasses import dataclass

import warp as wp

from fluid.grid import FluidGrid, face_shapes


@dataclass(eq=False)
class FluidState:
    """The arrays that define a fluid run between substeps (all ``wp.array3d[float]`` on the
    solver's device; cell-centred arrays have the grid's shape (nx, ny, nz))."""

    u: wp.array
    """x velocity on the x faces [m/s], shape (nx+1, ny, nz)."""
    v: wp.array
    """y velocity on the y faces [m/s], shape (nx, ny+1, nz)."""
    w: wp.array
    """z velocity on the z faces [m/s], shape (nx, ny, nz+1)."""
    temperature: wp.array
    """Gas temperature [K]."""
    fuel: wp.array
    """Fuel gas density [kg/m^3]; coupling adds pyrolysis fuel here."""
    density: wp.array
    """Smoke density [kg/m^3]."""
    flame: wp.array
    """Flame (reaction intensity) [0..1]."""
    pressure: wp.array
    """Pressure (deviation from ambient) [Pa]: the warm start of the next solve."""

    @classmethod
    def allocate(cls, grid: FluidGrid, ambient_temperature: float, device) -> "FluidState":
        """Still air at ``ambient_temperature`` [K], no fuel, smoke or flame, zero pressure."""
        fs = face_shapes(grid.shape)
        z = lambda s: wp.zeros(s, dtype=float, device=device)  # noqa: E731
        return cls(u=z(fs[0]), v=z(fs[1]), w=z(fs[2]),
                   temperature=wp.full(grid.shape, float(ambient_temperature), dtype=float, device=device),
                   fuel=z(grid.shape), density=z(grid.shape), flame=z(grid.shape), pressure=z(grid.shape))


@dataclass(eq=False)
class FluidScratch:
    """Buffers a substep rewrites before it reads them; not checkpointed."""

    u_adv: wp.array
    """Advected x velocity [m/s] (before forces and projection), shape (nx+1, ny, nz)."""
    v_adv: wp.array
    """Advected y velocity [m/s], shape (nx, ny+1, nz)."""
    w_adv: wp.array
    """Advected z velocity [m/s], shape (nx, ny, nz+1)."""
    t_adv: wp.array
    """Advected temperature [K] (before combustion)."""
    f_adv: wp.array
    """Advected fuel [kg/m^3]."""
    d_adv: wp.array
    """Advected smoke [kg/m^3]."""
    l_adv: wp.array
    """Advected flame [1]."""
    force: list
    """Cell-centred acceleration per component [m/s^2], three arrays (nx, ny, nz)."""
    omega: wp.array
    """Vorticity [1/s], vec3 (nx, ny, nz) (only with vorticity confinement on)."""
    source: wp.array
    """Divergence source S of the combustion expansion [1/s], written by the combustion stage."""
    solid: wp.array
    """Solid occupancy [1 inside a solid, 0 in gas], written by coupling at the start of every
    substep (``FluidPort``)."""
    solid_velocity: wp.array
    """Velocity of the solid in each cell [m/s], vec3, written by coupling with ``solid``."""
    fuel_acc: wp.array
    """float64 (3,): fuel mass before and after advection, outflow [kg] (conservative correction)."""
    stat_max: wp.array
    """float (2,): maxima of the frame statistics."""
    stat_sum: wp.array
    """float64 (2,): sums of the frame statistics."""

    @classmethod
    def allocate(cls, grid: FluidGrid, device) -> "FluidScratch":
        fs = face_shapes(grid.shape)
        shape = grid.shape
        z = lambda s: wp.zeros(s, dtype=float, device=device)  # noqa: E731
        return cls(u_adv=z(fs[0]), v_adv=z(fs[1]), w_adv=z(fs[2]),
                   t_adv=z(shape), f_adv=z(shape), d_adv=z(shape), l_adv=z(shape),
                   force=[z(shape) for _ in range(3)], omega=wp.zeros(shape, dtype=wp.vec3, device=device),
                   source=z(shape), solid=z(shape), solid_velocity=wp.zeros(shape, dtype=wp.vec3, device=device),
                   fuel_acc=wp.zeros(3, dtype=wp.float64, device=device),
                   stat_max=wp.zeros(2, dtype=float, device=device),
                   stat_sum=wp.zeros(2, dtype=wp.float64, device=device))


@dataclass(eq=False, frozen=True)
class FluidPort:
    """What the coupling layer may see of the fluid, and how it may touch it (each substep).

    Coupling writes ``solid`` and ``solid_velocity`` whole before the fluid step (the deformed
    solids' occupancy and boundary velocity), reads ``temperature``, ``flame`` and the velocity after it (the gas heating the
    solids), and after the solid step adds pyrolysis fuel into ``fuel`` (atomic adds, mass exact)
    and raises ``temperature`` where the volatiles enter already burning. Nothing else of the
    fluid is coupling's to read or write.
    """

    grid: FluidGrid
    """The grid: ``origin`` [m], ``dx`` [m], ``shape`` (nx, ny, nz)."""
    gravity: tuple
    """Gravitational acceleration [m/s^2] ("up" is -gravity)."""
    temperature: wp.array
    """Gas temperature [K], (nx, ny, nz): read; raised (never lowered) by fuel injection."""
    fuel: wp.array
    """Fuel gas density [kg/m^3], (nx, ny, nz): pyrolysis fuel is added."""
    flame: wp.array
    """Flame (reaction intensity) [0..1], (nx, ny, nz): read (the solids' sub-grid flame)."""
    u: wp.array
    """x velocity on the x faces [m/s], (nx+1, ny, nz): read (the flow along the solids' surfaces)."""
    v: wp.array
    """y velocity on the y faces [m/s], (nx, ny+1, nz): read."""
    w: wp.array
    """z velocity on the z faces [m/s], (nx, ny, nz+1): read."""
    solid: wp.array
    """Solid occupancy [0..1], (nx, ny, nz): written."""
    solid_velocity: wp.array
    """Solid velocity [m/s], vec3 (nx, ny, nz): written."""
    pressure: wp.array = None
    """Pressure of the last projection [Pa], (nx, ny, nz): read (the gas's force on free solids)."""
    smoke: wp.array = None
    """Smoke density [kg/m^3], (nx, ny, nz): the residue of solid parts released to the gas is added."""
    air_density: float = 1.2
    """Density of the ambient air [kg/m^3] (the free solids' drag)."""
