"""Shapes: the sheet rule, primitive level sets, mesh files and their refusal (issue 4)."""
import math

import numpy as np
import pytest

from solid import MeshError, ShapeSpec, SolidBody, SolidMaterial, sheet_cell_size, sheet_cells_across


def _box_sdf(x, half):
    q = np.abs(x) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


@pytest.mark.parametrize("thickness,cell,expect", [(3e-4, 5e-4, 3), (1e-3, 2e-4, 5), (1e-4, 1e-3, 3)])
def test_sheet_rule(device, thickness, cell, expect):
    assert sheet_cells_across(thickness, cell) == expect
    assert math.isclose(sheet_cell_size(thickness, cell), thickness / expect)
    b = SolidBody(ShapeSpec(kind="sheet", size_x=0.002, size_y=0.0015, thickness=thickness), SolidMaterial(),
                  cell, device=device)
    assert b.dx <= cell and math.isclose(b.dx, thickness / expect, rel_tol=1e-12)
    inside = b.phi.numpy() < 0
    per_column = inside.sum(axis=2)
    assert per_column.max() == expect and per_column.min() == 0
    assert np.all(per_column[per_column > 0] >= 3)  # never thinner than min_cells_across cells
    # the whole sheet mass, areal density times area
    m = b.stats()["mass_initial"]
    assert abs(m - SolidMaterial().density * thickness * 0.002 * 0.0015) < 1e-5 * m


def test_sheet_rule_respects_min_cells_across(device):
    s = ShapeSpec(kind="sheet", size_x=0.001, size_y=0.001, thickness=2e-4, min_cells_across=5)
    b = SolidBody(s, SolidMaterial(), 1e-3, device=device)
    assert (b.phi.numpy() < 0).sum(axis=2).max() == 5


def test_primitives_volume_area_and_frames(device):
    dx = 2.5e-4
    cases = {
        "box": (ShapeSpec(kind="box", size=(0.002, 0.003, 0.0015)), 0.002 * 0.003 * 0.0015,
                2 * (0.002 * 0.003 + 0.003 * 0.0015 + 0.002 * 0.0015)),
        "sphere": (ShapeSpec(kind="sphere", radius=0.002), 4 / 3 * math.pi * 0.002 ** 3, 4 * math.pi * 0.002 ** 2),
        "cylinder": (ShapeSpec(kind="cylinder", radius=0.001, length=0.004), math.pi * 0.001 ** 2 * 0.004,
                     2 * math.pi * 0.001 * 0.004 + 2 * math.pi * 0.001 ** 2),
    }
    for name, (shape, vol, area) in cases.items():
        b = SolidBody(shape, SolidMaterial(), dx, device=device)
        s = b.stats()
        tol = 1e-5 if name == "box" else 0.03
        assert abs(s["volume"] - vol) < tol * vol, name
        tol = 1e-5 if name == "box" else 0.03
        assert abs(s["surface_area"] - area) < tol * area, (name, s["surface_area"], area)
        lo, hi = b.local_bounds()
        x = b.cell_centers()
        inside = b.phi.numpy() < 0
        assert np.all(x[inside] >= lo) and np.all(x[inside] <= hi)
    # a stick runs along +x from 0 to its length
    b = SolidBody(ShapeSpec(kind="match", length=0.01, width=0.001, head_radius=0.0), SolidMaterial(), dx,
                  device=device)
    x = b.cell_centers()[b.phi.numpy() < 0]
    assert abs(x[:, 0].min() - 0.5 * dx) < 1e-9 and abs(x[:, 0].max() - (0.01 - 0.5 * dx)) < 1e-9
    assert abs(x[:, 1].max() - (0.0005 - 0.5 * dx)) < 1e-9


def test_surface_mesh_of_a_sphere(device):
    b = SolidBody(ShapeSpec(kind="sphere", radius=0.002), SolidMaterial(), 2.5e-4, device=device)
    x = b.cell_centers()
    T = (300.0 + 1e5 * x[..., 0]).astype(np.float32)  # a linear temperature field
    b.temperature.assign(T)
    v, f, tv, cv = b.surface_mesh()
    assert v.shape[1] == 3 and f.shape[1] == 3 and len(tv) == len(v) and f.max() < len(v)
    r = np.linalg.norm(v, axis=1)
    assert np.abs(r - 0.002).max() < 0.1 * b.dx
    # temperature at the vertices: interpolated, first order where a vertex borders an empty cell
    assert np.abs(tv - (300.0 + 1e5 * v[:, 0])).max() < 0.55 * 1e5 * b.dx
    assert np.median(np.abs(tv - (300.0 + 1e5 * v[:, 0]))) < 0.1 * 1e5 * b.dx


