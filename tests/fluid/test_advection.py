"""Advection: constant fields are exact, MacCormack keeps a Gaussian, open faces let ambient in."""
import numpy as np
import pytest
import warp as wp

from fluid import FluidGrid
from fluid import sampling as K
from fluid.solver import advect_scalar, advect_velocity, project

FACES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")


def _uniform(shape, vel, device):
    nx, ny, nz = shape
    return (wp.full((nx + 1, ny, nz), vel[0], dtype=float, device=device),
            wp.full((nx, ny + 1, nz), vel[1], dtype=float, device=device),
            wp.full((nx, ny, nz + 1), vel[2], dtype=float, device=device))


@pytest.mark.parametrize("scheme", ["semi_lagrangian", "maccormack"])
def test_constant_field_is_exact(device, scheme):
    """A swirling, projected flow in a closed box with an obstacle moves a constant field not at all."""
    n = 10
    g = FluidGrid((n, n, n), 0.02, boundary={f: "wall" for f in FACES})
    rng = np.random.default_rng(3)
    shapes = ((n + 1, n, n), (n, n + 1, n), (n, n, n + 1))
    vel = [wp.array(2.0 * rng.standard_normal(s).astype(np.float32), device=device) for s in shapes]
    solid = np.zeros((n, n, n), np.float32)
    solid[4:6, 4:7, 3:6] = 1.0
    solid_w = wp.array(solid, device=device)
    u, v, w, _, _ = project(*vel, 0.01, g, solid=solid_w)
    f = wp.full((n, n, n), 350.0, dtype=float, device=device)
    for _ in range(5):
        f = advect_scalar(f, u, v, w, 0.01, g, scheme, solid=solid_w, ambient=293.15)
    np.testing.assert_allclose(f.numpy(), 350.0, rtol=1e-6)
    # and the velocity self-advection keeps a uniform flow uniform
    uu = _uniform((n, n, n), (0.4, -0.3, 0.2), device)
    a, b, c = advect_velocity(*uu, 0.01, g, scheme)
    np.testing.assert_allclose(a.numpy(), 0.4, rtol=1e-6)
    np.testing.assert_allclose(b.numpy(), -0.3, rtol=1e-6)
    np.testing.assert_allclose(c.numpy(), 0.2, rtol=1e-6)


def test_gaussian_peak_maccormack_vs_semi_lagrangian(device):
    """A Gaussian (sigma = 3.5 cells) carried 12 cells diagonally by a uniform flow at CFL 0.4."""
    shape = (40, 20, 20)
    dx = 0.01
    g = FluidGrid(shape, dx)
    c = g.cell_centers()
    sigma = 0.035
    vel = np.array([0.8, 0.3, -0.2])
    x0 = np.array([0.10, 0.07, 0.123])
    dt, steps = 0.005, 30

    def gauss(centre):
        return np.exp(-((c - centre) ** 2).sum(-1) / (2 * sigma ** 2)).astype(np.float32)

    exact = gauss(x0 + vel * dt * steps)
    u, v, w = _uniform(shape, vel, device)
    peaks, errors = {}, {}
    for scheme in ("semi_lagrangian", "maccormack"):
        f = wp.array(gauss(x0), device=device)
        for _ in range(steps):
            f = advect_scalar(f, u, v, w, dt, g, scheme)
        a = f.numpy()
        assert np.unravel_index(a.argmax(), a.shape) == np.unravel_index(exact.argmax(), a.shape)
        assert a.min() >= 0.0  # the limiter keeps the field within its range
        peaks[scheme] = a.max() / exact.max()
        errors[scheme] = np.abs(a - exact).max()
    assert peaks["maccormack"] > 0.95  # within a few percent
    assert peaks["maccormack"] <= 1.0 + 1e-6
    assert peaks["semi_lagrangian"] < 0.85  # first order smears the peak
    assert errors["maccormack"] < 0.5 * errors["semi_lagrangian"]


