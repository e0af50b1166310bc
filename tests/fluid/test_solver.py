"""FluidSolver: buoyancy direction, fuel conservation, combustion, ignition, graph capture."""
import numpy as np
import pytest
import warp as wp

from fluid import FluidGrid, FluidParams, FluidSolver
from fluid.solver import project

FACES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
CLOSED = {f: "wall" for f in FACES}
T_AMB = 293.15


def _set(arr, values):
    arr.assign(np.asarray(values, dtype=np.float32))


@pytest.mark.parametrize("gravity", [(0.0, -9.81, 0.0), (9.81, 0.0, 0.0)])
def test_hot_blob_rises_against_gravity(device, gravity):
    n = 12
    g = FluidGrid((n, n, n), 0.01, boundary=CLOSED)
    s = FluidSolver(g, FluidParams(vorticity_confinement=0.0), gravity=gravity, ambient_temperature=T_AMB,
                    device=device)
    c = g.cell_centers()
    centre = g.lower + 0.5 * (g.upper - g.lower)
    blob = np.exp(-((c - centre) ** 2).sum(-1) / (2 * 0.015 ** 2))
    _set(s.temperature, T_AMB + 400.0 * blob)

    def centroid():
        excess = s.temperature.numpy() - T_AMB
        return (excess[..., None] * c).sum((0, 1, 2)) / excess.sum()

    c0 = centroid()
    for _ in range(10):
        s.step(0.004)
    up = -np.asarray(gravity) / np.linalg.norm(gravity)
    shift = centroid() - c0
    assert shift @ up > 0.1 * g.dx  # rose along -g
    assert np.linalg.norm(shift - (shift @ up) * up) < 0.1 * abs(shift @ up)  # and not sideways
    # the gas in the blob moves along -g
    vel = np.array([s.u.numpy()[6, 5:7, 5:7].mean(), s.v.numpy()[5:7, 6, 5:7].mean(), s.w.numpy()[5:7, 5:7, 6].mean()])
    assert vel @ up > 0.0 and vel @ up > 5 * np.linalg.norm(vel - (vel @ up) * up)
    assert s.stats()["max_divergence"] < 1e-2  # [1/s], velocities ~0.1 m/s on 1 cm cells


def _swirl(n, g, device, seed=7):
    rng = np.random.default_rng(seed)
    shapes = ((n + 1, n, n), (n, n + 1, n), (n, n, n + 1))
    vel = [wp.array(0.5 * rng.standard_normal(s).astype(np.float32), device=device) for s in shapes]
    return project(*vel, 0.01, g)[:3]


def _fuel_blob(g):
    c = g.cell_centers()
    centre = g.lower + 0.4 * (g.upper - g.lower)
    return 0.05 * np.exp(-((c - centre) ** 2).sum(-1) / (2 * (2 * g.dx) ** 2))


@pytest.mark.parametrize("scheme", ["semi_lagrangian", "maccormack"])
def test_fuel_conserved_in_closed_box(device, scheme):
    """No burning (cold gas), a swirling flow in a closed box with an obstacle: the total fuel
    stays constant to round-off with the conservative correction; without it, advection alone
    changes the total measurably (so the test is not vacuous)."""
    n = 12
    g = FluidGrid((n, n, n), 0.01, boundary=CLOSED)
    totals = {}
    for conserve in (True, False):
        p = FluidParams(fuel_advection=scheme, conserve_fuel=conserve, buoyancy_thermal=0.0,
                        vorticity_confinement=0.0)
        s = FluidSolver(g, p, gravity=(0.0, -9.81, 0.0), ambient_temperature=T_AMB, device=device)
        solid = np.zeros(g.shape, np.float32)
        solid[7:9, 7:9, 3:9] = 1.0
        _set(s.solid, solid)
        fuel = _fuel_blob(g)
        fuel[7, 7, 5] = 0.2  # pyrolysis fuel splatted into a solid cell: it must move out, not vanish
        _set(s.fuel, fuel)
        u, v, w = _swirl(n, g, device)
        wp.copy(s.u, u), wp.copy(s.v, v), wp.copy(s.w, w)
        m0 = s.stats()["fuel_total"]
        for _ in range(12):
            s.step(0.01)
        st = s.stats()
        totals[conserve] = (m0, st["fuel_total"])
        assert st["max_temperature"] < p.ignition_temperature
        assert np.abs(s.fuel.numpy()[solid > 0.5]).max() == 0.0  # no fuel left inside the solid
        assert np.abs(s.u.numpy()).max() > 0.1  # the flow really moved the fuel
    m0, m1 = totals[True]
    assert abs(m1 - m0) / m0 < 2e-6
    m0, m1 = totals[False]
    assert abs(m1 - m0) / m0 > 1e-4


