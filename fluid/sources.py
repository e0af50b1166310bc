"""Gas burners: fuel gas injected at a constant mass rate, the fire-science source of a flame.

A burner covers a set of gas cells, each with its share ``weight`` of the burner (the fraction of
the burner's volume inside the cell; the shares sum to 1), so that every substep adds exactly
``mass_rate * dt`` [kg] of fuel, also when the burner is smaller than a cell. Two shapes:

* ``disc``: a horizontal disc perpendicular to the gravity vector (no axis is assumed up), its
  outlet centred at ``center``; the fuel enters the layer of ``thickness`` above it (along
  -gravity). The shares come from sampling the layer (a square lattice in the disc's plane, at
  most min(diameter / 32, dx / 6) apart, times layers at most dx / 6 apart), binned into cells.
* ``box``: an axis-aligned box; the shares are the exact overlap volumes of box and cells.

The injected fuel enters at ``fuel_temperature``: each cell's gas temperature moves toward it by
the injected mass over (injected mass + the cell's air mass), the mixing of the two gases at the
constant heat capacity of the model. A pilot can hold the burner's cells (those at least about
half covered, ``PILOT_SHARE``) at least at ``pilot_temperature`` (above the fluid's ignition
temperature, so the fuel lights): the model has no flame speed and no heat conduction in the
gas, so nothing carries the flame upstream to the outlet. The heat the pilot adds is counted
(``Burner.pilot_heat``), since it adds to the burner's heat release.

``Burner.inject`` launches one kernel over the burner's cells, with no host reads, so it can be
captured in the substep's graph; ``Burner.switch`` sets its two gates (fuel on, pilot on) from
the host clock, outside the graph, with a host -> device copy only when a gate changes (the
window of ``[burner.NAME]`` is decided like the ignition windows). ``burnt_profile`` is the
validation tool's measurement (sim/bench/plume.py): the fuel that the last combustion step burnt,
binned by height above a point.
"""
from __future__ import annotations

import math

import numpy as np
import warp as wp

from fluid.combustion import fuel_correction
from fluid.grid import FluidGrid
from fluid.reduce import launch
from fluid.sampling import decode

wp.set_module_options({"enable_backward": False})

BURNER_SHAPES = ("disc", "box")
"""The shapes of a burner."""

PILOT_SHARE = 0.5
"""The pilot holds the cells whose share of the burner is at least this fraction of the largest
share (the cells at least about half covered): heating the rim cells, which hold little of the
fuel, would cost the pilot more heat than it lights."""


@wp.kernel
def burner_inject(fuel: wp.array3d(dtype=float), temperature: wp.array3d(dtype=float),
                  weight: wp.array3d(dtype=float), lo: wp.vec3i, gate: wp.array(dtype=float),
                  density_per_weight: float, air_density: float, fuel_temperature: float,
                  pilot_temperature: float, pilot_share: float, cell_heat_capacity: float,
                  pilot_heat: wp.array(dtype=wp.float64)):
    """One substep of a burner over its cells (``weight`` spans the cells from ``lo``): where
    ``gate[0]`` > 0, fuel density ``gate[0] * weight * density_per_weight`` [kg/m^3] is added and
    the gas temperature moves toward ``fuel_temperature`` by the mass fraction of the added fuel;
    where ``gate[1]`` > 0, the temperature of the cells with ``weight >= pilot_share`` is raised to
    at least ``pilot_temperature``, and ``pilot_heat[0]`` counts the heat that took [J]
    (``cell_heat_capacity`` = rho c_p dx^3 [J/K])."""
    tid = wp.tid()
    c = decode(tid, weight.shape[1], weight.shape[2])
    w = weight[c[0], c[1], c[2]]
    on = gate[0]
    pilot = gate[1]
    if w <= 0.0:
        return
    i = lo[0] + c[0]
    j = lo[1] + c[1]
    k = lo[2] + c[2]
    t = temperature[i, j, k]
    if on > 0.0:
        add = on * w * density_per_weight
        fuel[i, j, k] = fuel[i, j, k] + add
        t = t + (fuel_temperature - t) * (add / (add + air_density))
    if pilot > 0.0 and w >= pilot_share and t < pilot_temperature:
        wp.atomic_add(pilot_heat, 0, wp.float64((pilot_temperature - t) * cell_heat_capacity))
        t = pilot_temperature
    temperature[i, j, k] = t


