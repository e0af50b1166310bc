"""Sheet folding (paper eq. 4-6, fig. 7, fig. 9 relaxation) and the general spring lattice."""
import math

import numpy as np

from coupling.ffd import FaceMap, FFDParams, Lattice, SheetDeformer, SpringDeformer, TetMap

W = 0.08     # sheet side [m]
TH = 0.002   # sheet thickness [m]


def _sheet(device, **kw):
    lat = Lattice((0.0, 0.0, 0.0), (W, W, TH), kind="auto", sheet_dims=(8, 8), device=device)
    assert lat.kind == "sheet" and lat.normal_axis == 2
    faces = FaceMap(lat)
    return lat, faces, SheetDeformer(lat, faces, FFDParams(**kw))


def _heat(faces, lat, cells, top=800.0, bottom=600.0):
    t = np.full((lat.cell_count, 6), 300.0)
    for c in cells:
        t[c, 4], t[c, 5] = top, bottom
    faces.set_faces(t, np.zeros((lat.cell_count, 6)))


def test_one_heated_cell_folds_about_its_axis(device):
    lat, faces, d = _sheet(device, relax_iterations=0, falloff_cells=3.0, pull_gain=0.0)
    c = lat.cell_index(3, 3, 0)            # even parity: fold axis u = x, fall-off along y
    _heat(faces, lat, [c])
    for _ in range(10):
        d.update(0.1)
    amount = d.amount.numpy()
    assert amount[c] > 0.0 and np.count_nonzero(amount) == 1
    x = lat.deformed_numpy()
    dz = (x - lat.rest_np)[:, 2].reshape(2, 9, 9)[0]   # bottom layer, [j, i]
    h = W / 8
    # vertices move toward the contracting (top, +z) side, by D * dist_u * cos(pi/2 dv / R)
    for j in range(9):
        dv = abs(j - 3.5)
        for i in range(9):
            du = abs(i - 3.5) * h
            want = amount[c] * du * math.cos(0.5 * math.pi * dv / 3.0) if dv < 3.0 else 0.0
            assert abs(dz[j, i] - want) < 1e-6 * W
    # the nearer the fold axis, the larger the displacement at the same distance along it
    assert dz[3, 0] > dz[2, 0] > dz[1, 0] > 0.0 and dz[7, 0] == 0.0
    # displacement grows along the axis away from the cell, on both sides
    assert dz[3, 0] > dz[3, 1] > dz[3, 3] and dz[3, 8] > dz[3, 5]
    # odd parity cell: the axis is y
    lat, faces, d = _sheet(device, relax_iterations=0, pull_gain=0.0)
    _heat(faces, lat, [lat.cell_index(4, 3, 0)])
    d.update(0.5)
    dz = (lat.deformed_numpy() - lat.rest_np)[:, 2].reshape(2, 9, 9)[0]
    assert dz[0, 4] > 0.0 and dz[0, 0] == 0.0


def test_edge_fold_moves_only_the_strip_toward_the_nearer_edge(device):
    """fold_side = "edge": cell (2, 4) (axis x, nearer the x = 0 edge) moves only the vertices of its
    strip at x below its centre, by D (x_c - x) cos(pi/2 dv / R); the vertices past it along x stay.
    Cell (5, 3) (nearer x = W) moves those above it. So the curl of a burnt margin grows with its
    width: two cells folding in a row lift the edge by the sum of their folds times their distances.

    Catches: an edge mode that moves both ends (eq. 4's |dist_u|), the wrong side, or a revert pass
    that undoes a cell whose strip does not reach the failing tet (tested in test_ffd_validity)."""
    h = W / 8
    for ci in (2, 5):
        lat, faces, d = _sheet(device, relax_iterations=0, falloff_cells=3.0, pull_gain=0.0, fold_side="edge")
        cj = 4 if ci % 2 == 0 else 3  # even parity: fold axis u = x
        c = lat.cell_index(ci, cj, 0)
        _heat(faces, lat, [c])
        for _ in range(10):
            d.update(0.1)
        amount = d.amount.numpy()
        assert amount[c] > 0.0 and np.count_nonzero(amount) == 1
        dz = (lat.deformed_numpy() - lat.rest_np)[:, 2].reshape(2, 9, 9)[0]
        xc = (ci + 0.5) * h
        for j in range(9):
            dv = abs(j - (cj + 0.5))
            for i in range(9):
                off = i * h - xc
                du = max(-off, 0.0) if ci < 4 else max(off, 0.0)
                want = amount[c] * du * math.cos(0.5 * math.pi * dv / 3.0) if dv < 3.0 else 0.0
                assert abs(dz[j, i] - want) < 1e-6 * W, (ci, i, j, dz[j, i], want)
        if ci < 4:
            assert dz[cj, 0] > 0.0 and np.all(dz[:, ci + 1:] == 0.0)
        else:
            assert dz[cj, 8] > 0.0 and np.all(dz[:, :ci + 1] == 0.0)
    # a margin of two cells along the same row (both axis x) curls more than one
    lifts = []
    for cells in ([(0, 4)], [(0, 4), (2, 4)]):
        lat, faces, d = _sheet(device, relax_iterations=0, pull_gain=0.0, fold_side="edge")
        _heat(faces, lat, [lat.cell_index(i, j, 0) for i, j in cells])
        for _ in range(10):
            d.update(0.1)
        lifts.append(float((lat.deformed_numpy() - lat.rest_np)[:, 2].max()))
    assert lifts[1] > 2.0 * lifts[0] > 0.0


