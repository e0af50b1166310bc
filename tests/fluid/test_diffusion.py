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


def test_viscosity_decays_a_shear_mode_at_nu(device):
    """A shear flow u(y) = U cos(pi (j + 1/2) / ny), divergence-free, at rest otherwise: the viscous
    term with nu = Pr D decays it by the discrete mode's factor (1 - lam_nu (2 - 2 cos(pi/ny)))^k
    over k sweeps of lam_nu = Pr D dt/(k dx^2) (away from the open x faces).

    Catches: the viscous term dropped, its sign flipped (the mode would grow), or the Prandtl
    number or the sweep count lost."""
    n, dx, dt, d = 16, 1.0e-3, 1.0e-3, 1.0e-3
    p = dataclasses.replace(QUIET, gas_diffusivity=d, gas_diffusivity_exponent=0.0, gas_prandtl_number=0.7)
    s = _solver(device, p, n, dx)
    j = np.arange(n)
    mode = 0.01 * np.cos(np.pi * (j + 0.5) / n)
    u0 = np.broadcast_to(mode[None, :, None], (n + 1, n, n)).astype(np.float32)
    s.u.assign(np.ascontiguousarray(u0))
    s.step(dt)
    k = Dif.sweeps(d, 0.0, T_AMB, p.adiabatic_flame_temperature, dt, dx)
    assert k == 6
    lam = 0.7 * d * (dt / k) / dx ** 2
    factor = (1.0 - lam * (2.0 - 2.0 * math.cos(math.pi / n))) ** k
    got = s.u.numpy()[n // 2, :, n // 2] / mode
    assert np.allclose(got, factor, atol=2e-4), (got, factor)
    assert 1.0 - factor > 0.02  # the decay is measurable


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
        for _ in range(4):
            s.step(dt)
        burnt[d] = 1.0 - float(s.fuel.numpy().sum()) / m0
    assert burnt[0.0] < 1e-6
    assert burnt[2.1e-5] > 0.01