@wp.kernel
def burnt_profile(f_adv: wp.array3d(dtype=float), fuel: wp.array3d(dtype=float),
                  solid: wp.array3d(dtype=float), acc: wp.array(dtype=wp.float64), conserve: int,
                  corner: wp.vec3, up: wp.vec3, dx: float, scale: float, profile: wp.array(dtype=wp.float64)):
    """profile[n] += scale * (fuel the last combustion step burnt in the gas cells whose centre
    lies n to n + 1 cells above the reference point along ``up``) [kg/m^3 * scale]. The fuel burnt
    is the advected fuel (with the global conservative correction ``acc``, as ``react_and_cool``
    applies it) minus the fuel that left the step; ``corner`` is the lower domain corner relative
    to the reference point [m]. Heights below 0 count in bin 0, above the last bin in the last.
    One atomic per burning cell (a validation measurement, not part of the substep)."""
    tid = wp.tid()
    c = decode(tid, fuel.shape[1], fuel.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    f0 = f_adv[i, j, k]
    f1 = fuel[i, j, k]
    if solid[i, j, k] > 0.5:
        return
    if conserve == 1:
        f0 = f0 * fuel_correction(acc)
    b = f0 - f1
    if b <= 0.0:
        return
    p = corner + wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5) * dx
    n = int(wp.floor(wp.dot(p, up) / dx))
    n = wp.clamp(n, 0, profile.shape[0] - 1)
    wp.atomic_add(profile, n, wp.float64(b * scale))


# ------------------------------------------------------------------------------------------------
# the burner's cells (host)

def up_vector(gravity) -> np.ndarray:
    """The unit vector against ``gravity`` [m/s^2]; a zero vector has none (ValueError)."""
    g = np.asarray(gravity, dtype=float)
    n = float(np.linalg.norm(g))
    if not n > 0.0:
        raise ValueError("a disc burner lies perpendicular to gravity, and the gravity vector is zero")
    return -g / n


def disc_basis(up) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors that span the plane perpendicular to the unit vector ``up``."""
    up = np.asarray(up, dtype=float)
    a = np.zeros(3)
    a[int(np.argmin(np.abs(up)))] = 1.0
    e1 = np.cross(up, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(up, e1)


def burner_bounds(shape: str, center, extent, thickness: float, up=None) -> tuple[np.ndarray, np.ndarray]:
    """World bounding box (lo, hi) [m] of a burner's injection region: the box, or the disc's layer
    (``extent`` = its diameter, rising ``thickness`` along the unit vector ``up``)."""
    c = np.asarray(center, dtype=float)
    if shape == "box":
        half = 0.5 * np.asarray(extent, dtype=float)
        return c - half, c + half
    up = np.asarray(up, dtype=float)
    r = 0.5 * float(extent)
    reach = r * np.sqrt(np.clip(1.0 - up * up, 0.0, 1.0))  # the disc's half-extent along each axis
    top = c + thickness * up
    return np.minimum(c, top) - reach, np.maximum(c, top) + reach


def _box_weights(grid: FluidGrid, center, size):
    """(lo cell, shares) of an axis-aligned box: exact overlap volumes over the box's volume."""
    lo_p = grid.world_to_index(np.asarray(center, dtype=float) - 0.5 * np.asarray(size, dtype=float))
    hi_p = grid.world_to_index(np.asarray(center, dtype=float) + 0.5 * np.asarray(size, dtype=float))
    lo, parts = [], []
    for a in range(3):
        i0, i1 = int(math.floor(lo_p[a])), int(math.ceil(hi_p[a]))
        i1 = max(i1, i0 + 1)
        cells = np.arange(i0, i1, dtype=float)
        overlap = np.clip(np.minimum(cells + 1.0, hi_p[a]) - np.maximum(cells, lo_p[a]), 0.0, None)
        overlap[overlap < 1e-9 * (hi_p[a] - lo_p[a])] = 0.0  # a face on a cell face, up to round-off
        lo.append(i0)
        parts.append(overlap / overlap.sum())
    w = parts[0][:, None, None] * parts[1][None, :, None] * parts[2][None, None, :]
    return np.asarray(lo), w


