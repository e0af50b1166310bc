"""The fluid at its open faces and in an expanding flow: the numerics that made the coupled fire
depend on the time step.

* MacCormack's correction is made only where both traces stay inside the domain: at an outflow
  face the reverse step would compare a cell with ambient ghost air that is not there, and the
  clamp (which holds the cell's own value for a trace shorter than a cell) turns that into a
  ratchet that only ever raises temperature and fuel.
* The far field beyond an open face is air at rest: velocity tangential to an open face that flows
  in through it is 0, so a sideways wind cannot persist in an open box.
* Fuel and smoke are densities: an expanding flow (div u = S > 0) dilutes them locally,
  exp(-S dt) per substep, instead of the advection creating mass that a global rescale removes.
"""
import dataclasses

import numpy as np
import warp as wp

from fluid import FluidGrid, FluidParams, FluidSolver
from fluid.advection import advect_scalar

T_AMB = 293.15
QUIET = dataclasses.replace(FluidParams(), vorticity_confinement=0.0, buoyancy_thermal=0.0, buoyancy_smoke=0.0,
                            cooling_rate=0.0, radiative_absorption=0.0, smoke_dissipation=0.0,
                            flame_dissipation=0.0, velocity_dissipation=0.0, conserve_fuel=False,
                            gas_diffusivity=0.0)


def _uniform_v(device, shape, speed):
    nx, ny, nz = shape
    u = wp.zeros((nx + 1, ny, nz), dtype=float, device=device)
    v = wp.full((nx, ny + 1, nz), float(speed), dtype=float, device=device)
    w = wp.zeros((nx, ny, nz + 1), dtype=float, device=device)
    return u, v, w


def test_maccormack_no_ratchet_at_outflow(device):
    """A temperature rising linearly toward the open top face, carried up and out at 0.3 cells a
    step: the exact result, and semi-Lagrangian's (exact for a linear profile), is the profile
    shifted, T - 0.3 * gradient in every cell above the inflow row, the top cell included. With
    the correction made against the ambient ghost, the top cell would keep its value (1000 K) instead
    of falling to 985 K, step after step: the ratchet.

    Catches: the MacCormack correction made where the forward trace leaves the domain."""
    shape, dx, dt, speed = (4, 12, 4), 0.01, 0.01, 0.3  # 0.3 m/s * 0.01 s / 0.01 m = 0.3 cells
    g = FluidGrid(shape, dx)
    u, v, w = _uniform_v(device, shape, speed)
    grad = 50.0  # K per cell
    j = np.arange(shape[1])
    t0 = 1000.0 - grad * (shape[1] - 1 - j)  # 450 K at the bottom, 1000 K at the top
    T = wp.array(np.broadcast_to(t0[None, :, None], shape).astype(np.float32), device=device)
    out = advect_scalar(T, u, v, w, dt, g, "maccormack", ambient=T_AMB).numpy()
    expected = t0 - grad * speed * dt / dx
    np.testing.assert_allclose(out[:, 1:, :], np.broadcast_to(expected[None, 1:, None], (4, 11, 4)), atol=2e-3)
    assert out[:, -1, :].max() < 990.0  # the top cell cools as its gas leaves (985 K), no ratchet


def test_uniform_wind_is_not_fed_through_open_side_faces(device):
    """Air at rest beyond the open faces: an open box with a uniform wind along x and a uniform
    inflow through its bottom face (v > 0): the x velocity carried in through the bottom is the
    far field's, 0 m/s, in the first layer of faces whose departure point lies below the box; above
    it the wind is carried unchanged. Extrapolating the inside velocity there (the old treatment)
    kept the wind alive whatever came in.

    Catches: the far field's tangential velocity taken from inside the domain."""
    shape, dx, dt = (6, 8, 4), 0.01, 0.01
    g = FluidGrid(shape, dx)
    s = FluidSolver(g, QUIET, ambient_temperature=T_AMB, device=device)
    s.u.fill_(0.4)
    s.v.fill_(0.3)  # 0.3 cells a step up: the u faces of row j = 0 (at y = 0.5 cells) stay inside
    s.step(dt)
    u = s.u.numpy()
    np.testing.assert_allclose(u, 0.4, rtol=1e-5)  # 0.3 cells: no u face's trace leaves through y_min
    s.v.fill_(0.7)  # 0.7 cells a step: row j = 0 departs from below the box
    s.u.fill_(0.4)
    s.step(dt)
    u = s.u.numpy()
    np.testing.assert_allclose(u[:, 0, :], 0.0, atol=1e-6)
    np.testing.assert_allclose(u[:, 1:, :], 0.4, rtol=1e-5)


def test_expansion_dilutes_fuel_and_smoke(device):
    """Fuel and smoke are densities [kg/m^3]: in a flow expanding at div u = S [1/s] they thin out
    as exp(-S dt) per substep (the conservative form d(rho)/dt + div(rho u) = 0), while the
    temperature, a value the gas carries, does not. Set-up: u = S (x - x_c) along x (div u = S in
    every cell; all open faces are outflow), uniform fuel, smoke and temperature; nothing burns.
    And the books: the fuel mass left in the box is the exact solution's, to 1e-4 of the mass.

    Catches: the dilution dropped (fuel stays at its value: mass grows by S dt a step), its sign
    flipped, or applied to the temperature."""
    shape, dx, dt, S = (16, 4, 4), 0.01, 0.02, 5.0  # S dt = 0.1
    g = FluidGrid(shape, dx)
    s = FluidSolver(g, dataclasses.replace(QUIET, ignition_temperature=3000.0, adiabatic_flame_temperature=4000.0),
                    ambient_temperature=T_AMB, device=device)
    x_faces = np.arange(shape[0] + 1, dtype=float) * dx
    xc = 0.5 * shape[0] * dx
    s.u.assign(np.broadcast_to((S * (x_faces - xc))[:, None, None], s.u.shape).astype(np.float32))
    f0, d0, t0 = 0.01, 0.002, 500.0
    s.fuel.fill_(f0)
    s.density.fill_(d0)
    s.temperature.fill_(t0)
    mass0 = f0 * g.cell_volume * np.prod(shape)
    s.step(dt)
    fuel, smoke, temp = s.fuel.numpy(), s.density.numpy(), s.temperature.numpy()
    inner = (slice(2, -2), slice(None), slice(None))  # away from the outflow faces' stencils
    np.testing.assert_allclose(fuel[inner], f0 * np.exp(-S * dt), rtol=1e-4)
    np.testing.assert_allclose(smoke[inner], d0 * np.exp(-S * dt), rtol=1e-4)
    np.testing.assert_allclose(temp[inner], t0, rtol=1e-5)
    # books: the exact solution is uniform, f0 exp(-S dt) (a uniform density in a linear flow), so
    # the mass left in the box is mass0 exp(-S dt); what is missing left through x_min and x_max.
    # Without the dilution the box would still hold mass0 (10 % too much)
    mass1 = float(fuel.sum()) * g.cell_volume
    assert abs(mass1 - mass0 * np.exp(-S * dt)) < 1e-3 * mass0 * S * dt