def test_fuel_exactly_conserved_at_rest(device):
    """Zero velocity, no burning, no correction, no diffusion: advection leaves the fuel bit for bit."""
    n = 8
    g = FluidGrid((n, n, n), 0.01, boundary=CLOSED)
    p = FluidParams(conserve_fuel=False, buoyancy_thermal=0.0, buoyancy_smoke=0.0, gas_diffusivity=0.0)
    s = FluidSolver(g, p, gravity=(0.0, 0.0, -9.81), device=device)
    fuel = _fuel_blob(g).astype(np.float32)
    _set(s.fuel, fuel)
    for _ in range(5):
        s.step(0.01)
    np.testing.assert_array_equal(s.fuel.numpy(), fuel)


def test_combustion_defaults(device):
    """A fuel blob above ignition burns with the default parameters: fuel goes down, the gas
    peaks in 1200-1900 K, flame and smoke appear, and the expansion drives an outflow (D = S)."""
    n = 12
    g = FluidGrid((n, n, n), 0.002, boundary={"y_min": "wall"})  # match-flame scale cells
    s = FluidSolver(g, FluidParams(), gravity=(0.0, -9.81, 0.0), ambient_temperature=T_AMB, device=device)
    fuel = np.zeros(g.shape, np.float32)
    fuel[4:8, 2:6, 4:8] = 0.1
    _set(s.fuel, fuel)
    s.apply_hot_region(g.lower + np.array([4, 2, 4]) * g.dx, g.lower + np.array([8, 6, 8]) * g.dx, 900.0)
    m0 = s.stats()["fuel_total"]
    peak, flame, src = 0.0, 0.0, 0.0
    for _ in range(20):
        s.step(0.002)
        st = s.stats()
        peak = max(peak, st["max_temperature"])
        flame = max(flame, float(s.flame.numpy().max()))
        src = max(src, float(s.source.numpy().max()))
    assert st["fuel_total"] < 0.6 * m0
    assert 1200.0 <= peak <= 1900.0
    assert 0.0 < flame <= 1.0
    assert st["smoke_total"] > 0.0
    assert src > 1.0  # [1/s] the reaction expands the gas
    assert st["max_divergence"] < 1e-3 * src + 1e-3


def test_heat_release_balances_fuel_burnt(device):
    """At rest without cooling or expansion, each cell's temperature rise equals
    burnt * H / (rho c_p), the smoke equals yield * burnt, and nothing burns below ignition."""
    n = 8
    g = FluidGrid((n, n, n), 0.002, boundary=CLOSED)
    p = FluidParams(expansion=0.0, cooling_rate=0.0, buoyancy_thermal=0.0, buoyancy_smoke=0.0,
                    vorticity_confinement=0.0, smoke_dissipation=0.0, conserve_fuel=False, gas_diffusivity=0.0)
    s = FluidSolver(g, p, gravity=(0.0, -9.81, 0.0), device=device)
    fuel0 = np.full(g.shape, 0.02, np.float32)
    t0 = np.full(g.shape, 500.0, np.float32)  # below ignition (600 K) ...
    t0[:4] = 800.0  # ... and above it
    _set(s.fuel, fuel0)
    _set(s.temperature, t0)
    for _ in range(6):
        s.step(0.005)
    fuel, temp, smoke, flame = (a.numpy() for a in (s.fuel, s.temperature, s.density, s.flame))
    burnt = fuel0 - fuel
    # below ignition: nothing burns
    np.testing.assert_array_equal(fuel[4:], fuel0[4:])
    np.testing.assert_array_equal(temp[4:], t0[4:])
    assert smoke[4:].max() == 0.0 and flame[4:].max() == 0.0
    # above ignition: burning, with the energy balance of the heat of combustion
    assert burnt[:4].min() > 0.5 * 0.02 * (1 - np.exp(-p.burn_rate * 0.03))
    rise = burnt[:4] * p.heat_of_combustion / (p.air_density * p.specific_heat)
    np.testing.assert_allclose(temp[:4] - t0[:4], rise, rtol=1e-3)
    np.testing.assert_allclose(smoke[:4], p.smoke_yield * burnt[:4], rtol=1e-3)
    assert temp.max() <= p.adiabatic_flame_temperature + 1e-3
    assert flame[:4].min() > 0.0


def test_hot_region(device):
    g = FluidGrid((8, 8, 8), 0.01, origin=(-0.04, 0.0, -0.04))
    s = FluidSolver(g, FluidParams(), device=device)
    t = np.full(g.shape, T_AMB, np.float32)
    t[0, 0, 0] = 2000.0
    _set(s.temperature, t)
    s.apply_hot_region((-0.04, 0.0, -0.04), (0.0, 0.02, 0.0), 800.0)  # cells i, k < 4 and j < 2
    a = s.temperature.numpy()
    assert a[0, 0, 0] == 2000.0  # "at least": hotter gas stays hotter
    np.testing.assert_array_equal(a[:4, :2, :4][a[:4, :2, :4] != 2000.0], 800.0)
    assert a[4:].max() == np.float32(T_AMB) and a[:, 2:].max() == np.float32(T_AMB)
    s.apply_hot_region((0.011, 0.051, 0.011), (0.012, 0.052, 0.012), 700.0)  # smaller than a cell
    a = s.temperature.numpy()
    assert a[5, 5, 5] == 700.0 and (a == 700.0).sum() == 1


