"""Tetrahedral FFD map: identity when undeformed, inverse(forward(x)) == x when bent, weights,
outside points, conforming positive tets."""
import numpy as np
import pytest
import warp as wp

from coupling.ffd import FaceMap, FFDParams, Lattice, StickDeformer, TetMap


def _points(lat, n, rng, margin=0.0):
    lo, hi = lat.lo, lat.hi
    return (lo + margin + rng.random((n, 3)) * (hi - lo - 2 * margin)).astype(np.float32)


def _lattices(device):
    return [
        Lattice((0.0, -0.001, -0.001), (0.05, 0.001, 0.001), kind="stick", segments=20,
                device=device),
        Lattice((-0.04, -0.03, -0.001), (0.04, 0.03, 0.001), kind="sheet", sheet_dims=(5, 4),
                device=device),
        Lattice((-0.01, 0.0, 0.0), (0.01, 0.02, 0.015), kind="box", box_dims=(3, 2, 4),
                device=device),
    ]


def _bent_stick(device, anchor="none"):
    lat = Lattice((0.0, -0.002, -0.002), (0.05, 0.002, 0.002), kind="stick", segments=20,
                  device=device)
    p = FFDParams(anchor=anchor, alpha=1.0e-3, max_rotation_rate=10.0)
    faces = FaceMap(lat)
    t = np.full((20, 6), 600.0)
    t[:, 2] = 900.0            # +y hotter: bend toward +y
    t[:10, 4] = 800.0          # +z hotter on the tail half: a twist out of the plane too
    faces.set_faces(t, np.zeros((20, 6)))
    d = StickDeformer(lat, faces, p)
    for _ in range(5):
        d.update(0.1)          # 0.15 rad per segment toward +y: 3 rad in total, a U
    return lat


def test_undeformed_identity(device):
    rng = np.random.default_rng(1)
    for lat in _lattices(device):
        tm = TetMap(lat)
        x = _points(lat, 2000, rng)
        size = float(np.linalg.norm(lat.hi - lat.lo))
        y, tet, b = tm.forward(wp.array(x, dtype=wp.vec3, device=device))
        assert np.all(tet.numpy() >= 0)
        assert np.abs(y.numpy() - x).max() < 1e-6 * size
        z, tz, bz = tm.inverse(wp.array(x, dtype=wp.vec3, device=device))
        assert np.all(tz.numpy() >= 0)
        assert np.abs(z.numpy() - x).max() < 1e-6 * size
        # the lattice vertices themselves (on faces, edges and corners) map to themselves
        v = lat.rest_np
        y, tet, _ = tm.forward(wp.array(v, dtype=wp.vec3, device=device))
        assert np.all(tet.numpy() >= 0)
        assert np.abs(y.numpy() - v).max() < 1e-6 * size
        z, tz, _ = tm.inverse(wp.array(v, dtype=wp.vec3, device=device))
        assert np.all(tz.numpy() >= 0)
        assert np.abs(z.numpy() - v).max() < 1e-6 * size


def test_tets_conform_and_fill(device):
    for lat in _lattices(device):
        tm = TetMap(lat)
        tv = tm.tet_vertices_np
        x = lat.rest_np.astype(np.float64)
        vol = np.linalg.det(np.stack([x[tv[:, 1]] - x[tv[:, 0]], x[tv[:, 2]] - x[tv[:, 0]],
                                      x[tv[:, 3]] - x[tv[:, 0]]], axis=-1)) / 6.0
        assert np.all(vol > 0.0)
        assert np.isclose(vol.sum(), np.prod(lat.hi - lat.lo), rtol=1e-5)
        # conforming: every interior triangle is shared by exactly two tets, boundary ones by one
        tris = {}
        for t in tv:
            for f in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)):
                key = tuple(sorted(t[list(f)]))
                tris[key] = tris.get(key, 0) + 1
        assert max(tris.values()) == 2
        lo, hi = lat.lo, lat.hi
        for key, n in tris.items():
            p = x[list(key)]
            on_boundary = any(np.all(np.isclose(p[:, a], lo[a])) or np.all(np.isclose(p[:, a], hi[a]))
                              for a in range(3))
            assert n == (1 if on_boundary else 2)


