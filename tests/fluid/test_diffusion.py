"""The gas's molecular diffusion (fluid/diffusion.py): heat, fuel and smoke at D(T) = D_amb
(T/T_amb)^n, the velocity at nu = Pr D(T).

Each test lets diffusion act alone on a gas at rest (every other term off), so its size can be
compared with a closed form of the discrete scheme, and names what it catches."""
import dataclasses
import math

import numpy as np
import pytest

from fluid import FluidGrid, FluidParams, FluidSolver
from fluid import diffusion as Dif

T_AMB = 293.15
QUIET = dataclasses.replace(FluidParams(), vorticity_confinement=0.0, buoyancy_thermal=0.0, buoyancy_smoke=0.0,
                            cooling_rate=0.0, radiative_absorption=0.0, smoke_dissipation=0.0,
                            flame_dissipation=0.0, velocity_dissipation=0.0, conserve_fuel=False,
                            burn_rate=0.0, expansion=0.0, gas_prandtl_number=0.0)


def _solver(device, params, n=24, dx=1.0e-3):
    return FluidSolver(FluidGrid((n, n, n), dx), params, gravity=(0.0, -9.81, 0.0), ambient_temperature=T_AMB,
                       device=device)


def _blob(n, dx, sigma):
    x = (np.arange(n) + 0.5) * dx
    c = 0.5 * n * dx
    r2 = ((x[:, None, None] - c) ** 2 + (x[None, :, None] - c) ** 2 + (x[None, None, :] - c) ** 2)
    return np.exp(-r2 / (2 * sigma ** 2)), x - c


def _variance(f, xc):
    f = f.astype(np.float64)
    return float((f * xc[:, None, None] ** 2).sum() / f.sum())


@pytest.mark.parametrize("temperature", [T_AMB, 2.0 * T_AMB])
def test_fuel_variance_grows_at_2_D_t(device, temperature):
    """A Gaussian puff of fuel in gas at rest at a uniform temperature T (below ignition): its
    variance along each axis grows by exactly 2 D(T) t with D(T) = D_amb (T/T_amb)^1.75 (the
    7-point scheme keeps the second moment's growth exact away from the walls) and its mass stays.

    Catches: the diffusion dropped, its sign flipped (the puff would sharpen), its size wrong (dt,
    dx^2 or the sweep count lost), or the temperature law dropped (the 2 T_amb case spreads 3.4
    times faster)."""
    d_amb, dt, n, dx = 2.0e-5, 4.0e-3, 24, 1.0e-3
    p = dataclasses.replace(QUIET, gas_diffusivity=d_amb, gas_diffusivity_exponent=1.75)
    s = _solver(device, p, n, dx)
    blob, xc = _blob(n, dx, 2.0e-3)
    s.temperature.fill_(float(temperature))
    s.fuel.assign(blob.astype(np.float32))
    v0 = _variance(blob, xc)
    m0 = float(blob.astype(np.float32).astype(np.float64).sum())
    steps = 5
    for _ in range(steps):
        s.step(dt)
    f = s.fuel.numpy()
    d = d_amb * (temperature / T_AMB) ** 1.75
    grown = _variance(f, xc) - v0
    assert grown == pytest.approx(2.0 * d * steps * dt, rel=0.01)
    assert float(f.astype(np.float64).sum()) == pytest.approx(m0, rel=1e-5)
    assert (f >= 0.0).all()


def test_heat_diffuses_with_the_fuel_and_smoke(device):
    """Temperature and smoke spread at the same D as the fuel (Lewis number 1): a warm puff (below
    ignition, so nothing burns) and a smoke puff of the same shape keep the same shape.

    Catches: the temperature or smoke left out of the diffusion, or given another diffusivity."""
    n, dx, dt = 20, 1.0e-3, 4.0e-3
    s = _solver(device, dataclasses.replace(QUIET, gas_diffusivity=3.0e-5, gas_diffusivity_exponent=0.0), n, dx)
    blob, xc = _blob(n, dx, 1.5e-3)
    s.temperature.assign((T_AMB + 100.0 * blob).astype(np.float32))
    s.fuel.assign((0.5 * blob).astype(np.float32))
    s.density.assign((0.2 * blob).astype(np.float32))
    for _ in range(3):
        s.step(dt)
    fuel, smoke, rise = s.fuel.numpy() / 0.5, s.density.numpy() / 0.2, (s.temperature.numpy() - T_AMB) / 100.0
    assert fuel.max() < 0.8  # it has spread
    np.testing.assert_allclose(smoke, fuel, atol=2e-6)
    np.testing.assert_allclose(rise, fuel, atol=2e-4)


