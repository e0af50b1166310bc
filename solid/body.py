"""``SolidBody``: one burning solid on its own local grid (rest space; it never sees its deformation).

One ``step(dt)``, all on the device, no host reads (capturable as a CUDA graph), is
``substeps(dt)`` substeps (the fastest pyrolysis front, or the fastest outer surface, moves by at
most a cell in each) of:

1. surface geometry: exposed area of the surface cells from phi (``levelset.surface_geometry``);
2. pyrolysis: the front area of every cell not yet char (its exposed surface and its faces with
   charred neighbours) and the rate there from its temperature (``SolidMaterial``'s law), and the
   outer surface's regression speed where char oxidises (``thermal.pyrolysis``);
3. the sub-grid flame's cover of the surface cells, from the coupling input ``gas_flame`` and the
   burning cells (``flame.flame_cover``; only when a material has a flame heat transfer coefficient);
4. conduction with the boundary exchange ``h (T_gas - T) (+ eps sigma (T_gas^4 - T^4))
   + F h_f (T_f - T)`` from the coupling input ``gas_temperature``, char's conductivity and heat
   capacity where the wood has charred, and the heat of pyrolysis: ``conduction_substeps``
   explicit substeps, a count that depends only on dt and the materials, so the scheme obeys the
   maximum principle at any dt (``thermal.conduct``);
5. pyrolysis books: a front cell loses ``rate * front_area * dt`` of burnable mass and chars by
   that share (``regression.pyrolyse``);
6. regression of the outer surface where char oxidises: phi += speed dt, the speed extended along
   the normals to the band |phi| < 6 dx (``regression.extend_speed``), a cell losing the mass of the
   volume fraction it gave up (``regression.regress``); per-cell float64 accumulators keep
   ``mass + mass_lost_total == mass_initial`` and ``fuel_released_total == sum(yield * burnable
   lost)`` to round-off.

``reinitialize()`` restores phi to a signed distance (narrow band, Jacobi eikonal iterations from
the grid-line zero crossings, which it keeps in place; ``levelset.reinitialize``). With
``auto_reinitialize`` (the default) ``step`` calls it whenever the fastest possible regression of
the outer surface (``SolidMaterial.max_surface_speed``, a host-side bound,
``state.regressed_since_reinit``) may have moved it by one cell since the last call; a caller that captures ``step``
in a graph should turn that off and either call ``reinitialize()`` itself every
``reinit_interval(dt)`` steps, or call ``plan_reinitialize(dt)`` before each capture and replay: the
graph then reinitialises on the device exactly where ``step`` would have.

Ignition: the solid has no flame of its own. A surface cell at or above its material's ignition
temperature pyrolyses at least at ``ignition_rate_floor`` and makes ``stats()["burning"]`` true; the
fluid burns the released fuel gas (``fuel_released``, injected by coupling).

What a body holds: its parameters (``spec``, ``material``, ``head_material``, grid ``origin``, ``dx``,
``shape``), ``state`` (a ``SolidState``: every array and host number that defines the run, so a
checkpoint of it restores the run), ``scratch`` (a ``SolidScratch``: work arrays), and what it
derives from its parameters: ``_materials`` (``DERIVED_ARRAYS``), ``mass_initial_total`` and the
time-step bounds. The arrays of the state are also its read-only attributes (``body.phi``, ...).
Units SI.
"""
from __future__ import annotations

import math

import numpy as np
import warp as wp

from . import flame, levelset, regression, thermal
from .burn import burn_measures
from .mesh import surface_mesh as _surface_mesh
from .params import ShapeSpec, SolidMaterial
from .shapes import build_level_set, grid_layout, load_mesh, shape_bounds
from .state import SolidScratch, SolidState

_BAND_CELLS = 6.0  # the surface speed is extended to |phi| < _BAND_CELLS dx (reinit keeps ~10)
_REINIT_ITERATIONS = 10  # Jacobi passes; phi is a distance to ~ that many cells, clamped beyond
_SAFETY = 0.9


def _state_array(name):
    def get(self):
        return getattr(self.state, name)

    get.__name__ = name
    get.__doc__ = f"``state.{name}`` (read-only; see ``SolidState.{name}``)."
    return property(get)