@pytest.mark.parametrize("anchor", ["none", "tail"])
def test_bent_roundtrip_and_weights(device, anchor):
    lat = _bent_stick(device, anchor)
    d = lat.deformed_numpy()
    # strongly bent: the head has curled far from its rest position
    assert np.linalg.norm(d[-1] - lat.rest_np[-1]) > 0.01
    tm = TetMap(lat)
    tm.update()
    # no deformed tet is inverted or degenerate
    tv = tm.tet_vertices_np
    vol = np.linalg.det(np.stack([d[tv[:, 1]] - d[tv[:, 0]], d[tv[:, 2]] - d[tv[:, 0]],
                                  d[tv[:, 3]] - d[tv[:, 0]]], axis=-1))
    assert np.all(vol > 0.0)
    rng = np.random.default_rng(2)
    x = _points(lat, 5000, rng)
    y, tet, b = tm.forward(wp.array(x, dtype=wp.vec3, device=device))
    assert np.all(tet.numpy() >= 0)
    bn = b.numpy()
    assert bn.min() > -1e-5
    assert np.abs(bn.sum(axis=1) - 1.0).max() < 1e-5
    z, tz, bz = tm.inverse(y)
    assert np.all(tz.numpy() >= 0)
    bzn = bz.numpy()
    assert bzn.min() > -1e-5
    assert np.abs(bzn.sum(axis=1) - 1.0).max() < 1e-5
    length = float(np.linalg.norm(lat.hi - lat.lo))
    assert np.abs(z.numpy() - x).max() < 1e-5 * length


def test_bvh_matches_brute_force(device):
    lat = _bent_stick(device)
    brute, bvh = TetMap(lat, use_bvh=False), TetMap(lat, use_bvh=True)
    rng = np.random.default_rng(3)
    y, _, _ = brute.forward(wp.array(_points(lat, 1000, rng), dtype=wp.vec3, device=device))
    za, _, _ = brute.inverse(y)
    zb, tb, _ = bvh.inverse(y)
    assert np.all(tb.numpy() >= 0)
    assert np.abs(za.numpy() - zb.numpy()).max() < 1e-6 * 0.05


def test_outside_points(device):
    lat = _bent_stick(device)
    tm = TetMap(lat)
    rng = np.random.default_rng(4)
    # rest points outside the rest box, beyond one of its faces
    x = _points(lat, 600, rng)
    ax = np.arange(600) % 3
    side = (np.arange(600) // 3) % 2
    ext = lat.hi - lat.lo
    for a in range(3):
        sel = ax == a
        x[sel & (side == 0), a] = lat.lo[a] - 0.1 * ext[a] - 1e-4
        x[sel & (side == 1), a] = lat.hi[a] + 0.1 * ext[a] + 1e-4
    _, tet, _ = tm.forward(wp.array(x, dtype=wp.vec3, device=device))
    assert np.all(tet.numpy() == -1)
    # deformed-space points off the bent lattice: the rest axis beyond the curled head region
    # and points far from every deformed vertex
    d = lat.deformed_numpy()
    far = d.mean(axis=0) + np.array([[0.2, 0.0, 0.0], [0.0, -0.2, 0.0], [0.0, 0.0, 0.2]])
    _, tz, _ = tm.inverse(wp.array(far.astype(np.float32), dtype=wp.vec3, device=device))
    assert np.all(tz.numpy() == -1)
    # and points just outside a deformed side face (pushed out along its normal) are outside
    # the deformed (i, 0, 0) edge vertices pushed outward across the (i, 1, 1) diagonal
    edge = d[[lat.vertex_index(i, 0, 0) for i in range(1, 20)]]
    opposite = d[[lat.vertex_index(i, 1, 1) for i in range(1, 20)]]
    out = edge + 0.5 * (edge - opposite)
    _, tz, _ = tm.inverse(wp.array(out.astype(np.float32), dtype=wp.vec3, device=device))
    assert np.all(tz.numpy() == -1)