@pytest.mark.parametrize("comp", [0, 1, 2])
def test_viscosity_decays_a_shear_mode_at_nu(device, comp):
    """A shear flow along axis ``comp`` varying across the next axis, U cos(pi (j + 1/2) / n),
    divergence-free, at rest otherwise: the viscous term with nu = Pr D decays it by the discrete
    mode's factor (1 - lam_nu (2 - 2 cos(pi/n)))^k over k sweeps of lam_nu = Pr D dt/(k dx^2) (away
    from the open faces across the flow).

    Catches: the viscous term dropped, its sign flipped (the mode would grow), the Prandtl number or
    the sweep count lost, or a component's faces paired wrongly."""
    n, dx, dt, d = 16, 1.0e-3, 1.0e-3, 1.0e-3
    p = dataclasses.replace(QUIET, gas_diffusivity=d, gas_diffusivity_exponent=0.0, gas_prandtl_number=0.7)
    s = _solver(device, p, n, dx)
    across = (comp + 1) % 3
    j = np.arange(n)
    mode = 0.01 * np.cos(np.pi * (j + 0.5) / n)
    shape = [n, n, n]
    shape[comp] += 1
    view = [1, 1, 1]
    view[across] = n
    field = (s.u, s.v, s.w)[comp]
    field.assign(np.ascontiguousarray(np.broadcast_to(mode.reshape(view), shape).astype(np.float32)))
    s.step(dt)
    k = Dif.sweeps(d, 0.0, T_AMB, p.adiabatic_flame_temperature, dt, dx)
    assert k == 6
    lam = 0.7 * d * (dt / k) / dx ** 2
    factor = (1.0 - lam * (2.0 - 2.0 * math.cos(math.pi / n))) ** k
    idx = [n // 2, n // 2, n // 2]
    idx[across] = slice(None)
    got = field.numpy()[tuple(idx)] / mode
    assert np.allclose(got, factor, atol=2e-4), (got, factor)
    assert 1.0 - factor > 0.02  # the decay is measurable


def test_viscosity_keeps_wall_and_solid_faces(device):
    """Faces on a wall and faces touching a solid keep their boundary value through every viscous
    sweep: a flow along x next to a solid slab and a y_min wall, after one step, is 0 on the wall's
    normal faces and on the slab's faces, and the flow beside the slab is slowed (no-slip through
    the viscous term), while without viscosity it is not.

    Catches: the sweeps diffusing the solid's or wall's faces (their values would drift)."""
    n, dx, dt = 12, 1.0e-3, 1.0e-3
    out = {}
    for pr in (0.0, 0.7):
        p = dataclasses.replace(QUIET, gas_diffusivity=1.0e-3, gas_diffusivity_exponent=0.0, gas_prandtl_number=pr)
        g = FluidGrid((n, n, n), dx, boundary={"y_min": "wall"})
        s = FluidSolver(g, p, gravity=(0.0, -9.81, 0.0), ambient_temperature=T_AMB, device=device)
        solid = np.zeros((n, n, n), np.float32)
        solid[:, 5:7, :] = 1.0  # a slab across y
        s.scratch.solid.assign(solid)
        s.u.fill_(0.01)
        s.v.fill_(0.0)
        s.step(dt)
        out[pr] = (s.u.numpy(), s.v.numpy())
    u, v = out[0.7]
    assert np.abs(v[:, 0, :]).max() == 0.0  # the wall's normal faces
    assert np.abs(u[:, 5:7, :]).max() == 0.0  # faces inside the slab hold the solid's (zero) velocity
    beside = u[n // 2, 7, n // 2]  # the first gas row above the slab
    far = u[n // 2, 10, n // 2]
    assert beside < far - 1e-4  # slowed by the no-slip slab
    assert out[0.0][0][n // 2, 7, n // 2] == pytest.approx(out[0.0][0][n // 2, 10, n // 2], abs=1e-6)


def test_sweeps_keep_the_explicit_bound():
    """The sweep count is even and keeps D(t_cap) dt / (k dx^2) <= 1/6; 0 without diffusion."""
    for dt in (1e-4, 1e-3, 4e-3):
        for dx in (2.3e-4, 1e-3, 2.5e-3):
            k = Dif.sweeps(2.1e-5, 1.75, T_AMB, 1800.0, dt, dx)
            assert k >= 2 and k % 2 == 0
            assert 2.1e-5 * (1800.0 / T_AMB) ** 1.75 * dt / (k * dx * dx) <= 1.0 / 6.0 + 1e-12
    assert Dif.sweeps(0.0, 1.75, T_AMB, 1800.0, 1e-3, 1e-3) == 0


def test_diffusion_lets_fuel_at_the_ceiling_burn(device):
    """A column of hot products with fuel in it at the adiabatic flame temperature in cold air at
    rest: without diffusion its fuel cannot burn (the oxygen-limited ceiling), with it the
    column's edge cools by mixing and its fuel burns, the mechanism that ends a laminar flame.

    Catches: diffusion not reaching the combustion (run after it, or on the wrong buffers)."""
    n, dx, dt = 16, 1.0e-3, 2.0e-3
    burnt = {}
    for d in (0.0, 2.1e-5):
        p = dataclasses.replace(QUIET, gas_diffusivity=d, burn_rate=150.0)
        s = _solver(device, p, n, dx)
        t = np.full((n, n, n), T_AMB, np.float32)
        f = np.zeros((n, n, n), np.float32)
        t[6:10, :, 6:10] = p.adiabatic_flame_temperature
        f[6:10, :, 6:10] = 0.01
        s.temperature.assign(t)
        s.fuel.assign(f)
        m0 = float(f.sum())
        s.step(dt)  # one step: the diffusion must reach this step's combustion
        burnt[d] = 1.0 - float(s.fuel.numpy().sum()) / m0
    assert burnt[0.0] < 1e-6
    assert burnt[2.1e-5] > 0.05


def test_fuel_mass_kept_across_a_temperature_gradient(device):
    """With D varying along a temperature gradient (293 K to 580 K, below ignition) and solid cells in
    the gas, the fuel's total is unchanged to float32 round-off: each face's coefficient is one value
    for both its cells (D at the mean of their temperatures) and no flux enters a solid.

    Catches: D taken per cell instead of per face (the fluxes would not cancel), or flux into solids."""
    n, dx, dt = 16, 1.0e-3, 4.0e-3
    s = _solver(device, dataclasses.replace(QUIET, gas_diffusivity=4.0e-5), n, dx)
    x = np.arange(n)
    t = np.broadcast_to((T_AMB + 18.0 * x)[:, None, None], (n, n, n)).astype(np.float32)
    s.temperature.assign(np.ascontiguousarray(t))
    blob, _ = _blob(n, dx, 2.0e-3)
    solid = np.zeros((n, n, n), np.float32)
    solid[4:6, 4:12, 4:12] = 1.0
    fuel = (blob * (solid < 0.5)).astype(np.float32)
    s.fuel.assign(fuel)
    s.scratch.solid.assign(solid)
    m0 = float(fuel.astype(np.float64).sum())
    for _ in range(4):
        s.step(dt)
    f = s.fuel.numpy().astype(np.float64)
    assert f[solid > 0.5].max() == 0.0
    assert float(f.sum()) == pytest.approx(m0, rel=2e-6)
    assert np.abs(f - fuel).max() > 1e-3  # it did diffuse
