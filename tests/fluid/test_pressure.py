"""Tests of the MGPCG pressure solver (fluid/pressure/) against an independent numpy model of the
same matrix: dense solves, true residuals, closed-box compatibility, iteration bounds, warm start,
graph capture, symmetry of the preconditioner and an analytic Poisson solution."""

from collections import deque

import numpy as np
import pytest
import warp as wp

from fluid.pressure import BOUNDARY_FACES, PressureSolver

MIXED = {"x_min": "open", "x_max": "wall", "y_min": "wall", "y_max": "open", "z_min": "wall", "z_max": "wall"}
CLOSED = {f: "wall" for f in BOUNDARY_FACES}


# ------------------------------------------------------------------------------------------------
# numpy reference model of the matrix (written from the definition, independent of the kernels)
# ------------------------------------------------------------------------------------------------


def _neighbours(shape, c):
    """(neighbour index or None, face name) for the six faces of cell c."""
    out = []
    for ax in range(3):
        for d, side in ((-1, "min"), (1, "max")):
            p = list(c)
            p[ax] += d
            face = "xyz"[ax] + "_" + side
            out.append((tuple(p) if 0 <= p[ax] < shape[ax] else None, face))
    return out


def dense_matrix(shape, dx, boundary, solid):
    """Dense A over all cells (rows/columns of solid cells are zero)."""
    fluid = solid <= 0.5
    n = int(np.prod(shape))
    a = np.zeros((n, n))
    for c in np.ndindex(*shape):
        if not fluid[c]:
            continue
        ci = np.ravel_multi_index(c, shape)
        for nb, face in _neighbours(shape, c):
            if nb is None:
                if boundary[face] == "open":
                    a[ci, ci] += 1.0
            elif fluid[nb]:
                a[ci, ci] += 1.0
                a[ci, np.ravel_multi_index(nb, shape)] -= 1.0
    return a / dx**2


def apply_matrix(p, dx, boundary, solid):
    """A p, vectorized (float64), for grids too large for a dense matrix."""
    fluid = solid <= 0.5
    p = np.where(fluid, p.astype(np.float64), 0.0)
    out = np.zeros_like(p)
    for ax in range(3):
        for d, side in ((-1, "min"), (1, "max")):
            edge = [slice(None)] * 3
            edge[ax] = 0 if d < 0 else -1
            nb_p = np.roll(p, -d, axis=ax)
            nb_f = np.roll(fluid, -d, axis=ax).copy()
            nb_f[tuple(edge)] = False
            out += np.where(nb_f, p - nb_p, 0.0)
            if boundary["xyz"[ax] + "_" + side] == "open":
                face = np.zeros_like(fluid)
                face[tuple(edge)] = True
                out += np.where(face, p, 0.0)
    return np.where(fluid, out / dx**2, 0.0)


def fluid_connected_to_open(shape, boundary, solid):
    """True when every fluid cell is connected (through fluid faces) to one component that
    touches an open face, or, for a closed box, when the fluid forms a single component."""
    fluid = solid <= 0.5
    cells = list(zip(*np.nonzero(fluid)))
    start = cells[:1]
    if any(v == "open" for v in boundary.values()):
        start = [c for c in cells if any(nb is None and boundary[f] == "open" for nb, f in _neighbours(shape, c))]
    seen = set(start)
    queue = deque(start)
    while queue:
        c = queue.popleft()
        for nb, _ in _neighbours(shape, c):
            if nb is not None and fluid[nb] and nb not in seen:
                seen.add(nb)
                queue.append(nb)
    return len(seen) == len(cells)