def test_captured_step_matches_direct_step(device):
    """The substep replayed from a captured graph gives the same fields as direct steps."""
    n = 8
    g = FluidGrid((n, n, n), 0.002, boundary={"y_min": "wall"})

    def make():
        s = FluidSolver(g, FluidParams(), gravity=(0.0, -9.81, 0.0), device=device)
        fuel = np.zeros(g.shape, np.float32)
        fuel[3:5, 1:3, 3:5] = 0.1
        _set(s.fuel, fuel)
        solid = np.zeros(g.shape, np.float32)
        solid[3:5, 5, 3:5] = 1.0
        _set(s.solid, solid)
        s.apply_hot_region(g.lower, g.upper, 700.0)
        return s

    a, b = make(), make()
    for _ in range(3):
        a.step(0.002)
    # capture records the launches without running them (CPU and CUDA alike)
    with wp.ScopedCapture(device=device) as cap:
        b.step(0.002)
    for _ in range(3):
        wp.capture_launch(cap.graph)
    for name in ("u", "v", "w", "temperature", "fuel", "density", "flame", "pressure", "source"):
        np.testing.assert_array_equal(getattr(a, name).numpy(), getattr(b, name).numpy(), err_msg=name)
    assert a.stats()["max_temperature"] > 750.0 and a.flame.numpy().max() > 0.0  # it did burn


def test_max_speed(device):
    g = FluidGrid((6, 6, 6), 0.01)
    s = FluidSolver(g, FluidParams(), device=device)
    s.u.fill_(1.5)
    s.v.fill_(-2.0)
    assert s.max_speed() == pytest.approx(2.5, rel=1e-6)


def test_vorticity_confinement_feeds_the_swirl(device):
    """Confinement pushes along N x omega, which spins vortices up: with it the flow keeps more
    kinetic energy than without (same numerical dissipation otherwise); and it never acts on a
    flow without vorticity."""
    n = 12
    g = FluidGrid((n, n, n), 0.01, boundary=CLOSED)
    energy = {}
    for eps in (0.0, 50.0):
        p = FluidParams(vorticity_confinement=eps, buoyancy_thermal=0.0, buoyancy_smoke=0.0)
        s = FluidSolver(g, p, gravity=(0.0, -9.81, 0.0), device=device)
        u, v, w = _swirl(n, g, device, seed=11)
        wp.copy(s.u, u), wp.copy(s.v, v), wp.copy(s.w, w)
        for _ in range(5):
            s.step(0.005)
        energy[eps] = sum(float((a.numpy().astype(np.float64) ** 2).sum()) for a in (s.u, s.v, s.w))
    assert energy[50.0] > 1.05 * energy[0.0]
    # a uniform flow in an open box has no vorticity: confinement leaves it alone
    s = FluidSolver(FluidGrid((n, n, n), 0.01), FluidParams(vorticity_confinement=20.0, buoyancy_thermal=0.0),
                    device=device)
    s.u.fill_(0.3)
    s.step(0.005)
    np.testing.assert_allclose(s.u.numpy(), 0.3, rtol=1e-5)
    np.testing.assert_allclose(s.v.numpy(), 0.0, atol=1e-6)


@pytest.mark.parametrize("gravity, layer", [((0.0, -9.81, 0.0), (slice(None), -1, slice(None))),
                                            ((9.81, 0.0, 0.0), (0, slice(None), slice(None))),
                                            ((0.0, 0.0, -9.81), (slice(None), slice(None), -1))])
def test_top_max_temperature_reads_the_layer_against_gravity(device, gravity, layer):
    """``stats()["top_max_temperature"]`` is the hottest gas in the layer of cells at the domain face
    most against gravity (whichever axis that is), not elsewhere; None without gravity."""
    g = FluidGrid((6, 7, 8), 0.01)
    s = FluidSolver(g, FluidParams(), gravity=gravity, ambient_temperature=T_AMB, device=device)
    t = np.full(g.shape, T_AMB, np.float32)
    t[3, 3, 3] = 1500.0  # hotter, but inside
    t[layer] = 700.0
    t[layer][1, 2] = 900.0
    _set(s.temperature, t)
    st = s.stats()
    assert st["max_temperature"] == pytest.approx(1500.0)
    assert st["top_max_temperature"] == pytest.approx(900.0)
    s0 = FluidSolver(g, FluidParams(), gravity=(0.0, 0.0, 0.0), ambient_temperature=T_AMB, device=device)
    assert s0.stats()["top_max_temperature"] is None
