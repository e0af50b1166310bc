"""Size and sign of each physics term a scene can switch on in the fluid step.

Each test sets up a state in which one term acts alone and the projection cannot hide it (a force
field without divergence, or a scalar at rest), so that one ``FluidSolver.step`` (or one
``advect_velocity``) must reproduce the documented formula of ``fluid.params`` to round-off. Each
docstring names the mutation of the kernels that the test catches (flipped sign, dropped term,
wrong factor); the mutation check of these tests is in the report that added them.
"""
import dataclasses

import numpy as np
import pytest
import warp as wp

from fluid import FluidGrid, FluidParams, FluidSolver

try:
    from fluid.solver import advect_velocity
except ImportError:  # the operators may move out of fluid.solver; fluid re-exports them
    from fluid import advect_velocity

T_AMB = 293.15
SIGMA = 5.670374419e-8  # Stefan-Boltzmann [W/(m^2 K^4)]

# every switchable term off: a test turns on the one it checks
QUIET = dataclasses.replace(FluidParams(), vorticity_confinement=0.0, buoyancy_thermal=0.0, buoyancy_smoke=0.0,
                            cooling_rate=0.0, radiative_absorption=0.0, smoke_dissipation=0.0,
                            flame_dissipation=0.0, velocity_dissipation=0.0, conserve_fuel=False,
                            gas_diffusivity=0.0)


def _f32(a):
    return np.ascontiguousarray(a, dtype=np.float32)


def _face_shapes(shape):
    nx, ny, nz = shape
    return ((nx + 1, ny, nz), (nx, ny + 1, nz), (nx, ny, nz + 1))


def _faces_from_cells(f, axis, open_lo=True, open_hi=True):
    """Cell values -> the faces along ``axis`` as the force kernel averages them: the mean of the two
    cells beside an inner face, the one cell beside an open domain face, 0 on a wall."""
    f = np.moveaxis(f, axis, 0)
    n = f.shape[0]
    out = np.zeros((n + 1,) + f.shape[1:])
    out[1:n] = 0.5 * (f[:-1] + f[1:])
    out[0] = f[0] if open_lo else 0.0
    out[n] = f[n - 1] if open_hi else 0.0
    return np.moveaxis(out, 0, axis)


# ------------------------------------------------------------------------------------------------
# vorticity confinement

def _confinement_faces(u, v, w, eps, dx):
    """The documented force f = eps * dx * (N x omega), N = grad|omega| / |grad|omega||, omega the
    curl of the cell-centred velocity (central differences, one-sided at the domain ends), in
    float64, averaged onto the faces of an open box."""
    vel = [0.5 * (u[1:] + u[:-1]), 0.5 * (v[:, 1:] + v[:, :-1]), 0.5 * (w[:, :, 1:] + w[:, :, :-1])]
    d = [[np.gradient(vel[c].astype(np.float64), dx, axis=a) for a in range(3)] for c in range(3)]
    omega = np.stack([d[2][1] - d[1][2], d[0][2] - d[2][0], d[1][0] - d[0][1]], axis=-1)
    mag = np.linalg.norm(omega, axis=-1)
    grad = np.stack([np.gradient(mag, axis=a) for a in range(3)], axis=-1)
    gl = np.linalg.norm(grad, axis=-1, keepdims=True)
    n_hat = np.where(gl > 1e-12, grad / np.maximum(gl, 1e-300), 0.0)
    f = eps * dx * np.cross(n_hat, omega)
    return [_faces_from_cells(f[..., c], c) for c in range(3)], grad, mag