def _disc_weights(grid: FluidGrid, center, diameter: float, thickness: float, up):
    """(lo cell, shares) of a disc's injection layer, sampled (see the module doc)."""
    up = np.asarray(up, dtype=float)
    e1, e2 = disc_basis(up)
    r = 0.5 * diameter
    dx = grid.dx
    m = max(32, int(math.ceil(diameter / (dx / 6.0))))
    s = (np.arange(m) + 0.5) / m * diameter - r
    a, b = np.meshgrid(s, s, indexing="ij")
    keep = a * a + b * b <= r * r
    a, b = a[keep], b[keep]
    layers = max(1, int(math.ceil(thickness / (dx / 6.0))))
    plane = np.asarray(center, dtype=float) + a[:, None] * e1 + b[:, None] * e2  # (n, 3)
    lo_b, hi_b = burner_bounds("disc", center, diameter, thickness, up)
    lo = np.floor(grid.world_to_index(lo_b)).astype(int)
    hi = np.floor(grid.world_to_index(hi_b)).astype(int)
    box = tuple(int(n) for n in hi - lo + 1)
    counts = np.zeros(int(np.prod(box)), dtype=np.int64)
    for layer in range(layers):
        p = plane + ((layer + 0.5) / layers * thickness) * up
        idx = np.floor(grid.world_to_index(p)).astype(int) - lo
        idx = np.clip(idx, 0, np.asarray(box) - 1)  # round-off at the box's edge
        flat = (idx[:, 0] * box[1] + idx[:, 1]) * box[2] + idx[:, 2]
        counts += np.bincount(flat, minlength=counts.size)
    return lo, counts.reshape(box).astype(float) / float(counts.sum())


def burner_weights(grid: FluidGrid, shape: str, center, extent, thickness: float | None = None, up=None):
    """The cells a burner covers and their shares of it: (lo, weights), ``weights`` a float64
    array over the cells ``lo`` .. ``lo + weights.shape - 1`` that sums to 1. ``extent``: the
    box's edge lengths or the disc's diameter [m]; ``thickness`` [m] (disc; None: one cell);
    ``up``: the unit vector against gravity (disc). Raises ValueError when the burner reaches
    outside the domain or its shape is unknown."""
    if shape not in BURNER_SHAPES:
        raise ValueError(f"burner shape {shape!r} is not one of {', '.join(BURNER_SHAPES)}")
    thickness = grid.dx if thickness is None else float(thickness)
    lo_b, hi_b = burner_bounds(shape, center, extent, thickness, up)
    tol = 1e-9 * max(grid.dx, 1.0)
    if np.any(lo_b < grid.lower - tol) or np.any(hi_b > grid.upper + tol):
        raise ValueError(f"the burner's region {lo_b.tolist()} .. {hi_b.tolist()} [m] reaches outside the "
                         f"domain {grid.lower.tolist()} .. {grid.upper.tolist()}")
    if shape == "box":
        lo, w = _box_weights(grid, center, extent)
    else:
        lo, w = _disc_weights(grid, center, float(extent), thickness, up)
    # cells that the round-off put one past the domain's edge hold nothing (the region is inside)
    nz = np.argwhere(w > 0.0)
    first, last = nz.min(axis=0), nz.max(axis=0) + 1
    w = w[first[0]:last[0], first[1]:last[1], first[2]:last[2]]
    lo = lo + first
    if np.any(lo < 0) or np.any(lo + np.asarray(w.shape) > np.asarray(grid.shape)):
        raise ValueError("the burner's cells reach outside the grid")
    return lo, w / w.sum()


