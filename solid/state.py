"""The state of a burning solid, apart from its set-up: ``SolidState`` (what defines a run and a
checkpoint saves) and ``SolidScratch`` (work arrays that every step rewrites before it reads them).

Every array lives on the body's device and has the shape (nx, ny, nz) of the body's local grid
unless its field says otherwise; cell (i, j, k) has its centre at
``origin + (i + 0.5, j + 0.5, k + 0.5) * dx`` in the local frame. Units SI.

``STATE_FIELDS`` and ``SCRATCH_FIELDS`` name the fields of each, so that code (and a test) can tell
the two apart; ``SolidBody.DERIVED_ARRAYS`` names the arrays a body derives from its parameters.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import warp as wp


@dataclass(eq=False)
class SolidState:
    """The arrays and host numbers that define a solid's run: restoring all of them (and the body's
    parameters) continues the run bit for bit."""

    phi: wp.array
    """Signed distance to the surface [m], negative inside; float32 (nx, ny, nz)."""
    temperature: wp.array
    """Solid temperature [K]; float32 (nx, ny, nz) (meaningful where material is)."""
    mass: wp.array
    """Remaining mass of each cell [kg]; float64 (nx, ny, nz)."""
    mass_initial: wp.array
    """Initial mass of each cell [kg]; float64 (nx, ny, nz)."""
    mass_lost: wp.array
    """Mass each cell lost in the last ``SolidBody.step`` [kg]; float32 (nx, ny, nz)."""
    fuel_released: wp.array
    """Fuel gas each cell released in the last ``SolidBody.step`` [kg] (``fuel_yield`` of the
    burnable mass it pyrolysed; the coupling injects it); float32 (nx, ny, nz)."""
    mass_lost_cell_total: wp.array
    """Mass each cell lost since the start [kg]; float64 (nx, ny, nz)."""
    fuel_released_cell_total: wp.array
    """Fuel gas each cell released since the start [kg]; float64 (nx, ny, nz)."""
    pyrolysis_rate: wp.array
    """Mass flux leaving each surface cell in the last regression substep [kg/(m^2 s)]; float32
    (nx, ny, nz), zero off the surface."""
    surface_area: wp.array
    """Exposed surface area of each surface cell [m^2]; float32 (nx, ny, nz), zero elsewhere."""
    gas_temperature: wp.array
    """Coupling input: the gas temperature next to each surface cell [K]; float32 (nx, ny, nz)."""
    exposure: wp.array
    """Coupling/scene input: the fraction of each surface cell's area exposed to the gas [0..1];
    float32 (nx, ny, nz)."""
    material_id: wp.array
    """Material of each cell: 0 the body's, 1 the match head's; int32 (nx, ny, nz)."""
    char: wp.array
    """How far each cell has charred [0..1]: the fraction of its burnable mass (all but
    ``char_fraction`` of its initial mass) already pyrolysed; 0 virgin material, 1 char. A charred cell
    stays solid (char conductivity and heat capacity) until char oxidation removes it; float32
    (nx, ny, nz)."""
    gas_flame: wp.array
    """Coupling input: the gas's flame intensity [0..1] next to each near-surface cell (the fluid's
    ``flame`` field, read where ``gas_temperature`` is); float32 (nx, ny, nz)."""
    gas_velocity: wp.array
    """Coupling input: the gas velocity [m/s] next to each near-surface cell, in the solid's local
    frame (the rigid pose's rotation undone; the FFD's is not); vec3 (nx, ny, nz)."""
    surface_up: wp.array = None
    """Coupling input: the cosine [-1..1] between each near-surface cell's outward normal in the world
    (carried through the FFD and the pose) and up (against gravity); 0 where the coupling sets none
    (no gravity, or an uncoupled body); float32 (nx, ny, nz)."""
    gas_up: wp.array = None
    """Coupling input: the unit vector against gravity in the solid's local frame at each near-surface
    cell (the rigid pose's rotation undone, as for ``gas_velocity``; the FFD's is not); zero where the
    coupling sets none (no gravity, or an uncoupled body); vec3 (nx, ny, nz)."""
    regressed_since_reinit: float = 0.0
    """Host-side bound of the surface's motion since the last reinitialisation [m] (the fastest
    possible regression times the time stepped); a reinitialisation is due when it reaches dx."""

    @classmethod
    def allocate(cls, shape, ambient_temperature: float, device) -> "SolidState":
        """Arrays of ``shape`` on ``device``: temperatures at ``ambient_temperature`` [K], exposure 1,
        everything else 0 (the body then builds phi, material_id and the masses)."""
        f32 = dict(dtype=float, device=device)
        f64 = dict(dtype=wp.float64, device=device)
        return cls(phi=wp.zeros(shape, **f32), temperature=wp.full(shape, ambient_temperature, **f32),
                   mass=wp.zeros(shape, **f64), mass_initial=wp.zeros(shape, **f64),
                   mass_lost=wp.zeros(shape, **f32), fuel_released=wp.zeros(shape, **f32),
                   mass_lost_cell_total=wp.zeros(shape, **f64),
                   fuel_released_cell_total=wp.zeros(shape, **f64), pyrolysis_rate=wp.zeros(shape, **f32),
                   surface_area=wp.zeros(shape, **f32), gas_temperature=wp.full(shape, ambient_temperature, **f32),
                   exposure=wp.ones(shape, **f32), material_id=wp.zeros(shape, dtype=wp.int32, device=device),
                   char=wp.zeros(shape, **f32), gas_flame=wp.zeros(shape, **f32),
                   gas_velocity=wp.zeros(shape, dtype=wp.vec3, device=device),
                   surface_up=wp.zeros(shape, **f32), gas_up=wp.zeros(shape, dtype=wp.vec3, device=device))


@dataclass(eq=False)
class SolidScratch:
    """Work arrays of the step and the reinitialisation: each is written before it is read within the
    launches that use it, so none carries information from one step to the next (the gates are set
    by ``SolidBody.plan_reinitialize`` before each step that reads them)."""

    speed: wp.array
    """Regression speed of the surface cells in the current substep [m/s]; float32 (nx, ny, nz)."""
    speed_ext: wp.array
    """The regression speed extended to the band around the surface [m/s]; float32 (nx, ny, nz)."""
    front_area: wp.array
    """Pyrolysis front area of each cell in the current substep [m^2]; float32 (nx, ny, nz)."""
    flame_cover: wp.array
    """The sub-grid flame's cover of each surface cell in the current substep [0..1]; float32
    (nx, ny, nz)."""
    seed_a: wp.array
    """Jump flooding ping-pong: the nearest flame anchor's position [m]; vec3 (nx, ny, nz)."""
    seed_b: wp.array
    """Jump flooding ping-pong partner of ``seed_a``; vec3 (nx, ny, nz)."""
    t_tmp: wp.array
    """Ping-pong partner of the temperature in the conduction substeps [K]; float32 (nx, ny, nz)."""
    phi_a: wp.array
    """Reinitialisation ping-pong distance [m]; float32 (nx, ny, nz)."""
    phi_b: wp.array
    """Reinitialisation ping-pong distance [m]; float32 (nx, ny, nz)."""
    fixed: wp.array
    """Reinitialisation: 1 where a cell's distance is fixed by the interface; int32 (nx, ny, nz)."""
    any_burning: wp.array
    """1 where some surface cell pyrolyses in the current substep; int32 (1,)."""
    reinit_gates: list = field(default_factory=list)
    """Graph mode (``auto_reinitialize`` off, gates made by ``plan_reinitialize``): one (1,) int32
    device flag per regression substep of ``step``; a non-zero flag k makes the step reinitialise
    after its regression substep k, decided on the device (``wp.capture_if``). Empty: a step with
    ``auto_reinitialize`` off never reinitialises (the caller does). It only ever grows: captured
    graphs hold these arrays."""

    @classmethod
    def allocate(cls, shape, device) -> "SolidScratch":
        """Zeroed work arrays of ``shape`` on ``device`` and no gates."""
        f32 = dict(dtype=float, device=device)
        v3 = dict(dtype=wp.vec3, device=device)
        return cls(speed=wp.zeros(shape, **f32), speed_ext=wp.zeros(shape, **f32), front_area=wp.zeros(shape, **f32),
                   flame_cover=wp.zeros(shape, **f32), seed_a=wp.zeros(shape, **v3), seed_b=wp.zeros(shape, **v3),
                   t_tmp=wp.zeros(shape, **f32),
                   phi_a=wp.zeros(shape, **f32), phi_b=wp.zeros(shape, **f32),
                   fixed=wp.zeros(shape, dtype=wp.int32, device=device),
                   any_burning=wp.zeros(1, dtype=wp.int32, device=device))


STATE_FIELDS = tuple(f.name for f in dataclasses.fields(SolidState))
"""Names of the ``SolidState`` fields."""
SCRATCH_FIELDS = tuple(f.name for f in dataclasses.fields(SolidScratch))
"""Names of the ``SolidScratch`` fields."""