def test_pull_toward_axis(device):
    lat, faces, d = _sheet(device, relax_iterations=0, falloff_cells=3.0)
    c = lat.cell_index(3, 3, 0)
    _heat(faces, lat, [c])
    for _ in range(10):
        d.update(0.1)
    dy = (lat.deformed_numpy() - lat.rest_np)[:, 1].reshape(2, 9, 9)[0]
    # rows above the axis (j >= 4) move down (-y), rows below move up, far along the axis most
    assert dy[5, 0] < 0.0 and dy[2, 0] > 0.0 and abs(dy[5, 0]) > abs(dy[5, 2])
    # never past the axis (y = 3.5 cells): rows keep their side
    y = lat.deformed_numpy()[:, 1].reshape(2, 9, 9)[0] / (W / 8)
    assert np.all(y[4:] >= 3.5 - 1e-6) and np.all(y[:4] <= 3.5 + 1e-6)


def test_relaxation_bounds_stretch(device):
    stretch = {}
    for case in ("one", "all"):
        for it in (0, FFDParams().relax_iterations):
            lat, faces, d = _sheet(device, relax_iterations=it, alpha=1.0e-3)
            cells = [lat.cell_index(3, 3, 0)] if case == "one" else range(lat.cell_count)
            _heat(faces, lat, cells, top=900.0, bottom=600.0)
            for _ in range(40):
                d.update(0.25)                 # the heated cells fold toward the maximum pi/4
            s = d.stats()
            # ... and get there, or stop where the limiter holds the lattice valid (docs/ffd.md,
            # "Keeping the lattice valid"): one cell without relaxation reaches pi/4
            assert 0.2 < s["max_fold"] <= math.pi / 4 * (1 + 1e-6)
            if case == "one" and it == 0:
                assert np.isclose(s["max_fold"], math.pi / 4, rtol=1e-5)
            assert TetMap(lat).quality_stats()["inverted_tets"] == 0
            stretch[case, it > 0] = s["max_edge_stretch"]
    # without relaxation the edges stretch a lot (fig. 9); with the default 16 iterations the
    # largest edge stretch stays under the bounds stated in docs/ffd.md: 0.2 for one cell, 0.4 for
    # every cell at the largest fold
    assert stretch["one", False] > 2.0 and stretch["all", False] > 5.0
    assert stretch["one", True] < 0.2 and stretch["all", True] < 0.4


def test_relaxation_bounds_the_edge_folds_stretch(device):
    """fold_side = "edge" (the shipped paper's): every cell folding toward pi/4 stretches the unrelaxed
    lattice's edges by more than 1 (measured 1.78), the default relaxation keeps them under the 0.4
    bound (measured 0.17), and no tet inverts."""
    stretch = {}
    for it in (0, FFDParams().relax_iterations):
        lat, faces, d = _sheet(device, relax_iterations=it, alpha=1.0e-2, fold_side="edge")
        _heat(faces, lat, range(lat.cell_count), top=900.0, bottom=600.0)
        for _ in range(60):
            d.update(0.1)
        assert TetMap(lat).quality_stats()["inverted_tets"] == 0
        stretch[it > 0] = d.stats()["max_edge_stretch"]
    assert stretch[False] > 1.0 and stretch[True] < 0.4, stretch


def test_sheet_dt_independent_and_permanent(device):
    out = []
    for dt in (0.1, 0.05):
        lat, faces, d = _sheet(device)
        _heat(faces, lat, [lat.cell_index(2, 5, 0), lat.cell_index(5, 2, 0)])
        for _ in range(int(round(2.0 / dt))):
            d.update(dt)
        out.append(lat.deformed_numpy())
    assert np.abs(out[0] - out[1]).max() < 1e-3 * W
    _heat(faces, lat, [])
    for _ in range(5):
        d.update(0.1)
    assert np.abs(lat.deformed_numpy() - out[1]).max() < 1e-7


def _box(device, **kw):
    lat = Lattice((0.0, 0.0, 0.0), (0.03, 0.03, 0.03), kind="auto", box_dims=(3, 3, 3),
                  device=device)
    assert lat.kind == "box"
    faces = FaceMap(lat)
    return lat, faces, SpringDeformer(lat, faces, FFDParams(**kw))


def test_box_contracts_pyrolysing_side(device):
    lat, faces, d = _box(device, box_iterations=60)
    t = np.full((27, 6), 300.0)
    p = np.zeros((27, 6))
    ci = np.arange(27) % 3
    t[ci == 2, 0] = 700.0                 # the +x face pyrolyses
    p[ci == 2, 0] = 0.02
    faces.set_faces(t, p)
    for _ in range(20):
        d.update(0.5)
    x = lat.deformed_numpy()
    i = np.round(lat.rest_np[:, 0] / 0.01).astype(int)

    def face_extent(sel):
        return np.ptp(x[sel, 1]) * np.ptp(x[sel, 2])

    strain = d.stats()["max_contraction"]
    assert strain > 0.1
    # the +x side shrinks, the -x side (cold) nearly keeps its size
    area0 = 0.03 * 0.03
    assert face_extent(i == 3) < (1.0 - 0.5 * strain) * area0
    assert face_extent(i == 0) > face_extent(i == 3)
    assert face_extent(i == 0) > 0.9 * area0
    # equilibrium: more iterations no longer move the lattice
    before = x.copy()
    d.springs.iterate(lat.deformed, 20, False, 0.0)
    assert np.abs(lat.deformed_numpy() - before).max() < 1e-4 * 0.03
    # permanent: cooling leaves the shape
    faces.set_faces(np.full((27, 6), 300.0), np.zeros((27, 6)))
    d.update(0.5)
    assert np.abs(lat.deformed_numpy() - before).max() < 1e-4 * 0.03