def test_open_face_brings_ambient_air(device):
    """Flow entering through the open x_min face carries the ambient value; a wall face does not."""
    shape = (12, 6, 6)
    g = FluidGrid(shape, 0.01, boundary={"x_max": "wall"})
    u, v, w = _uniform(shape, (1.0, 0.0, 0.0), device)
    f = wp.full(shape, 500.0, dtype=float, device=device)
    for _ in range(3):  # CFL 1: three cells of inflow, an exact shift
        f = advect_scalar(f, u, v, w, 0.01, g, "semi_lagrangian", ambient=293.15)
    a = f.numpy()
    np.testing.assert_allclose(a[:3], 293.15, rtol=1e-6)
    np.testing.assert_allclose(a[3:], 500.0, rtol=1e-6)
    assert np.all(np.diff(a[:, 3, 3]) >= -1e-4)  # a monotone front


def test_backtrace_does_not_sample_solids(device):
    """A hot value hidden inside a solid block never reaches the gas behind it."""
    shape = (12, 6, 6)
    g = FluidGrid(shape, 0.01, boundary={f: "wall" for f in FACES})
    u, v, w = _uniform(shape, (0.5, 0.0, 0.0), device)
    solid = np.zeros(shape, np.float32)
    solid[4:6] = 1.0
    f0 = np.full(shape, 300.0, np.float32)
    f0[4:6] = 2000.0  # a value inside the solid, not gas
    f = wp.array(f0, device=device)
    solid_w = wp.array(solid, device=device)
    for _ in range(4):
        f = advect_scalar(f, u, v, w, 0.01, g, "maccormack", solid=solid_w, ambient=300.0)
    a = f.numpy()
    np.testing.assert_allclose(a[solid < 0.5], 300.0, rtol=1e-6)
    np.testing.assert_allclose(a[solid > 0.5], 2000.0)  # solid cells keep their value


@wp.kernel
def _first_samples(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                   comp: int, general: wp.array3d(dtype=wp.vec3), exact: wp.array3d(dtype=wp.vec3)):
    """Velocity at each cell centre (comp -1) or face of component comp: the general trilinear
    sample and the advection kernels' shortcut."""
    i, j, k = wp.tid()
    c = wp.vec3i(i, j, k)
    if comp < 0:
        general[i, j, k] = K.sample_velocity(u, v, w, wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5))
        exact[i, j, k] = K.cell_centre_velocity(u, v, w, i, j, k)
    else:
        p = wp.vec3(float(i), float(j), float(k)) + K.face_offset(comp)
        general[i, j, k] = K.sample_velocity(u, v, w, p)
        exact[i, j, k] = K.face_centre_velocity(u, v, w, c, comp)


def test_first_velocity_sample_shortcut_is_bitwise_the_trilinear_sample(device):
    # the trace's first sample at a cell centre (6 loads) or a face (9 loads) must be the very
    # value the clamped trilinear sample (24 loads) gives, boundary cells and faces included
    shape = (5, 4, 6)
    rng = np.random.default_rng(7)
    nx, ny, nz = shape
    u, v, w = (wp.array(rng.standard_normal(s).astype(np.float32), device=device)
               for s in ((nx + 1, ny, nz), (nx, ny + 1, nz), (nx, ny, nz + 1)))
    for comp, dims in ((-1, shape), (0, u.shape), (1, v.shape), (2, w.shape)):
        general = wp.zeros(dims, dtype=wp.vec3, device=device)
        exact = wp.zeros(dims, dtype=wp.vec3, device=device)
        wp.launch(_first_samples, dim=dims, inputs=[u, v, w, comp, general, exact], device=device)
        g, e = general.numpy(), exact.numpy()
        assert np.array_equal(g, e), f"comp {comp}: max diff {np.max(np.abs(g - e))}"
        # and it is the mean of the two faces for the own axis at a cell centre
        if comp < 0:
            un = u.numpy()
            assert np.allclose(e[..., 0], 0.5 * (un[:-1] + un[1:]), rtol=0, atol=1e-6)