def obstacle(shape):
    """A box obstacle and a few single solid cells, keeping the fluid connected."""
    solid = np.zeros(shape, np.float32)
    nx, ny, nz = shape
    solid[nx // 4 : nx // 2 + 1, ny // 3 : 2 * ny // 3, 1 : nz // 2 + 1] = 1.0
    solid[nx - 2, 1, nz - 1] = 1.0
    solid[1, ny - 2, 0] = 1.0
    return solid


def run_solve(shape, dx, boundary, solid, rhs, device, warm=None, **kw):
    ps = PressureSolver(shape, dx, boundary, device=device, **kw)
    p = wp.array(warm if warm is not None else np.zeros(shape, np.float32), dtype=float, device=device)
    ps.solve(wp.array(rhs, dtype=float, device=device), wp.array(solid, dtype=float, device=device), p)
    return ps, p.numpy()


# ------------------------------------------------------------------------------------------------
# tests
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(8, 8, 8), (7, 9, 5)])
def test_matches_dense_solve(device, shape):
    """With solids and mixed open/wall faces the solution equals a dense solve of the same matrix;
    solid cells hold p = 0."""
    rng = np.random.default_rng(1)
    dx = 0.05
    solid = obstacle(shape)
    assert fluid_connected_to_open(shape, MIXED, solid)
    rhs = rng.standard_normal(shape).astype(np.float32)
    ps, p = run_solve(shape, dx, MIXED, solid, rhs, device, tolerance=1e-6)

    fl = (solid <= 0.5).ravel()
    a = dense_matrix(shape, dx, MIXED, solid)[np.ix_(fl, fl)]
    ref = np.zeros(rhs.size)
    ref[fl] = np.linalg.solve(a, rhs.ravel()[fl].astype(np.float64))
    err = np.linalg.norm(p.ravel() - ref) / np.linalg.norm(ref)
    assert err < 1e-4, err
    assert np.all(p[solid > 0.5] == 0.0)
    assert ps.stats()["residual"] <= 1e-6


@pytest.mark.parametrize("boundary", [MIXED, CLOSED], ids=["mixed", "closed"])
def test_reported_residual_is_true_residual(device, boundary):
    """The reported residual is below the tolerance and equals ||b - A p|| / ||b|| recomputed in
    numpy (b the mean-free rhs in a closed box)."""
    rng = np.random.default_rng(2)
    shape, dx, tol = (9, 6, 7), 0.1, 1e-5
    solid = obstacle(shape)
    rhs = rng.standard_normal(shape).astype(np.float32) + 0.3
    ps, p = run_solve(shape, dx, boundary, solid, rhs, device, tolerance=tol)
    fluid = solid <= 0.5
    b = np.where(fluid, rhs.astype(np.float64), 0.0)
    if boundary is CLOSED:
        b = np.where(fluid, b - b[fluid].mean(), 0.0)
    true = np.linalg.norm(b - apply_matrix(p, dx, boundary, solid)) / np.linalg.norm(b)
    stats = ps.stats()
    assert 0 < stats["iterations"] <= 30
    assert stats["residual"] <= tol
    assert stats["residual"] == pytest.approx(true, rel=1e-3, abs=1e-9)


def test_closed_box_mean_free(device):
    """All walls: A is singular. The rhs (with a non-zero mean) is made compatible, the solve
    converges, the solution has zero mean and equals the minimum-norm (pseudo-inverse) solution."""
    rng = np.random.default_rng(3)
    shape, dx = (8, 7, 6), 0.1
    solid = obstacle(shape)
    assert fluid_connected_to_open(shape, CLOSED, solid)
    rhs = (rng.standard_normal(shape) + 2.0).astype(np.float32)
    ps, p = run_solve(shape, dx, CLOSED, solid, rhs, device, tolerance=1e-6)
    fl = (solid <= 0.5).ravel()
    stats = ps.stats()
    assert stats["residual"] <= 1e-6
    pf = p.ravel()[fl]
    assert abs(pf.mean()) <= 1e-6 * np.abs(pf).max()
    a = dense_matrix(shape, dx, CLOSED, solid)[np.ix_(fl, fl)]
    b = rhs.ravel()[fl].astype(np.float64)
    ref = np.linalg.pinv(a) @ (b - b.mean())
    assert np.linalg.norm(pf - ref) / np.linalg.norm(ref) < 1e-4