class Burner:
    """A gas burner on a fluid grid: fuel injected at ``mass_rate`` [kg/s] into the cells it
    covers, and optionally a pilot that holds them hot (see the module doc).

    Args:
        grid: the ``FluidGrid``.
        fuel, temperature: the fluid's fuel [kg/m^3] and temperature [K] arrays (written in place).
        shape: "disc" or "box"; center [m]; extent: the disc's diameter or the box's edge
            lengths [m]; thickness: the disc's injection layer [m] (None: one cell).
        up: the unit vector against gravity (disc).
        mass_rate: fuel mass injected per second [kg/s], >= 0.
        fuel_temperature: temperature of the injected fuel [K].
        pilot_temperature: the pilot's temperature [K].
        air_density: the model's air density [kg/m^3] (the mixing of fuel and air by mass).
        specific_heat: the model's specific heat [J/(kg K)] (the pilot's heat books).
        device: the Warp device of the arrays.
    """

    def __init__(self, grid: FluidGrid, fuel, temperature, shape: str, center, extent, thickness,
                 up, mass_rate: float, fuel_temperature: float, pilot_temperature: float,
                 air_density: float, specific_heat: float, device):
        if not float(mass_rate) >= 0.0:
            raise ValueError(f"Burner.mass_rate = {mass_rate!r} [kg/s] must be >= 0")
        for name, value in (("fuel_temperature", fuel_temperature), ("pilot_temperature", pilot_temperature),
                            ("air_density", air_density), ("specific_heat", specific_heat)):
            if not float(value) > 0.0:
                raise ValueError(f"Burner.{name} = {value!r} must be > 0")
        self.grid = grid
        self.device = wp.get_device(device)
        self.fuel, self.temperature = fuel, temperature
        self.shape = shape
        self.mass_rate = float(mass_rate)
        """Fuel injected per second while the burner is on [kg/s]."""
        self.fuel_temperature = float(fuel_temperature)
        self.pilot_temperature = float(pilot_temperature)
        self.air_density = float(air_density)
        self.cell_heat_capacity = float(air_density) * float(specific_heat) * grid.cell_volume
        lo, w = burner_weights(grid, shape, center, extent, thickness, up)
        self.lo = tuple(int(i) for i in lo)
        """The first cell (i, j, k) of the burner's cells."""
        self.weights = wp.array(w.astype(np.float32), dtype=float, device=self.device)
        """Each covered cell's share of the burner [1], summing to 1 (derived from the geometry)."""
        self.gate = wp.zeros(2, dtype=float, device=self.device)
        """(fuel on, pilot on), 0 or 1, set by ``switch`` from the host clock."""
        self._gate = (0.0, 0.0)
        self.pilot_heat = wp.zeros(1, dtype=wp.float64, device=self.device)
        """Heat the pilot has added since the burner was built [J] (a diagnostic, not checkpointed)."""
        self.cells = int(np.count_nonzero(w))
        """How many cells the burner covers."""
        self.pilot_share = PILOT_SHARE * float(w.max())
        """The least share of a cell that the pilot holds hot: ``PILOT_SHARE`` of the largest."""

    def switch(self, on: bool, pilot: bool) -> None:
        """Set the gates (outside a captured graph: a host -> device copy when one changes)."""
        g = (1.0 if on else 0.0, 1.0 if pilot else 0.0)
        if g != self._gate:
            self.gate.assign(np.asarray(g, dtype=np.float32))
            self._gate = g

    def inject(self, dt: float) -> None:
        """One substep of ``dt`` [s] (launches only, capturable): ``mass_rate * dt`` [kg] of fuel
        where the fuel gate is on, the pilot where its gate is on."""
        density = self.mass_rate * float(dt) / self.grid.cell_volume
        launch(burner_inject, self.weights,
               [self.fuel, self.temperature, self.weights, wp.vec3i(*self.lo), self.gate, density,
                self.air_density, self.fuel_temperature, self.pilot_temperature, self.pilot_share,
                self.cell_heat_capacity, self.pilot_heat], self.device)