@pytest.mark.parametrize("flow_axis,shear_axis", [(0, 1), (1, 2), (2, 0), (0, 2)])
def test_vorticity_confinement_sign_and_size(device, flow_axis, shear_axis):
    """Vorticity confinement f = eps * dx * (N x omega) (Fedkiw, Stam & Jensen 2001), its sign and size.

    A jet: the velocity component along ``flow_axis`` is a Gaussian profile across ``shear_axis``
    and uniform along the other axes, in an open box; nothing else acts. Its self-advection is exact
    (the profile is uniform along the flow), and the confinement force points along the flow and
    varies only across it, so it has no divergence and the projection leaves it alone: after one
    step the velocity change must be dt times the documented force, face by face. Physically the
    force steepens the two shear layers: the jet's core speeds up and its outer flanks slow down.

    Catches: the confinement's sign flipped (the core slows down), dropped, or its size wrong (the
    factor dx or eps lost or doubled, N not normalised)."""
    n, dx, eps, dt, peak = 16, 0.01, 10.0, 1.0e-3, 1.0
    shape = [4, 4, 4]
    shape[shear_axis] = n
    g = FluidGrid(tuple(shape), dx)
    p = dataclasses.replace(QUIET, vorticity_confinement=eps)
    s = FluidSolver(g, p, gravity=(0.0, -9.81, 0.0), ambient_temperature=T_AMB, device=device)
    # the jet profile at the faces of the flow component (their shear-axis coordinate is a cell centre)
    fs = _face_shapes(g.shape)
    coord = np.arange(fs[flow_axis][shear_axis]) + 0.5  # [cells]
    profile = peak * np.exp(-(coord - 0.5 * n) ** 2 / (2 * 2.3 ** 2))
    bshape = [1, 1, 1]
    bshape[shear_axis] = -1
    comps = [np.zeros(fs[c], np.float32) for c in range(3)]
    comps[flow_axis] = _f32(np.broadcast_to(profile.reshape(bshape), fs[flow_axis]))
    for arr, a in zip((s.u, s.v, s.w), comps):
        arr.assign(a)

    expected, grad, mag = _confinement_faces(*comps, eps, dx)
    # the set-up is well conditioned: where the vorticity matters, grad|omega| is far from 0
    strong = mag > 0.05 * mag.max()
    assert np.linalg.norm(grad, axis=-1)[strong].min() > 0.03 * np.linalg.norm(grad, axis=-1).max()

    s.step(dt)
    got = [a.numpy().astype(np.float64) - b for a, b in zip((s.u, s.v, s.w), comps)]
    scale = dt * np.abs(expected[flow_axis]).max()
    assert scale > 1e-3  # [m/s] the force is far above the float32 round-off of the velocity
    for c in range(3):
        np.testing.assert_allclose(got[c], dt * expected[c], rtol=0, atol=2e-3 * scale)
    # the physics: the core (largest speed) accelerates, the flanks decelerate, the cross flow stays 0
    flow = comps[flow_axis]
    core = flow >= 0.95 * flow.max()
    flank = (flow > 0.05 * peak) & (flow < 0.2 * peak)
    assert (got[flow_axis][core] > 0.2 * scale).all()
    assert (got[flow_axis][flank] < -0.1 * scale).all()


# ------------------------------------------------------------------------------------------------
# buoyancy and smoke weight

def _column_run(device, params, smoke_z, temp_z, gravity, dt=0.01):
    """One step of a box, open in x and y, walls in z, at rest, whose smoke and temperature vary
    only along z (perpendicular to gravity, which lies in the x-y plane): the buoyancy force points
    along gravity and varies only across it, so it has no divergence and the projection keeps it.
    Returns the (u, v, w) after the step."""
    nz = len(smoke_z)
    g = FluidGrid((4, 4, nz), 0.01, boundary={"z_min": "wall", "z_max": "wall"})
    s = FluidSolver(g, params, gravity=gravity, ambient_temperature=T_AMB, device=device)
    s.density.assign(_f32(np.broadcast_to(np.asarray(smoke_z), g.shape)))
    s.temperature.assign(_f32(np.broadcast_to(np.asarray(temp_z), g.shape)))
    s.step(dt)
    return [a.numpy().astype(np.float64) for a in (s.u, s.v, s.w)]


GRAVITY = (4.0, -9.0, 0.0)  # [m/s^2], not along an axis: both components must carry the force


