"""Mapping the solid's surface values onto proxy faces (paper 4: cylindrical, 5: orthogonal)."""
import numpy as np
import warp as wp

from coupling.ffd import FaceMap, Lattice


def _box_phi(shape, dx, origin, lo, hi):
    """Signed distance [m] of an axis-aligned box at the cell centres, negative inside."""
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), axis=-1)
    x = origin + (idx + 0.5) * dx
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    q = np.abs(x - c) - h
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    return (outside + inside).astype(np.float32), x


def _arr(a, device):
    return wp.array(a.astype(np.float32), dtype=float, device=device)


def test_stick_cylindrical_mapping(device):
    dx = 0.0005
    # grid symmetric about the stick axis, no cell centre on the phi = dx/2 surface level
    lo, hi = np.array([0.0, -0.0019, -0.0019]), np.array([0.05, 0.0019, 0.0019])
    origin = np.array([-1.75 * dx, -0.0025, -0.0025])
    shape = (104, 10, 10)
    phi, x = _box_phi(shape, dx, origin, lo, hi)
    # hotter on +y, and hotter toward the head (+x); pyrolysis 2x faster on the upper half
    temp = 500.0 + 40000.0 * x[..., 1] + 4000.0 * x[..., 0]
    pyro = np.where(phi < 0.5 * dx, np.where(x[..., 1] > 0, 0.02, 0.01), 0.0)
    lat = Lattice(lo, hi, kind="stick", segments=20, device=device)
    fm = FaceMap(lat)
    fm.map_solid(_arr(phi, device), _arr(temp, device), _arr(pyro, device), origin, dx)
    t, p, n = fm.faces_numpy()
    # all four side faces of every segment receive surface cells; the end faces none
    assert np.all(n[:, 2:6] > 0) and np.all(n[:, 0:2] == 0)
    assert np.all(t[:, 2] > t[:, 3] + 50.0)            # +y hotter than -y, per segment
    assert np.allclose(t[:, 4], t[:, 5], atol=1e-2)     # +z and -z alike
    assert np.all(np.diff(t[:, 4]) > 0.0)               # warmer toward the head
    assert np.allclose(p[:, 2], 0.02) and np.allclose(p[:, 3], 0.01)


def test_sheet_orthogonal_mapping(device):
    dx = 0.001
    lo, hi = np.array([-0.02, -0.02, -0.0009]), np.array([0.02, 0.02, 0.0009])
    origin = np.array([-0.02175, -0.02175, -0.003])
    shape = (44, 44, 6)
    phi, x = _box_phi(shape, dx, origin, lo, hi)
    temp = np.where(x[..., 2] > 0, 650.0, 420.0)  # the top layer hotter
    pyro = np.where(phi < 0.5 * dx, np.where(x[..., 2] > 0, 0.03, 0.0), 0.0)
    lat = Lattice(lo, hi, kind="auto", sheet_dims=(4, 5), device=device)
    assert lat.kind == "sheet" and lat.normal_axis == 2 and lat.dims == (4, 5, 1)
    fm = FaceMap(lat)
    fm.map_solid(_arr(phi, device), _arr(temp, device), _arr(pyro, device), origin, dx)
    t, p, n = fm.faces_numpy()
    assert np.all(n[:, 4] > 0) and np.all(n[:, 5] > 0) and np.all(n[:, :4] == 0)
    assert np.allclose(t[:, 4], 650.0) and np.allclose(t[:, 5], 420.0)
    assert np.allclose(p[:, 4], 0.03) and np.allclose(p[:, 5], 0.0)
    # every surface cell was counted once: all material cells of the thin sheet are surface
    assert n.sum() == np.count_nonzero(phi < 0.5 * dx)