def test_64_cube_bounded_iterations(device):
    """64^3, random rhs, one open face, a solid sphere inside: reaches 1e-5 in a bounded number of
    iterations (MGPCG: about one decade per iteration; the count is printed)."""
    n = 64
    shape, dx, tol = (n, n, n), 1.0 / n, 1e-5
    rng = np.random.default_rng(4)
    centres = (np.stack(np.indices(shape), axis=-1) + 0.5) / n
    solid = (np.linalg.norm(centres - np.array([0.5, 0.4, 0.5]), axis=-1) < 0.2).astype(np.float32)
    boundary = dict(CLOSED, y_max="open")
    rhs = rng.standard_normal(shape).astype(np.float32)
    ps, p = run_solve(shape, dx, boundary, solid, rhs, device, tolerance=tol)
    stats = ps.stats()
    print(f"64^3 MGPCG: {stats['iterations']} iterations, residual {stats['residual']:.3e}")
    assert stats["iterations"] <= 40
    assert stats["residual"] <= tol
    b = np.where(solid <= 0.5, rhs.astype(np.float64), 0.0)
    true = np.linalg.norm(b - apply_matrix(p, dx, boundary, solid)) / np.linalg.norm(b)
    assert true <= tol * 1.001


def test_non_cubic_odd_levels(device):
    """A 24x40x24 grid (levels down to 2x3x2) and a 5x13x3 grid (down to 2x4x1) converge fast and
    correctly."""
    rng = np.random.default_rng(5)
    for shape, boundary in (((24, 40, 24), MIXED), ((5, 13, 3), dict(CLOSED, z_max="open"))):
        solid = obstacle(shape)
        rhs = rng.standard_normal(shape).astype(np.float32)
        ps, p = run_solve(shape, 0.02, boundary, solid, rhs, device, tolerance=1e-5)
        assert ps.levels[-1].shape == ((2, 3, 2) if shape == (24, 40, 24) else (2, 4, 1))
        b = np.where(solid <= 0.5, rhs.astype(np.float64), 0.0)
        true = np.linalg.norm(b - apply_matrix(p, 0.02, boundary, solid)) / np.linalg.norm(b)
        assert ps.stats()["iterations"] <= 20
        assert true <= 1.001e-5


def test_shift_decode_equals_division(device):
    """On power-of-two grids the stencil kernels decode flat indices with shifts and masks; the
    same solve with the division decode forced gives the same iterations and the same pressure
    (to rounding)."""
    from fluid.pressure import grid_shifts

    shape = (12, 16, 32)
    assert tuple(grid_shifts(shape)) == (5, 4, 4)
    assert tuple(grid_shifts((16, 12, 32))) == (-1, -1, -1)
    rng = np.random.default_rng(9)
    solid = obstacle(shape)
    rhs = rng.standard_normal(shape).astype(np.float32)
    fast, p_fast = run_solve(shape, 0.05, MIXED, solid, rhs, device)
    assert all(lev.shifts[0] >= 0 for lev in fast.levels)
    slow = PressureSolver(shape, 0.05, MIXED, device=device)
    for lev in slow.levels:
        lev.shifts = wp.vec3i(-1, -1, -1)
    p_slow = wp.zeros(shape, dtype=float, device=device)
    slow.solve(wp.array(rhs, dtype=float, device=device), wp.array(solid, dtype=float, device=device), p_slow)
    assert slow.stats()["iterations"] == fast.stats()["iterations"]
    # equal to rounding (float atomics of the block reductions add in no fixed order on CUDA);
    # a wrong decode would pick wrong neighbours and change the solution everywhere
    assert np.allclose(p_slow.numpy(), p_fast, rtol=0.0, atol=1e-5 * np.abs(p_fast).max())


def test_warm_start_from_solution(device):
    """Starting from the solution takes 0-1 iterations and keeps it; a nearby guess beats a cold
    start."""
    rng = np.random.default_rng(6)
    shape, dx = (12, 10, 8), 0.1
    solid = obstacle(shape)
    rhs = rng.standard_normal(shape).astype(np.float32)
    ps, p = run_solve(shape, dx, MIXED, solid, rhs, device)
    cold = ps.stats()["iterations"]
    ps2, p2 = run_solve(shape, dx, MIXED, solid, rhs, device, warm=p)
    assert ps2.stats()["iterations"] <= 1
    assert np.allclose(p2, p, rtol=0, atol=1e-5 * np.abs(p).max())
    near = (p * (1.0 + 1e-3 * rng.standard_normal(shape))).astype(np.float32)
    ps3, _ = run_solve(shape, dx, MIXED, solid, rhs, device, warm=near)
    assert ps3.stats()["iterations"] < cold