def _closed_and_consistent(faces):
    """(every undirected edge in exactly two triangles, every directed edge in exactly one)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, undirected = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    _, directed = np.unique(e, axis=0, return_counts=True)
    return bool(np.all(undirected == 2)), bool(np.all(directed == 1))


def test_surface_mesh_is_closed_wound_outward_and_made_on_the_device(device):
    """Warp's marching cubes on the body's device: a closed, consistently wound mesh (positive
    signed volume, close to the solid's), the same whether the fields come as Warp or numpy arrays,
    and a field with a crossing in every cell (ambiguous cases) closes too."""
    import warp as wp

    from coupling.coupler import signed_volume
    from solid.mesh import surface_mesh

    # the stick's 4 cells across lose their edges' corners to the marching cubes (about 4 %)
    for shape, vol, rel in ((ShapeSpec(kind="sphere", radius=0.002), 4 / 3 * math.pi * 0.002 ** 3, 0.02),
                            (ShapeSpec(kind="match", length=0.01, width=0.001, head_radius=0.0), 0.01 * 0.001 ** 2,
                             0.05)):
        b = SolidBody(shape, SolidMaterial(), 2.5e-4, device=device)
        v, f, tv, cv = b.surface_mesh()
        assert isinstance(v, np.ndarray) and v.dtype == np.float64 and f.dtype == np.int64
        assert _closed_and_consistent(f) == (True, True)
        assert signed_volume(v, f) == pytest.approx(vol, rel=rel)
        v2, f2, _, _ = surface_mesh(b.phi.numpy(), b.temperature.numpy(), b.origin, b.dx, b.ambient_temperature,
                                    char=b.char.numpy(), device=device)
        assert np.array_equal(f, f2) and np.allclose(v, v2, rtol=0, atol=1e-12)
        if shape.kind == "match":
            # the grid alignment (node (i, j, k) at origin + (ijk + 0.5) dx): the stick's end faces,
            # halfway between two cell centres, lie exactly at x = 0 and x = length
            assert v[:, 0].min() == pytest.approx(0.0, abs=1e-3 * b.dx)  # float32 phi
            assert v[:, 0].max() == pytest.approx(0.01, abs=1e-3 * b.dx)
    rng = np.random.default_rng(0)
    noisy = rng.standard_normal((16, 16, 16)).astype(np.float32)
    noisy[[0, -1]], noisy[:, [0, -1]], noisy[:, :, [0, -1]] = 1.0, 1.0, 1.0
    d_noisy = wp.array(noisy, dtype=float, device=device)
    v, f, t, c = surface_mesh(d_noisy, wp.full(noisy.shape, 400.0, dtype=float, device=device), np.zeros(3), 1e-3,
                              293.15)
    assert len(f) > 1000 and _closed_and_consistent(f) == (True, True) and np.allclose(t, 400.0)


def _write(mesh, path):
    mesh.save(str(path))
    return str(path)


@pytest.mark.parametrize("ext", ["obj", "stl", "ply"])
def test_mesh_file_signed_distance(device, tmp_path, ext):
    import pyvista as pv

    half = np.array([0.0015, 0.001, 0.00125])
    cube = pv.Cube(x_length=2 * half[0], y_length=2 * half[1], z_length=2 * half[2]).triangulate()
    path = _write(cube, tmp_path / f"cube.{ext}")
    b = SolidBody(ShapeSpec(kind="mesh", path=path), SolidMaterial(), 2.5e-4, device=device)
    lo, hi = b.local_bounds()
    assert np.allclose(lo, -half) and np.allclose(hi, half)
    x = b.cell_centers()
    phi = b.phi.numpy()
    exact = _box_sdf(x, half)
    assert np.array_equal(phi < 0, exact < 0)
    assert np.abs(phi - exact).max() < 1e-3 * b.dx + 1e-9
    # the mesh in millimetres with mesh_scale
    mm = cube.scale(1000.0, inplace=False)
    path = _write(mm, tmp_path / f"cube_mm.{ext}")
    b2 = SolidBody(ShapeSpec(kind="mesh", path=path, mesh_scale=1e-3), SolidMaterial(), 2.5e-4, device=device)
    assert np.abs(b2.phi.numpy() - phi).max() < 1e-3 * b.dx + 1e-9


def test_mesh_sphere_distance(device, tmp_path):
    import pyvista as pv

    path = _write(pv.Sphere(radius=0.002, theta_resolution=48, phi_resolution=48), tmp_path / "sphere.ply")
    b = SolidBody(ShapeSpec(kind="mesh", path=path), SolidMaterial(), 2.5e-4, device=device)
    r = np.linalg.norm(b.cell_centers(), axis=-1)
    phi = b.phi.numpy()
    near = np.abs(r - 0.002) < 0.0015
    assert np.all((phi < 0)[r < 0.0019]) and np.all((phi > 0)[r > 0.0021])
    assert np.abs(phi[near] - (r[near] - 0.002)).max() < 0.1 * b.dx  # polygon error only


def test_mesh_errors_name_the_path(device, tmp_path):
    import pyvista as pv

    missing = str(tmp_path / "nope.obj")
    with pytest.raises(MeshError, match="nope.obj"):
        SolidBody(ShapeSpec(kind="mesh", path=missing), SolidMaterial(), 2.5e-4, device=device)
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    with pytest.raises(MeshError, match="empty.stl"):
        SolidBody(ShapeSpec(kind="mesh", path=str(empty)), SolidMaterial(), 2.5e-4, device=device)
    cube = pv.Cube(x_length=0.002, y_length=0.002, z_length=0.002)
    open_box = cube.extract_cells(range(1, cube.n_cells)).extract_surface(algorithm=None).triangulate()  # one face removed
    path = _write(open_box, tmp_path / "open_box.ply")
    with pytest.raises(MeshError, match="open_box.ply") as e:
        SolidBody(ShapeSpec(kind="mesh", path=path), SolidMaterial(), 2.5e-4, device=device)
    assert "not closed" in str(e.value)
    assert issubclass(MeshError, ValueError)


def test_invalid_parameters_are_refused():
    with pytest.raises(ValueError, match="density"):
        SolidMaterial(density=-1.0)
    with pytest.raises(ValueError, match="pyrolysis_law"):
        SolidMaterial(pyrolysis_law="magic")
    with pytest.raises(ValueError, match="ignition_temperature"):
        SolidMaterial(ignition_temperature=500.0, pyrolysis_temperature=600.0)
    with pytest.raises(ValueError, match="kind"):
        ShapeSpec(kind="torus")
    with pytest.raises(ValueError, match="head_length"):
        ShapeSpec(kind="match", head_radius=0.002, head_length=0.003)
    with pytest.raises(ValueError, match="cell_size"):
        SolidBody(ShapeSpec(kind="sphere", radius=0.01), SolidMaterial(), 1e-5, max_cells=1000)


@pytest.mark.parametrize("nudge", [0.0, 1.0e-7, -1.0e-7])
def test_a_surface_through_cell_centres_is_inside_whatever_the_round_off(device, nudge):
    """The shipped match's grid puts the head's bounds on cell faces, so the 2 mm stick's faces pass
    through cell centres: those cells lie on the surface and are taken just inside (phi = -1e-6 dx
    exactly, material and surface), whatever the round-off of their centres (here the grid's origin nudged by 1e-7 of itself, about what CUDA's fused
    multiply-add changes), and the level set, the material ids and the surface area stay
    mirror-symmetric about the stick's axis. Catches: the sign of the round-off deciding which of
    two mirror cells is surface (on CUDA 1012 cells took the opposite sign to their mirror, and the
    stick heated one side more and bent sideways)."""
    from solid.levelset import surface_geometry
    from solid.shapes import GridLayout, build_level_set, grid_layout, shape_bounds
    import warp as wp

    shape = ShapeSpec(kind="match", length=0.045, width=0.002, head_radius=0.0016, head_length=0.005)
    dx = 0.0004
    base = grid_layout(*shape_bounds(shape), dx, 3)
    layout = GridLayout(origin=base.origin * (1.0 + nudge), dx=dx, shape=base.shape)
    phi = wp.zeros(layout.shape, dtype=float, device=device)
    mid = wp.zeros(layout.shape, dtype=wp.int32, device=device)
    build_level_set(shape, layout, phi, mid, device=device)
    area = wp.zeros(layout.shape, dtype=float, device=device)
    wp.launch(surface_geometry, layout.shape, [phi, dx, *layout.shape, area], device=device)
    p, m, a = phi.numpy(), mid.numpy(), area.numpy()
    # the stick's side faces (z = +-1 mm) through the centres of the cells k = 4 and 9, along the stick
    on = p[20:100, 5:9, 4]
    np.testing.assert_allclose(on, -1.0e-6 * dx, rtol=1e-5)
    assert np.all(p[20:100, 5:9, 9] == on)
    assert np.all(a[20:100, 5:9, 4] > 0.0)
    for axis in (1, 2):
        np.testing.assert_allclose(p, np.flip(p, axis=axis), rtol=0.0, atol=1e-5 * dx)
        assert np.array_equal(p < 0.0, np.flip(p < 0.0, axis=axis))
        assert np.array_equal(m, np.flip(m, axis=axis))
        assert np.array_equal(a > 0.0, np.flip(a > 0.0, axis=axis))