def test_sheet_faces_on_cell_faces_map_the_material_not_the_empty_layer(device):
    """A 1 mm sheet whose faces lie on the cell faces of its 0.5 mm grid (as the shapes lay out a
    sheet): the empty layers beside it hold phi = dx/2 only up to round-off. With the layer above
    one unit in the last place below dx/2 and the layer below one above it, both faces still read
    the material's 600 K, not the 293 K of the empty cells that the solid never heats; solid/'s
    material rule (``phi < EMPTY dx``) is the one the mapping uses.

    Catches: a bare ``phi < dx/2`` in the mapping (the face above then averages 293 K into its
    cells, and paper eq. 3's threshold on both faces stops the sheet's fold)."""
    dx = np.float32(0.0005)
    nz = 6
    origin = np.array([0.0, 0.0, -3.0 * float(dx)])
    shape = (16, 16, nz)
    phi = np.full(shape, 1.5 * dx, dtype=np.float32)
    phi[:, :, 2:4] = -0.5 * dx  # the two material layers, the mid-plane on a cell face
    phi[:, :, 4] = np.nextafter(np.float32(0.5 * dx), np.float32(0.0))  # one ulp below dx/2
    phi[:, :, 1] = np.nextafter(np.float32(0.5 * dx), np.float32(1.0))  # one ulp above
    temp = np.where(phi < 0.0, 600.0, 293.0)
    pyro = np.where(phi < 0.0, 0.01, 0.0)
    lo = np.array([0.0, 0.0, -float(dx)])
    hi = np.array([16 * float(dx), 16 * float(dx), float(dx)])
    lat = Lattice(lo, hi, kind="auto", sheet_dims=(4, 4), device=device)
    assert lat.kind == "sheet" and lat.normal_axis == 2
    fm = FaceMap(lat)
    fm.map_solid(_arr(phi, device), _arr(temp, device), _arr(pyro, device), origin, float(dx))
    t, p, n = fm.faces_numpy()
    assert np.all(n[:, 4] == 16) and np.all(n[:, 5] == 16), (n[:, 4], n[:, 5])
    assert np.allclose(t[:, 4], 600.0) and np.allclose(t[:, 5], 600.0), (t[:, 4], t[:, 5])
    assert np.allclose(p[:, 4], 0.01) and np.allclose(p[:, 5], 0.01)


def test_box_mapping_by_normal(device):
    dx = 0.001
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([0.012, 0.012, 0.012])
    origin = lo - 1.75 * dx
    shape = (16, 16, 16)
    phi, x = _box_phi(shape, dx, origin, lo, hi)
    temp = np.where(x[..., 0] > 0.011, 900.0, 400.0)   # the +x face layer hot
    lat = Lattice(lo, hi, kind="box", box_dims=(3, 3, 3), device=device)
    fm = FaceMap(lat)
    fm.map_solid(_arr(phi, device), _arr(temp, device), _arr(np.zeros(shape), device),
                 origin, dx)
    t, _, n = fm.faces_numpy()
    c = np.arange(27)
    ci = c % 3
    # +x faces of the cells at i = 2 are hot, and only they get +x face cells
    assert np.all(n[ci == 2, 0] > 0) and np.all(n[ci != 2, 0] == 0)
    assert np.allclose(t[ci == 2, 0], 900.0)
    assert np.all(n[ci == 0, 1] > 0) and np.allclose(t[ci == 0, 1], 400.0)


def test_proxy_update_is_capturable(device):
    """Map + deform + tet refresh launch kernels only: a captured graph replays the same result."""
    from coupling.ffd import FFDParams, FFDProxy

    dx = 0.0005
    lo, hi = np.array([0.0, -0.002, -0.002]), np.array([0.05, 0.002, 0.002])
    origin = lo - 1.75 * dx
    phi, x = _box_phi((104, 12, 12), dx, origin, lo, hi)

    class Body:
        pass

    body = Body()
    body.phi = _arr(phi, device)
    body.temperature = _arr(600.0 + 60000.0 * x[..., 1], device)
    body.pyrolysis_rate = _arr(np.where(phi < 0, 0.01, 0.0), device)
    body.origin, body.dx = origin, dx
    params = FFDParams(anchor="tail")
    direct = FFDProxy(lo, hi, params, device=device)
    for _ in range(3):
        direct.update(body, 0.1)
    captured = FFDProxy(lo, hi, params, device=device)
    with wp.ScopedCapture(device=device) as cap:
        captured.update(body, 0.1)
    for _ in range(3):
        wp.capture_launch(cap.graph)
    a, b = direct.lattice.deformed_numpy(), captured.lattice.deformed_numpy()
    assert np.abs(a - direct.lattice.rest_np).max() > 1e-4   # it did bend (+y hotter)
    assert a[-1, 1] > direct.lattice.rest_np[-1, 1]
    assert np.abs(a - b).max() < 1e-7


def test_invalid_parameters_raise():
    import pytest

    from coupling.ffd import FFDParams

    for kw in ({"kind": "blob"}, {"anchor": "middle"}, {"segments": 0}, {"alpha": -1.0},
               {"sheet_dims": (4,)}, {"box_dims": (2, 0, 2)}, {"max_contraction": 1.0}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            FFDParams(**kw)
    with pytest.raises(ValueError, match="hi must exceed lo"):
        Lattice((0, 0, 0), (1, 0, 1))