def test_smoke_weight_size(device):
    """Smoke weight: cold smoke-laden gas accelerates along gravity at g * buoyancy_smoke * smoke /
    air_density (the FluidParams formula), here 0.8 * 9.85 * 0.3 / 1.1 = 2.1 m/s^2.

    A smoke layer (two cells thick in z) lies in ambient-temperature air at rest; after one step of
    dt the gas in it moves along g at dt times that acceleration, the clear air stays at rest.

    Catches: the smoke weight dropped or its sign flipped (the smoke would rise), buoyancy_smoke or
    air_density lost from the factor, or the smoke weight tied to the thermal coefficient."""
    dt, smoke, rho, scale = 0.01, 0.3, 1.1, 0.8
    p = dataclasses.replace(QUIET, buoyancy_smoke=scale, buoyancy_thermal=1.0, air_density=rho)
    smoke_z = np.zeros(8)
    smoke_z[2:4] = smoke
    u, v, w = _column_run(device, p, smoke_z, np.full(8, T_AMB), GRAVITY, dt)
    accel = np.outer(GRAVITY, smoke_z) * scale / rho  # [m/s^2] per z cell
    np.testing.assert_allclose(u, np.broadcast_to(dt * accel[0], u.shape), rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(v, np.broadcast_to(dt * accel[1], v.shape), rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(w, 0.0, atol=1e-7)
    # along gravity, with the size stated above
    down = np.asarray(GRAVITY) / np.linalg.norm(GRAVITY)
    speed = u[0, 0, 2] * down[0] + v[0, 0, 2] * down[1]
    assert speed == pytest.approx(dt * np.linalg.norm(GRAVITY) * scale * smoke / rho, rel=1e-4)


def test_thermal_buoyancy_size(device):
    """Thermal buoyancy: hot gas accelerates against gravity at |g| * buoyancy_thermal * (T - T_amb)
    / T_amb (the ideal-gas FluidParams formula), here 0.7 * 9.85 * 300 / 293.15.

    A hot layer (two cells thick in z, 300 K above ambient) in smoke-free air at rest, no cooling;
    after one step of dt its gas moves against g at dt times that acceleration, the ambient air stays
    at rest.

    Catches: buoyancy_thermal dropped from the factor, the division by T_amb changed (e.g. by T), or
    the sign flipped (the existing direction test catches the sign too)."""
    dt, rise, scale = 0.01, 300.0, 0.7
    p = dataclasses.replace(QUIET, buoyancy_thermal=scale, buoyancy_smoke=1.0)
    temp_z = np.full(8, T_AMB)
    temp_z[5:7] += rise
    u, v, w = _column_run(device, p, np.zeros(8), temp_z, GRAVITY, dt)
    accel = -np.outer(GRAVITY, temp_z - T_AMB) * scale / T_AMB
    np.testing.assert_allclose(u, np.broadcast_to(dt * accel[0], u.shape), rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(v, np.broadcast_to(dt * accel[1], v.shape), rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(w, 0.0, atol=1e-7)
    up = -np.asarray(GRAVITY) / np.linalg.norm(GRAVITY)
    assert u[0, 0, 5] * up[0] + v[0, 0, 5] * up[1] == pytest.approx(
        dt * np.linalg.norm(GRAVITY) * scale * rise / T_AMB, rel=1e-4)


# ------------------------------------------------------------------------------------------------
# cooling and dissipation (scalars at rest: the advection is exact, only the term acts)

def _at_rest(device, params, temperature=T_AMB, smoke=0.0, flame=0.0, velocity=(0.0, 0.0, 0.0), dt=0.01):
    g = FluidGrid((8, 8, 8), 0.01)
    s = FluidSolver(g, params, gravity=(0.0, -9.81, 0.0), ambient_temperature=T_AMB, device=device)
    s.temperature.fill_(float(temperature))
    s.density.fill_(float(smoke))
    s.flame.fill_(float(flame))
    for arr, c in zip((s.u, s.v, s.w), velocity):
        arr.fill_(float(c))
    s.step(dt)
    return s


def _radiative_reference(t0, coeff, dt, steps=2000):
    """dT/dt = -coeff (T^4 - T_amb^4), integrated with RK4 in float64 (the exact solution)."""
    f = lambda t: -coeff * (t ** 4 - T_AMB ** 4)  # noqa: E731
    t, h = float(t0), dt / steps
    for _ in range(steps):
        k1 = f(t)
        k2 = f(t + 0.5 * h * k1)
        k3 = f(t + 0.5 * h * k2)
        k4 = f(t + h * k3)
        t += h * (k1 + 2 * k2 + 2 * k3 + k4) / 6
    return t


def test_radiative_cooling_rate(device):
    """Optically thin radiative cooling dT/dt = -4 kappa sigma (T^4 - T_amb^4) / (air_density *
    specific_heat) (FluidParams.radiative_absorption), its size.

    Uniform gas at 700 K at rest, everything else off, kappa = 10 /m: the cooling over one short
    step (about 0.44 K) must match the exact solution of that ODE to 0.5 % of the drop (any
    first-order step of it is within 0.15 % here; the T_amb^4 term alone is 3 %). With a huge step
    the gas must stay between ambient and its start (the step is stable, never below ambient).

    Catches: the radiative term dropped, its sign flipped (the gas would heat), its factor wrong
    (the 4, sigma, kappa or rho c_p lost or doubled) or T_amb^4 dropped."""
    t0, kappa, dt = 700.0, 10.0, 1.0e-3
    p = dataclasses.replace(QUIET, radiative_absorption=kappa)
    s = _at_rest(device, p, temperature=t0, dt=dt)
    got = s.temperature.numpy().astype(np.float64)
    coeff = 4.0 * kappa * SIGMA / (p.air_density * p.specific_heat)
    drop = t0 - _radiative_reference(t0, coeff, dt)
    assert drop > 0.4  # [K], over 6000 float32 steps (6e-5 K) of 700 K
    np.testing.assert_allclose(t0 - got, drop, rtol=5e-3)
    # stable at any step: never below ambient, never above the start
    big = _at_rest(device, p, temperature=t0, dt=50.0).temperature.numpy()
    assert np.isfinite(big).all() and (big >= T_AMB - 1e-3).all() and (big < t0).all()


def test_newtonian_cooling_rate(device):
    """Newtonian cooling dT/dt = -cooling_rate (T - T_amb): uniform gas at 900 K at rest, everything
    else off, one step: T = T_amb + (T0 - T_amb) exp(-cooling_rate dt).

    Catches: the cooling dropped, its sign flipped, or its rate wrong (dt or cooling_rate lost or
    doubled)."""
    t0, rate, dt = 900.0, 3.0, 0.05
    s = _at_rest(device, dataclasses.replace(QUIET, cooling_rate=rate), temperature=t0, dt=dt)
    np.testing.assert_allclose(s.temperature.numpy() - T_AMB, (t0 - T_AMB) * np.exp(-rate * dt), rtol=1e-4)


def test_smoke_dissipation_rate(device):
    """Smoke decay at smoke_dissipation [1/s]: uniform smoke at rest, one step: s0 exp(-rate dt).

    Catches: the decay dropped, its sign flipped (smoke growing), or its rate wrong."""
    s0, rate, dt = 0.2, 4.0, 0.05
    s = _at_rest(device, dataclasses.replace(QUIET, smoke_dissipation=rate), smoke=s0, dt=dt)
    np.testing.assert_allclose(s.density.numpy(), s0 * np.exp(-rate * dt), rtol=1e-5)


def test_flame_dissipation_rate(device):
    """Flame decay at flame_dissipation [1/s] once the reaction stops: a uniform flame field without
    fuel at rest, one step: l0 exp(-rate dt).

    Catches: the decay dropped, its sign flipped, or its rate wrong."""
    l0, rate, dt = 0.8, 30.0, 0.01
    s = _at_rest(device, dataclasses.replace(QUIET, flame_dissipation=rate), flame=l0, dt=dt)
    np.testing.assert_allclose(s.flame.numpy(), l0 * np.exp(-rate * dt), rtol=1e-5)


def test_velocity_dissipation_rate(device):
    """Velocity damping at velocity_dissipation [1/s]: a uniform flow in an open box (its advection
    is exact and the projection leaves it alone), one step: u0 exp(-rate dt) per component.

    Catches: the damping dropped, its sign flipped (flow growing), or its rate wrong."""
    vel, rate, dt = (0.3, -0.2, 0.1), 5.0, 0.02
    s = _at_rest(device, dataclasses.replace(QUIET, velocity_dissipation=rate), velocity=vel, dt=dt)
    # faces whose departure point lies beyond an open face tangential to them take the far field's
    # air at rest (0 m/s); here that is the first layer of v and w faces on the inflow side x_min
    shift = np.asarray(vel) * dt / 0.01  # [cells] per step
    for c, (arr, v0) in enumerate(zip((s.u, s.v, s.w), vel)):
        shape = arr.shape
        pos = np.stack(np.meshgrid(*[np.arange(n, dtype=float) for n in shape], indexing="ij"), axis=-1)
        pos += np.array([0.5, 0.5, 0.5]) - 0.5 * np.eye(3)[c]
        dep = pos - shift
        far = np.zeros(shape, bool)
        for a in range(3):
            if a != c:
                far |= (dep[..., a] < 0.0) | (dep[..., a] > 8.0)
        assert far.sum() == (0 if c == 0 else 8 * 9)  # the v and w faces of the layer i = 0
        np.testing.assert_allclose(arr.numpy(), np.where(far, 0.0, v0 * np.exp(-rate * dt)), rtol=1e-5, atol=1e-7)


# ------------------------------------------------------------------------------------------------
# MacCormack velocity advection: the limiter

def _step_and_peak(shape):
    """u: a step from 0.6 to 1.2 m/s across y; v: a uniform 0.5 m/s along y; w: a two-face peak of
    1 m/s across y. Each component is uniform along its own axis (no divergence), so the velocity
    carries u and w half a cell along y per step of 0.01 s on 1 cm cells. u is fast enough
    everywhere, and slow enough, that the inflow through x_min reaches exactly the first layer of
    v and w faces, uniformly (it adds no divergence)."""
    fs = _face_shapes(shape)
    u = np.full(fs[0], 0.6, np.float32)
    u[:, 8:, :] = 1.2
    v = np.full(fs[1], 0.5, np.float32)
    w = np.zeros(fs[2], np.float32)
    w[:, 5:7, :] = 1.0
    return u, v, w


@pytest.mark.parametrize("path", ["advect_velocity", "solver"])
def test_maccormack_velocity_limiter(device, path):
    """MacCormack velocity advection with the clamping limiter (Selle et al. 2008) makes no new
    extrema: a velocity step and a narrow velocity peak carried half a cell per step must stay,
    face by face, within the range of the two original values of their stencil along the flow
    (hence within the original field's range), over three steps. The unlimited MacCormack correction
    overshoots here (-0.125 of the jump beside a step at CFL 0.5), so the bounds are not vacuous,
    and the result differs from the semi-Lagrangian one (the correction is active).

    Through ``advect_velocity`` and through ``FluidSolver.step`` with velocity_advection =
    "maccormack" (every other term off; the flow has no divergence, so the projection keeps it).

    The box is open, and the far field's air at rest flows in through x_min and z_min (u and w
    carry the velocity along x and z by up to 1.2 cells a step); the check covers the faces that
    inflow cannot reach in three steps (i and k from 6).

    Catches: the clamp of the velocity's MacCormack correction removed or widened."""
    shape, dx, dt = (14, 16, 11), 0.01, 0.01
    g = FluidGrid(shape, dx)
    u0, v0, w0 = _step_and_peak(shape)
    crop = (slice(6, 10), slice(None), slice(6, 10))

    def advect(scheme, steps):
        if path == "advect_velocity":
            vel = tuple(wp.array(a, device=device) for a in (u0, v0, w0))
            out = [vel]
            for _ in range(steps):
                out.append(advect_velocity(*out[-1], dt, g, scheme))
            return [tuple(a.numpy() for a in o) for o in out]
        s = FluidSolver(g, dataclasses.replace(QUIET, velocity_advection=scheme), ambient_temperature=T_AMB,
                        device=device)
        # without the peak: its inflow through z_min would bring air at rest into v unevenly along
        # y, a divergence that the projection answers everywhere
        for arr, a in zip((s.u, s.v, s.w), (u0, v0, 0.0 * w0)):
            arr.assign(a)
        out = [(u0, v0, 0.0 * w0)]
        for _ in range(steps):
            s.step(dt)
            out.append(tuple(a.numpy().copy() for a in (s.u, s.v, s.w)))
        return out

    # through the solver one step: from the second on, the still air that entered through x_min
    # (slower where u is slower) is a divergence that the projection answers everywhere, ~1e-2 m/s
    # after three steps, a 3-D flow whose bounds are no longer those of a stencil along y
    mc = [tuple(a[crop] for a in o) for o in advect("maccormack", 3 if path == "advect_velocity" else 1)]
    tol = 1e-5
    for before, after in zip(mc[:-1], mc[1:]):
        for c in ((0, 2) if path == "advect_velocity" else (0,)):
            b, a = before[c], after[c]
            # the stencil along y of a departure point half a cell upstream: faces j - 1 and j
            lo = np.minimum(b[:, :-1, :], b[:, 1:, :])
            hi = np.maximum(b[:, :-1, :], b[:, 1:, :])
            assert (a[:, 1:, :] >= lo - tol).all() and (a[:, 1:, :] <= hi + tol).all()
        np.testing.assert_allclose(after[1], 0.5, rtol=1e-5)
    for c, (lo, hi) in ((0, (0.6, 1.2)), (2, (0.0, 1.0)))[:2 if path == "advect_velocity" else 1]:
        assert mc[-1][c].min() >= lo - tol and mc[-1][c].max() <= hi + tol
    sl = [tuple(a[crop] for a in o) for o in advect("semi_lagrangian", 1)]
    assert np.abs(mc[1][0] - sl[1][0]).max() > 0.05  # the correction is active at the step