def test_walled_in_fluid_cell_left_out(device):
    """A fluid cell enclosed by solid on all six faces has an empty matrix row: it is left out
    (p = 0 there, its rhs ignored) and the rest is solved as if it were solid."""
    rng = np.random.default_rng(8)
    shape, dx = (7, 7, 7), 0.1
    solid = np.zeros(shape, np.float32)
    solid[2:5, 2:5, 2:5] = 1.0
    solid[3, 3, 3] = 0.0  # the pocket
    rhs = rng.standard_normal(shape).astype(np.float32)
    rhs[3, 3, 3] = 50.0
    ps, p = run_solve(shape, dx, MIXED, solid, rhs, device, tolerance=1e-6)
    assert p[3, 3, 3] == 0.0
    assert ps.stats()["residual"] <= 1e-6
    as_solid = solid.copy()
    as_solid[3, 3, 3] = 1.0
    _, p_ref = run_solve(shape, dx, MIXED, as_solid, rhs, device, tolerance=1e-6)
    np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-5 * np.abs(p_ref).max())


def test_zero_rhs(device):
    """A zero rhs returns at once: 0 iterations, residual 0, p = 0 whatever the warm start."""
    shape = (6, 5, 4)
    warm = np.full(shape, 3.0, np.float32)
    ps, p = run_solve(shape, 0.1, MIXED, obstacle(shape), np.zeros(shape, np.float32), device, warm=warm)
    assert ps.stats() == {"iterations": 0, "residual": 0.0}
    assert np.all(p == 0.0)


def test_graph_capture_equivalence(device):
    """A captured solve replays to the same answer as the direct call, and a replay after the rhs
    array's contents change solves the new problem (arrays are bound by reference)."""
    rng = np.random.default_rng(7)
    shape = (8, 8, 8)
    solid = wp.array(obstacle(shape), dtype=float, device=device)
    rhs = wp.array(rng.standard_normal(shape).astype(np.float32), dtype=float, device=device)
    ps = PressureSolver(shape, 0.1, MIXED, device=device)
    p_direct = wp.zeros(shape, dtype=float, device=device)
    ps.solve(rhs, solid, p_direct)
    direct = ps.stats()

    p_graph = wp.zeros(shape, dtype=float, device=device)
    with wp.ScopedCapture(device) as cap:
        ps.solve(rhs, solid, p_graph)
    wp.capture_launch(cap.graph)
    assert ps.stats()["iterations"] == direct["iterations"]
    assert ps.stats()["residual"] == pytest.approx(direct["residual"], rel=1e-3)
    np.testing.assert_allclose(p_graph.numpy(), p_direct.numpy(), rtol=0, atol=1e-6 * np.abs(p_direct.numpy()).max())

    rhs.assign(rng.standard_normal(shape).astype(np.float32))
    p_graph.zero_()
    wp.capture_launch(cap.graph)
    replay = p_graph.numpy()
    p_direct.zero_()
    ps.solve(rhs, solid, p_direct)
    assert ps.stats()["residual"] <= 1e-5
    np.testing.assert_allclose(replay, p_direct.numpy(), rtol=0, atol=1e-6 * np.abs(replay).max())


@pytest.mark.parametrize("boundary", [MIXED, CLOSED], ids=["mixed", "closed"])
def test_preconditioner_symmetric_positive(device, boundary):
    """The V-cycle is a symmetric positive definite operator on the fluid cells (required for
    CG), for an odd, non-cubic grid with solids and either boundary type."""
    shape = (5, 6, 4)
    solid = obstacle(shape)
    ps = PressureSolver(shape, 0.1, boundary, device=device)
    n = int(np.prod(shape))
    s = wp.array(solid, dtype=float, device=device)
    z = wp.zeros(shape, dtype=float, device=device)
    m = np.zeros((n, n))
    for i in range(n):
        e = np.zeros(n, np.float32)
        e[i] = 1.0
        ps.apply_preconditioner(wp.array(e.reshape(shape), dtype=float, device=device), z, s)
        m[:, i] = z.numpy().ravel()
    fl = (solid <= 0.5).ravel()
    mf = m[np.ix_(fl, fl)]
    assert np.all(m[~fl] == 0.0)
    assert np.abs(mf - mf.T).max() <= 1e-5 * np.abs(mf).max()
    assert np.linalg.eigvalsh(0.5 * (mf + mf.T)).min() > 0.0