class SolidBody:
    """A burning solid as a level set on its own local grid.

    Cell (i, j, k) has its centre at ``origin + (i + 0.5, j + 0.5, k + 0.5) * dx`` in the local frame
    (see ``ShapeSpec`` for the canonical frames). The solid is ``phi < 0``; a cell holds material
    where its volume fraction ``clamp(0.5 - phi/dx, 0, 1)`` is positive (above 1e-4); surface cells
    are the material cells that own a piece of the zero crossing of phi (``surface_area > 0``; see
    ``solid/levelset.py``), a one-cell shell around the surface.

    Args:
        shape: the geometry.
        material: the body's material (the whole solid but a match head).
        cell_size: requested local cell edge [m]; a sheet may refine it (``ShapeSpec.effective_cell_size``).
        ambient_temperature: initial temperature of the solid and of ``gas_temperature`` [K].
        device: Warp device.
        padding_cells: empty cells around the shape's bounding box.
        head_material: material of a match head (None: the stick's ``material``).
        max_cells: refuse grids with more cells than this (ValueError naming cell_size).

    Attributes:
        origin: lower grid corner in local coordinates [m], float64 numpy (3,).
        dx: cell edge [m].
        shape: cell counts (nx, ny, nz).
        state: the ``SolidState`` (phi, temperature, masses, books, coupling inputs, material ids and
            the host-side reinitialisation bound); each of its arrays is also a read-only attribute of
            the body: ``phi`` [m], ``temperature`` [K], ``mass``, ``mass_initial``, ``mass_lost``,
            ``mass_lost_cell_total``, ``fuel_released_cell_total`` [kg], ``pyrolysis_rate``
            [kg/(m^2 s)], ``surface_area`` [m^2], ``gas_temperature`` [K] (coupling input, read only at
            surface cells, ambient until coupling writes it), ``exposure`` [0..1] (coupling/scene
            input, 1 by default; 0 insulates: a held end, a face on a wall), ``material_id`` (0 body,
            1 head). Their shapes and dtypes are documented on ``SolidState``.
        scratch: the ``SolidScratch`` work arrays, and the graph-mode ``reinit_gates``.
        auto_reinitialize: ``step`` reinitialises by itself (see the module docstring).
    """

    DERIVED_ARRAYS = ("_materials",)
    """Attributes holding device arrays derived from the parameters alone (neither state nor scratch):
    ``_materials``, the (2,) ``thermal.MaterialParams`` of the body and head materials."""

    phi = _state_array("phi")
    temperature = _state_array("temperature")
    mass = _state_array("mass")
    mass_initial = _state_array("mass_initial")
    mass_lost = _state_array("mass_lost")
    fuel_released = _state_array("fuel_released")
    mass_lost_cell_total = _state_array("mass_lost_cell_total")
    fuel_released_cell_total = _state_array("fuel_released_cell_total")
    pyrolysis_rate = _state_array("pyrolysis_rate")
    surface_area = _state_array("surface_area")
    gas_temperature = _state_array("gas_temperature")
    exposure = _state_array("exposure")
    material_id = _state_array("material_id")
    char = _state_array("char")
    gas_flame = _state_array("gas_flame")
    gas_velocity = _state_array("gas_velocity")
    surface_up = _state_array("surface_up")
    gas_up = _state_array("gas_up")

    def __init__(self, shape: ShapeSpec, material: SolidMaterial, cell_size: float,
                 ambient_temperature: float = 293.15, device="cpu", padding_cells: int = 3,
                 head_material: SolidMaterial | None = None, max_cells: int = 50_000_000):
        if not isinstance(shape, ShapeSpec):
            raise ValueError(f"shape must be a ShapeSpec, not {type(shape).__name__}")
        if not isinstance(material, SolidMaterial):
            raise ValueError(f"material must be a SolidMaterial, not {type(material).__name__}")
        if head_material is not None and not isinstance(head_material, SolidMaterial):
            raise ValueError(f"head_material must be a SolidMaterial or None, not {type(head_material).__name__}")
        if not (cell_size > 0 and math.isfinite(cell_size)):
            raise ValueError(f"cell_size = {cell_size} m must be > 0")
        if not (ambient_temperature > 0 and math.isfinite(ambient_temperature)):
            raise ValueError(f"ambient_temperature = {ambient_temperature} K must be > 0")
        if int(padding_cells) < 1:
            raise ValueError(f"padding_cells = {padding_cells} must be >= 1")
        self.spec = shape
        self.material = material
        self.head_material = head_material if head_material is not None else material
        self.device = wp.get_device(device)
        self.ambient_temperature = float(ambient_temperature)
        self.dx = float(shape.effective_cell_size(cell_size))

        mesh_data = load_mesh(shape.path, shape.mesh_scale) if shape.kind == "mesh" else None
        lo, hi = shape_bounds(shape, None if mesh_data is None else mesh_data[0])
        self._bounds = (lo.copy(), hi.copy())
        layout = grid_layout(lo, hi, self.dx, int(padding_cells))
        n = int(np.prod(layout.shape))
        if n > max_cells:
            raise ValueError(f"cell_size = {cell_size} m gives a local grid of {layout.shape} = {n} cells "
                             f"(more than max_cells = {max_cells}); use larger cells"
                             + (" or a thicker sheet / fewer min_cells_across" if shape.kind == "sheet" else ""))
        self.origin = np.asarray(layout.origin, dtype=np.float64)
        self.shape = layout.shape
        self.auto_reinitialize = True

        dev = self.device
        self.state = SolidState.allocate(self.shape, self.ambient_temperature, dev)
        self.scratch = SolidScratch.allocate(self.shape, dev)
        st = self.state
        build_level_set(shape, layout, st.phi, st.material_id, mesh_data=mesh_data, device=dev)
        mats = (self.material, self.head_material)
        self._materials = thermal.material_array(mats, dev)
        regression.fill_initial_mass(st.phi, st.material_id, self._materials, self.dx, st.mass, st.mass_initial,
                                     dev)
        levelset.compute_surface_area(st.phi, self.dx, st.surface_area, dev)
        self.mass_initial_total = float(np.sum(st.mass_initial.numpy(), dtype=np.float64))
        # explicit conduction limit (see thermal.conduct): F_FLOOR rho c dx^2 / (6 k)
        self._dt_conduction = thermal.stable_conduction_step(mats, self.dx, _SAFETY)
        # the pyrolysis front moves at most a cell per substep; the outer surface (char oxidation)
        # bounds the reinitialisation schedule
        self._max_speed = max(max(m.max_regression_speed, m.max_surface_speed) for m in mats)
        self._surface_speed = max(m.max_surface_speed for m in mats)
        self._flame_on = any(m.flame_heat_transfer_coefficient > 0.0 for m in mats)
        # the jump flooding must see as far as a concurrent flow can lay the flame
        self._flame_reach = max(max(m.flame_attachment_length, m.flame_concurrent_reach)
                                if m.flame_attachment_length > 0.0 else 0.0 for m in mats)

    @property
    def reinit_gates(self) -> list:
        """``scratch.reinit_gates``: the graph-mode reinitialisation flags (see ``SolidScratch``)."""
        return self.scratch.reinit_gates

    # -- host-side schedules (depend on dt and parameters only) -------------------------------------
    def conduction_substeps(self, dt: float) -> int:
        """Explicit conduction substeps that ``step(dt)`` takes (stable, maximum principle)."""
        return max(1, int(math.ceil(dt / self._dt_conduction - 1e-9)))

    def substeps(self, dt: float) -> int:
        """Pyrolysis/regression substeps that ``step(dt)`` takes: the fastest possible regression
        (``max_pyrolysis_rate``) moves the surface by at most one cell in each."""
        return max(1, int(math.ceil(self._max_speed * dt / self.dx - 1e-9)))

    def _advance_reinit_bound(self, dto: float) -> bool:
        """Adds the fastest possible regression over ``dto`` [s] to ``state.regressed_since_reinit``;
        True when that reaches a cell (a reinitialisation is due)."""
        self.state.regressed_since_reinit += self._surface_speed * dto
        return self.state.regressed_since_reinit >= self.dx

    def plan_reinitialize(self, dt: float) -> list[int]:
        """Host-side schedule of the next ``step(dt)`` under the ``auto_reinitialize`` rule, for a
        caller that replays ``step`` from a graph: per regression substep 1 where ``reinitialize()``
        follows it, else 0. Advances the host-side bound exactly as ``step`` would (same float
        arithmetic), and writes the flags into ``reinit_gates`` (device fills, no host read)."""
        n_outer = self.substeps(dt)
        dto = dt / n_outer
        flags = []
        for _ in range(n_outer):
            due = self._advance_reinit_bound(dto)
            if due:
                self.state.regressed_since_reinit = 0.0
            flags.append(int(due))
        gates = self.scratch.reinit_gates
        while len(gates) < n_outer:  # only ever grows: captured graphs hold these arrays
            gates.append(wp.zeros(1, dtype=wp.int32, device=self.device))
        for gate, flag in zip(gates, flags):
            gate.fill_(flag)
        return flags

    def reinit_interval(self, dt: float) -> int:
        """Steps of ``dt`` in which the fastest possible regression moves the surface by one cell:
        call ``reinitialize()`` at least this often when ``auto_reinitialize`` is off."""
        if dt <= 0 or self._surface_speed <= 0:
            return 1 << 30
        return max(1, int(math.floor(self.dx / (self._surface_speed * dt))))

    # -- stepping -------------------------------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advances the solid by ``dt`` [s]: conduction, boundary flux, pyrolysis, regression, books.

        Stable at any ``dt``: it takes ``substeps(dt)`` regression substeps, each with
        ``conduction_substeps`` explicit conduction substeps (counts from dt and the materials only).
        No host reads."""
        dt = float(dt)
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt = {dt} s must be > 0")
        dev = self.device
        st, sc = self.state, self.scratch
        o = wp.vec3(*[float(v) for v in self.origin])
        n_outer = self.substeps(dt)
        dto = dt / n_outer
        n = self.conduction_substeps(dto)
        dts = dto / n
        st.mass_lost.zero_()
        st.fuel_released.zero_()
        gated = not self.auto_reinitialize and len(sc.reinit_gates) > 0
        if gated and len(sc.reinit_gates) < n_outer:
            raise ValueError(f"SolidBody.step: dt = {dt} s needs plan_reinitialize(dt) before the step")
        for outer in range(n_outer):
            levelset.compute_surface_area(st.phi, self.dx, st.surface_area, dev)
            thermal.pyrolysis_rates(st.temperature, st.phi, st.surface_area, st.char, st.material_id, self._materials,
                                    self.dx, st.pyrolysis_rate, sc.front_area, sc.speed, sc.any_burning, dev)
            if self._flame_on:
                flame.flame_cover(st.temperature, st.pyrolysis_rate, st.gas_flame, st.gas_velocity, st.gas_up,
                                  st.surface_up, st.surface_area, st.phi, st.material_id, self._materials, o, self.dx,
                                  self._flame_reach, sc.seed_a, sc.seed_b,
                                  sc.flame_cover, dev)
            thermal.conduct_heat(st.temperature, sc.t_tmp, st.phi, st.surface_area, st.exposure, st.gas_temperature,
                                 sc.flame_cover, st.pyrolysis_rate, sc.front_area, st.char, st.material_id,
                                 self._materials, self.dx, dts, n, dev)
            regression.pyrolyse_fronts(st.pyrolysis_rate, sc.front_area, st.mass, st.mass_initial, st.material_id,
                                       self._materials, dto, st.char, st.mass_lost, st.fuel_released,
                                       st.mass_lost_cell_total, st.fuel_released_cell_total, dev)
            regression.regress_surface(st.phi, st.surface_area, sc.speed, sc.speed_ext, st.temperature, st.char,
                                       st.mass, st.mass_initial, st.material_id, self._materials, o, self.dx, dto,
                                       _BAND_CELLS * self.dx, sc.any_burning, st.mass_lost, st.fuel_released,
                                       st.mass_lost_cell_total, st.fuel_released_cell_total, dev)
            if self.auto_reinitialize:
                if self._advance_reinit_bound(dto):
                    self.reinitialize()
            elif gated:  # the same schedule, planned on the host, decided on the device
                wp.capture_if(sc.reinit_gates[outer], on_true=self._reinit_launches)

    @property
    def flame_on(self) -> bool:
        """Whether a material of the body has a sub-grid flame (a flame heat transfer coefficient > 0)."""
        return self._flame_on

    def flame_attachment(self, out) -> None:
        """The sub-grid flame's attachment [0..1] of every surface cell, without the gas flame's
        share, from the state as it is (the last step's pyrolysis rates, the sampled gas flame and
        flow) into ``out`` (float32, the grid's shape): ``flame.flame_cover`` with
        ``attachment_only``. It uses the jump flooding scratch, which ``step`` rewrites before it
        reads it. Zero without a flame. Launches only."""
        st, sc = self.state, self.scratch
        if not self._flame_on:
            out.zero_()
            return
        o = wp.vec3(*[float(v) for v in self.origin])
        flame.flame_cover(st.temperature, st.pyrolysis_rate, st.gas_flame, st.gas_velocity, st.gas_up,
                          st.surface_up, st.surface_area, st.phi, st.material_id, self._materials, o, self.dx,
                          self._flame_reach, sc.seed_a, sc.seed_b, out, self.device, attachment_only=True)

    def reinitialize(self, iterations: int = _REINIT_ITERATIONS) -> None:
        """Makes phi a signed distance again without moving its zero level set (narrow band).

        Interface cells get the distance to the plane through their grid-line zero crossings; the
        rest ``iterations`` Jacobi passes of the Godunov eikonal update; beyond ``iterations * dx``
        the distance is clamped to that value (sign kept). No host reads."""
        self._reinit_launches(iterations)
        self.state.regressed_since_reinit = 0.0

    def _reinit_launches(self, iterations: int = _REINIT_ITERATIONS) -> None:
        sc = self.scratch
        levelset.reinitialize(self.state.phi, self.dx, iterations, sc.phi_a, sc.phi_b, sc.fixed, self.device)

    def apply_hot_region(self, lo, hi, temperature: float) -> None:
        """Raises the solid temperature inside the local box [lo, hi] [m] to at least ``temperature`` [K]
        (an igniter touching the solid)."""
        thermal.apply_hot_region(self.state.temperature, self.state.phi, self.origin, self.dx, lo, hi,
                                 temperature, self.device)

    # -- reading (host, once per frame) --------------------------------------------------------------
    def local_bounds(self):
        """(lo, hi) float64 arrays (3,) [m]: the bounding box of the initial (rest) shape in the local
        frame. It does not shrink as the solid burns, so a lattice placed around it stays valid."""
        return self._bounds[0].copy(), self._bounds[1].copy()

    def cell_centers(self) -> np.ndarray:
        """Local cell centres [m], float64 (nx, ny, nz, 3)."""
        idx = [np.arange(n) + 0.5 for n in self.shape]
        g = np.stack(np.meshgrid(*idx, indexing="ij"), axis=-1)
        return self.origin + g * self.dx

    def surface_mesh(self):
        """Marching cubes of phi = 0 in local space, on the body's device (``solid/mesh.py``): the
        fields are not copied to the host, only the mesh comes back.

        Returns:
            vertices (V, 3) float64 local [m], faces (F, 3) int64, vertex temperature (V,) float64 [K],
            vertex char (V,) float64 [0..1] (interpolated from the material cells; empty arrays once
            the solid has burnt away).
        """
        return _surface_mesh(self.state.phi, self.state.temperature, self.origin, self.dx,
                             self.ambient_temperature, char=self.state.char)

    def stats(self) -> dict:
        """Frame statistics (host reads).

        Returns:
            mass, mass_initial, mass_lost_total, fuel_released_total [kg]; max_temperature [K] over the
            material cells; burning (some surface cell at or above its ignition temperature);
            surface_area [m^2]; volume [m^3] (sum of volume fractions); max_pyrolysis_rate [kg/(m^2 s)];
            and ``solid.burn.burn_measures``: charred_area, pyrolysing_area [m^2], burn_front,
            charred_length [m] (None where they do not apply).
        """
        st = self.state
        phi = st.phi.numpy()
        T = st.temperature.numpy()
        area = st.surface_area.numpy()
        mid = st.material_id.numpy()
        solid = levelset.material_mask(phi, self.dx)
        ign = np.where(mid == 1, self.head_material.ignition_temperature, self.material.ignition_temperature)
        surf = area > 0
        out = {
            "mass": float(np.sum(st.mass.numpy(), dtype=np.float64)),
            "mass_initial": self.mass_initial_total,
            "mass_lost_total": float(np.sum(st.mass_lost_cell_total.numpy(), dtype=np.float64)),
            "fuel_released_total": float(np.sum(st.fuel_released_cell_total.numpy(), dtype=np.float64)),
            "max_temperature": float(T[solid].max()) if np.any(solid) else self.ambient_temperature,
            "burning": bool(np.any(surf & (T >= ign))),
            "surface_area": float(np.sum(area, dtype=np.float64)),
            "volume": float(np.sum(np.where(solid, np.clip(0.5 - phi / self.dx, 0.0, 1.0), 0.0),
                                   dtype=np.float64) * self.dx ** 3),
            "max_pyrolysis_rate": float(st.pyrolysis_rate.numpy().max()),
        }
        out.update(burn_measures(self))
        return out
