"""The coupling layer's typed state: what a checkpoint saves of the coupler and of each coupled
solid (its FFD lattice and deformer, the lattice motion, the fuel books).

Everything else the coupler holds is either configuration (yields, ignition temperatures, the
rest lattice and its tetrahedra) or recomputed each substep before it is read (the pose's device
copies, the world bounds, the world-space level set, the face map, the deformed tets, which
``Coupler.restored`` refreshes from the restored lattice).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import warp as wp


@dataclass(eq=False)
class CoupledSolidState:
    """One coupled solid's state (Warp arrays on the coupler's device)."""

    deformed: wp.array
    """Deformed lattice vertices, deformed-local frame [m], vec3 (V,)."""
    previous_vertices: wp.array
    """The deformed vertices before the last FFD update [m], vec3 (V,)."""
    vertex_velocity: wp.array
    """Lattice vertex velocity [m/s] of the last FFD update, vec3 (V,)."""
    fuel_injected: wp.array
    """Fuel mass injected into the fluid so far [kg], float64 (1,)."""
    residue_released: wp.array = None
    """Residue of the solid's released parts put into the gas's smoke so far [kg], float64 (1,)."""
    deformer: dict = field(default_factory=dict)
    """The deformer's own arrays (``state_arrays()`` of ``StickDeformer``, ``SheetDeformer`` or
    ``SpringDeformer``), by name."""


@dataclass(eq=False)
class CouplerState:
    """The coupler's host-side clock and books."""

    substeps: int = 0
    """Substeps run so far."""
    time: float = 0.0
    """Simulated time of the last pose upload [s] (scripted poses, igniters on solids)."""