@pytest.mark.parametrize("shape,sweeps", [((7, 6, 5), 2), ((8, 8, 8), 1), ((6, 9, 11), 3)])
def test_pre_smoothing_leaves_residual_on_red_cells_only(device, shape, sweeps):
    """The multigrid residual is computed on the red cells only ((i+j+k) even) and written 0 on
    the black ones, because the pre-smoothing ends with a black half sweep, after which a black
    cell's equation holds: the full residual b - A x recomputed here in float64 is rounding on the
    black cells, and the kernel's value on the red cells."""
    dx = 0.05
    solid = obstacle(shape)
    ps = PressureSolver(shape, dx, MIXED, device=device, smoothing_sweeps=sweeps, small_level_cells=0)
    ps._build_masks(wp.array(solid, dtype=float, device=device).flatten())
    lev = ps.levels[0]
    diag = lev.diag.numpy().reshape(shape).astype(np.float64)
    b = (np.random.default_rng(5).standard_normal(shape) * (diag > 0)).astype(np.float32)
    wp.copy(lev.b, wp.array(b.ravel(), dtype=float, device=device))
    ps._pre_smooth_restrict(0)
    x = lev.x.numpy().reshape(shape).astype(np.float64)
    tmp = lev.tmp.numpy().reshape(shape)
    pad = np.pad(x, 1)
    nsum = (pad[:-2, 1:-1, 1:-1] + pad[2:, 1:-1, 1:-1] + pad[1:-1, :-2, 1:-1] + pad[1:-1, 2:, 1:-1]
            + pad[1:-1, 1:-1, :-2] + pad[1:-1, 1:-1, 2:])
    full = np.where(diag > 0, b - (diag * x - nsum) / dx**2, 0.0)
    i, j, k = np.indices(shape)
    red = (i + j + k) % 2 == 0
    scale = np.abs(full[red]).max()
    assert scale > 0.1 * np.abs(b).max()  # the red residual is not small: the smoother left work for the coarse grid
    assert np.abs(full[~red]).max() <= 1e-5 * scale, "a black cell's equation does not hold after pre-smoothing"
    assert np.all(tmp[~red] == 0.0)
    assert np.allclose(tmp[red], full[red], rtol=0.0, atol=1e-5 * scale)


@pytest.mark.parametrize("shape,boundary,dx", [((32, 32, 32), MIXED, 1.0 / 11.0), ((37, 20, 29), CLOSED, 0.01),
                                               ((5, 6, 4), MIXED, 1.0 / 63.0)],
                         ids=["cube-mixed", "odd-closed", "coarsest-only"])
def test_small_levels_in_one_launch_equal_per_level_launches(device, shape, boundary, dx):
    """The V-cycle's small levels run as one block (multigrid.vcycle_small) give exactly
    the z of the per-level launches, and a solve the same iterations and pressure (cell sizes
    whose 1/h^2 rounds differently in float32 and float64 included)."""
    solid = obstacle(shape)
    rng = np.random.default_rng(5)
    r = rng.standard_normal(shape).astype(np.float32) * (solid <= 0.5)
    s = wp.array(solid, dtype=float, device=device)
    out = []
    for cells in (4096, 0):
        ps = PressureSolver(shape, dx, boundary, device=device, small_level_cells=cells)
        assert (ps.small_level is None) == (cells == 0)
        z = wp.zeros(shape, dtype=float, device=device)
        ps.apply_preconditioner(wp.array(r, dtype=float, device=device), z, s)
        # the V-cycle has no atomics: a second application must repeat the first bit for bit
        # (on a GPU a missing barrier in the one-block levels would show here as a race)
        z2 = wp.zeros(shape, dtype=float, device=device)
        ps.apply_preconditioner(wp.array(r, dtype=float, device=device), z2, s)
        np.testing.assert_array_equal(z.numpy(), z2.numpy())
        p = wp.zeros(shape, dtype=float, device=device)
        ps.solve(wp.array(r, dtype=float, device=device), s, p)
        out.append((z.numpy(), ps.stats()["iterations"], p.numpy()))
    assert np.abs(out[0][0]).max() > 0.0
    assert out[0][1] == out[1][1]
    if wp.get_device(device).is_cpu:  # the same arithmetic in the same order
        np.testing.assert_array_equal(out[0][0], out[1][0])
        np.testing.assert_array_equal(out[0][2], out[1][2])
    else:  # CUDA may contract a multiply-add differently where a function is inlined
        for a, b in ((out[0][0], out[1][0]), (out[0][2], out[1][2])):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-5 * np.abs(b).max())


