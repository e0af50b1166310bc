"""The gas burner (fluid.sources): its cells' shares sum to 1 and follow its shape, perpendicular to
gravity whichever way gravity points; every substep injects heat_release_rate / heat_of_combustion
* dt of fuel, to round-off, also from a disc smaller than a cell; the pilot holds its cells hot."""
import numpy as np
import pytest
import warp as wp

from fluid import FluidGrid, FluidParams
from fluid.solver import FluidSolver
from fluid.sources import BURNER_SHAPES, burner_weights, disc_basis


def closed_grid(n=12, dx=0.01, origin=(-0.06, 0.0, -0.06)):
    return FluidGrid(shape=(n, n, n), dx=dx, origin=origin, boundary={f: "wall" for f in
                     ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")})


def fuel_mass(solver):
    return float(solver.fuel.numpy().astype(np.float64).sum()) * solver.grid.cell_volume


def test_box_shares_are_the_exact_overlap_volumes():
    g = closed_grid()
    # a box from x = -0.015 to 0.005 (cells 4.5 .. 6.5), y 0.0 .. 0.004 (0 .. 0.4), z -0.01 .. 0.01
    lo, w = burner_weights(g, "box", (-0.005, 0.002, 0.0), (0.02, 0.004, 0.02))
    assert tuple(lo) == (4, 0, 5) and w.shape == (3, 1, 2)
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(w[:, 0, 0], np.array([0.5, 1.0, 0.5]) / 2.0 / 2.0)


@pytest.mark.parametrize("gravity, axis", [((9.81, 0.0, 0.0), 0), ((0.0, -9.81, 0.0), 1), ((0.0, 0.0, -3.0), 2)])
def test_a_disc_lies_perpendicular_to_gravity_whichever_way_it_points(gravity, axis):
    g = FluidGrid(shape=(24, 24, 24), dx=0.005, origin=(-0.06, -0.06, -0.06))
    up = -np.asarray(gravity) / np.linalg.norm(gravity)
    center = np.zeros(3)
    lo, w = burner_weights(g, "disc", center, 0.06, None, up)
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    # one cell thick along gravity, on the side gravity does not point to
    assert w.shape[axis] == 1
    layer = lo[axis]
    assert layer == (12 if up[axis] > 0 else 11)
    # a disc of 12 cells across in the other two directions, round: equal spread in both
    others = [a for a in range(3) if a != axis]
    assert [w.shape[a] for a in others] == [12, 12]
    c = (np.argwhere(w > 0) + lo + 0.5) * g.dx + g.lower
    ww = w[w > 0]
    var = [float(np.sum(ww * c[:, a] ** 2)) for a in others]
    assert var[0] == pytest.approx(var[1], rel=1e-3)
    assert var[0] == pytest.approx(0.03 ** 2 / 4, rel=0.03)  # a uniform disc: <x^2> = R^2 / 4
    assert abs(float(np.sum(ww * c[:, others[0]]))) < 1e-6  # centred


def test_a_disc_under_tilted_gravity_spans_the_plane_across_it():
    up = np.asarray([1.0, 1.0, 0.5]) / 1.5
    e1, e2 = disc_basis(up)
    assert abs(e1 @ up) < 1e-12 and abs(e2 @ up) < 1e-12 and abs(e1 @ e2) < 1e-12
    g = FluidGrid(shape=(24, 24, 24), dx=0.005, origin=(-0.06, -0.06, -0.06))
    lo, w = burner_weights(g, "disc", (0.0, 0.0, 0.0), 0.05, 0.002, up)
    c = (np.argwhere(w > 0) + lo + 0.5) * g.dx + g.lower
    ww = w[w > 0]
    # the shares' spread along up is a cell's, across it the disc's
    along = float(np.sum(ww * (c @ up) ** 2))
    across = float(np.sum(ww * (c @ e1) ** 2))
    assert across == pytest.approx(0.025 ** 2 / 4, rel=0.1)
    assert along < 0.1 * across


def test_a_burner_outside_the_domain_or_of_unknown_shape_is_refused():
    g = closed_grid()
    with pytest.raises(ValueError, match="outside the domain"):
        burner_weights(g, "disc", (0.0, -0.001, 0.0), 0.02, None, (0.0, 1.0, 0.0))  # below the floor
    with pytest.raises(ValueError, match="not one of"):
        burner_weights(g, "cone", (0.0, 0.0, 0.0), 0.02, None, (0.0, 1.0, 0.0))
    assert BURNER_SHAPES == ("disc", "box")


@pytest.mark.parametrize("shape, extent", [("disc", 0.03), ("disc", 0.004), ("box", (0.02, 0.01, 0.03))])
def test_the_burner_injects_q_over_the_heat_of_combustion_to_round_off(device, shape, extent):
    """No burning (burn_rate 0), walls all round: the fuel in the box after n substeps is
    Q / dH * n dt to float32 round-off, for a disc much smaller than a cell too."""
    g = closed_grid()
    solver = FluidSolver(g, FluidParams(burn_rate=0.0), gravity=(0.0, -9.81, 0.0), device=device)
    center = (0.0, 0.0, 0.0) if shape == "disc" else (0.001, 0.02, -0.002)
    b = solver.burner(shape, center, extent, heat_release_rate=750.0)
    assert b.mass_rate == 750.0 / solver.params.heat_of_combustion
    dt, n = 0.004, 10
    b.switch(True, False)
    for _ in range(n):
        b.inject(dt)
        solver.step(dt)
    m = fuel_mass(solver)
    assert m == pytest.approx(b.mass_rate * n * dt, rel=2e-6)
    b.switch(False, False)  # closed: nothing more comes in
    b.inject(dt)
    solver.step(dt)
    assert fuel_mass(solver) == pytest.approx(m, rel=2e-6)


def test_fuel_enters_at_its_temperature_and_the_pilot_holds_the_cells_hot():
    g = closed_grid()
    solver = FluidSolver(g, FluidParams(), gravity=(0.0, -9.81, 0.0), ambient_temperature=300.0)
    b = solver.burner("box", (0.005, 0.005, 0.005), (0.01, 0.01, 0.01), heat_release_rate=1.0e5, fuel_temperature=400.0)
    assert b.pilot_temperature == solver.params.ignition_temperature + 100.0 and b.cells == 1
    i, j, k = b.lo
    b.switch(True, False)
    b.inject(0.01)  # 1e5 W / 1.5e7 J/kg * 0.01 s = 6.7e-5 kg in 1e-6 m^3: 66.7 kg/m^3 against 1.2 of air
    add = 1.0e5 / 1.5e7 * 0.01 / g.cell_volume
    t = solver.temperature.numpy()[i, j, k]
    assert t == pytest.approx(300.0 + 100.0 * add / (add + 1.2), rel=1e-5)
    b.switch(False, True)
    b.inject(0.01)
    temp = solver.temperature.numpy()
    assert temp[i, j, k] == pytest.approx(700.0)
    assert b.pilot_heat.numpy()[0] == pytest.approx((700.0 - t) * 1.2 * 1005.0 * g.cell_volume, rel=1e-5)
    assert np.count_nonzero(temp != 300.0) == 1  # the burner's cell only