@pytest.mark.parametrize("shape,boundary", [((32, 32, 32), MIXED), ((37, 20, 29), CLOSED), ((6, 9, 11), MIXED)],
                         ids=["cube-mixed", "odd-closed", "odd-small"])
def test_split_first_sweep_equals_the_fused_one(device, shape, boundary):
    """The first red-black sweep split in two launches (``first_red``, then a black half sweep;
    ``split_first_cells``) gives the z and the solve of the fused ``smooth_first``: the same values
    summed in the same order, so bit for bit on the CPU; every level launched on its own splits
    with 1 (the one-launch small levels, ``vcycle_small``, never do), none with 0, the finest
    alone with its cell count."""
    solid = obstacle(shape)
    rng = np.random.default_rng(7)
    r = rng.standard_normal(shape).astype(np.float32) * (solid <= 0.5)
    s = wp.array(solid, dtype=float, device=device)
    n = shape[0] * shape[1] * shape[2]
    out = []
    for cells in (0, 1, n):
        ps = PressureSolver(shape, 0.02, boundary, device=device, split_first_cells=cells)
        z = wp.zeros(shape, dtype=float, device=device)
        ps.apply_preconditioner(wp.array(r, dtype=float, device=device), z, s)
        p = wp.zeros(shape, dtype=float, device=device)
        ps.solve(wp.array(r, dtype=float, device=device), s, p)
        out.append((z.numpy(), ps.stats()["iterations"], p.numpy(), ps.stats()["residual"]))
    assert np.abs(out[0][0]).max() > 0.0 and out[0][3] < 1e-5
    # the first sweep overwrites whatever the level's x held (inactive cells get 0)
    firsts = []
    for cells in (0, 1):
        ps = PressureSolver(shape, 0.02, boundary, device=device, split_first_cells=cells)
        ps._build_masks(s.flatten())
        lev = ps.levels[0]
        wp.copy(lev.b, wp.array(r.ravel(), dtype=float, device=device))
        wp.copy(lev.x, wp.array(rng.standard_normal(n).astype(np.float32), dtype=float, device=device))
        ps._smooth_first(lev)
        firsts.append(lev.x.numpy())
    assert np.all(firsts[0][lev.diag.numpy() == 0] == 0.0)
    np.testing.assert_allclose(firsts[1], firsts[0], rtol=0, atol=1e-6 * np.abs(firsts[0]).max())
    for other in out[1:]:
        assert other[1] == out[0][1]
        if wp.get_device(device).is_cpu:
            np.testing.assert_array_equal(other[0], out[0][0])
            np.testing.assert_array_equal(other[2], out[0][2])
        else:  # CUDA may contract the multiply-add of the black value differently in the two kernels
            for a, b in ((other[0], out[0][0]), (other[2], out[0][2])):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-5 * np.abs(b).max())


def test_analytic_dirichlet_mode(device):
    """A p = -laplacian p with ghost pressure 0 one cell beyond an open face, i.e. p = 0 at
    x = -dx/2 and x = L + dx/2 (L' = L + dx). With open x faces and walls elsewhere,
    rhs = sin(pi (x + dx/2) / L') gives p = (L' / pi)^2 sin(pi (x + dx/2) / L') to second order
    in dx: checks the sign, the 1/dx^2 scale and where the Dirichlet value sits."""
    n, length = 32, 0.8
    dx = length / n
    shape = (n, 4, 3)
    boundary = dict(CLOSED, x_min="open", x_max="open")
    xs = (np.arange(n) + 1.0) * dx  # cell centre + dx/2
    lp = length + dx
    rhs = np.broadcast_to(np.sin(np.pi * xs / lp)[:, None, None], shape).astype(np.float32)
    _, p = run_solve(shape, dx, boundary, np.zeros(shape, np.float32), rhs, device, tolerance=1e-6)
    exact = (lp / np.pi) ** 2 * np.sin(np.pi * xs / lp)
    err = np.abs(p - exact[:, None, None]).max() / exact.max()
    leading = (np.pi * dx / lp) ** 2 / 12.0  # discrete vs continuous eigenvalue
    assert 0.5 * leading < err < 1.5 * leading


def test_invalid_parameters():
    """Bad constructor arguments are refused with a message naming the parameter."""
    good = dict(shape=(4, 4, 4), dx=0.1, boundary=MIXED)
    for bad, name in (
        ({"dx": 0.0}, "dx"),
        ({"shape": (4, 0, 4)}, "shape"),
        ({"tolerance": 0.0}, "tolerance"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"small_level_cells": -1}, "small_level_cells"),
        ({"split_first_cells": -1}, "split_first_cells"),
        ({"boundary": dict(MIXED, x_min="periodic")}, "x_min"),
        ({"boundary": {"x_min": "open"}}, "boundary"),
    ):
        with pytest.raises(ValueError, match=name):
            PressureSolver(**{**good, **bad})


def _taichi_problem(n):
    """The Poisson problem of the benchmark (sim/bench/poisson.py) (Taichi's MGPCG example): unit spacing, all faces open,
    rhs 5 prod_k cos(5 pi i_k / n), and its exact discrete solution in float64 (the 3-D sine
    transform diagonalises A)."""
    c = np.cos(5.0 * np.pi * np.arange(n) / n)
    b = (5.0 * c[:, None, None] * c[None, :, None] * c[None, None, :]).astype(np.float32)
    m = np.arange(1, n + 1)
    s = np.sin(np.pi * np.outer(m, m) / (n + 1))  # s[i, m], symmetric, s @ s = (n + 1) / 2 * I
    lam = 2.0 - 2.0 * np.cos(np.pi * m / (n + 1))

    def transform(a):
        return np.einsum("il,jm,kn,lmn->ijk", s, s, s, a, optimize=True)

    bh = transform(b.astype(np.float64)) * (2.0 / (n + 1)) ** 3
    exact = transform(bh / (lam[:, None, None] + lam[None, :, None] + lam[None, None, :]))
    return b, exact


@pytest.mark.parametrize("tol", [1e-6, 7e-7])
def test_reaches_tolerance_near_the_float32_floor(device, tol):
    """Near the float32 floor the solve still reaches its tolerance. On Taichi's Poisson problem at
    64^3 the correctly rounded exact solution float32(p*) has a relative residual of 7.4e-7 (a few
    ulp of |p| ~ 30 amplified by A); the former solver (recursive CG residual) stalled at 2.1e-6
    after 13 iterations. Residual replacement reaches 1e-6 in a few iterations, and the rounding
    polish goes below the residual of float32(p*) itself: 7e-7 is reached too."""
    n = 64
    b, exact = _taichi_problem(n)
    zeros = np.zeros(b.shape, np.float32)
    assert np.linalg.norm(b - apply_matrix(exact, 1.0, {f: "open" for f in BOUNDARY_FACES}, zeros)) \
        < 1e-12 * np.linalg.norm(b)
    a_open = {f: "open" for f in BOUNDARY_FACES}

    def rel(p):
        return np.linalg.norm(b - apply_matrix(p, 1.0, a_open, zeros)) / np.linalg.norm(b)

    rounded = rel(exact.astype(np.float32))
    assert 7e-7 < rounded < 8e-7  # the floor of plain rounding
    ps, p = run_solve(b.shape, 1.0, a_open, zeros, b, device, tolerance=tol, max_iterations=50)
    stats = ps.stats()
    true = rel(p)
    assert true <= tol and stats["residual"] == pytest.approx(true, rel=1e-3)
    assert stats["iterations"] <= 12
    # the error is at the rounding level, not a different (wrong) solution
    assert np.abs(p - exact).max() <= 1e-5 * np.abs(exact).max()
