"""The FFD lattice stays valid (issue 16): the device check of every update, the limiter of every
lattice kind, the fluid domain's bounds, and the run that stops when a lattice cannot be kept
valid. Small CPU cases; the box case is the reported one, a box lattice on a curved rod."""
import json
import math
import os

import numpy as np
import pytest
import warp as wp

from coupling.ffd import FaceMap, FFDParams, FFDProxy, Lattice, SheetDeformer, StickDeformer, TetMap
from coupling.ffd.deform import MIN_INNER_EDGE
from coupling.ffd.tetmap import MIN_VOLUME_RATIO, tetrahedralize

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MATCH = os.path.join(ROOT, "scenes", "match_bend.toml")
TINY = ["domain.resolution=12", "time.fps=30", "time.max_substeps=2"]


def host_quality(lat):
    """(signed volume ratio deformed / rest of every tet, smallest tet edge ratio), in float64 on
    the host: an independent measure of what the device check reports."""
    t = tetrahedralize(lat)
    x0 = lat.rest_np.astype(np.float64)
    x = lat.deformed_numpy().astype(np.float64)

    def det(p):
        return np.linalg.det(np.stack([p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]],
                                       p[t[:, 3]] - p[t[:, 0]]], axis=-1))

    edges = [(a, b) for a in range(4) for b in range(a + 1, 4)]
    e = min((np.linalg.norm(x[t[:, a]] - x[t[:, b]], axis=1) /
             np.linalg.norm(x0[t[:, a]] - x0[t[:, b]], axis=1)).min() for a, b in edges)
    return det(x) / det(x0), float(e)


def without_limiter(deformer):
    """The deformer as it was before the limiter (for the tests that show what it prevents)."""
    deformer.limiter.springs = None    # no edge bound fused into the spring iterations
    deformer.limiter.apply = lambda: None
    deformer.limiter.project = lambda *args, **kw: None
    deformer.limiter.relax = lambda *args, **kw: None
    if hasattr(deformer, "revert_passes"):
        deformer.revert_passes = 0      # the sheet's per-cell undo is part of the limiter
    return deformer


# -- a box lattice on a curved rod ----------------------------------------------------------------
R, r, DX = 0.015, 0.0025, 0.0005   # quarter-torus rod: bend radius, rod radius, solid cells [m]


def quarter_torus_mesh(path, n_arc=36, n_ring=16):
    """A closed quarter-torus rod (bend radius R, rod radius r [m], in the x-y plane from the +x
    axis to the +y axis, flat end caps) written as a PLY mesh file."""
    import pyvista as pv

    pts, tris = [], []
    for a in np.linspace(0.0, 0.5 * np.pi, n_arc + 1):
        radial = np.array([np.cos(a), np.sin(a), 0.0])
        for b in np.arange(n_ring) * 2.0 * np.pi / n_ring:
            pts.append(R * radial + r * (np.cos(b) * radial + np.sin(b) * np.array([0.0, 0.0, 1.0])))
    for i in range(n_arc):
        for j in range(n_ring):
            p, q = i * n_ring + j, i * n_ring + (j + 1) % n_ring
            tris += [(p, p + n_ring, q), (q, p + n_ring, q + n_ring)]
    c0 = len(pts)
    pts += [[R, 0.0, 0.0], [0.0, R, 0.0]]
    last = n_arc * n_ring
    for j in range(n_ring):
        tris += [(c0, j, (j + 1) % n_ring), (c0 + 1, last + (j + 1) % n_ring, last + j)]
    faces = np.hstack([np.full((len(tris), 1), 3), np.asarray(tris)]).ravel()
    pv.PolyData(np.asarray(pts), faces).save(str(path))
    return str(path)


class Rod:
    """The quarter-torus mesh as a solid (``solid.SolidBody``, kind "mesh": its level set and local
    grid) with synthetic surface values as FFDProxy.update reads them: temperature [K] hot on the
    inner side of the bend, pyrolysis [kg/(m^2 s)] where it is hot."""

    def __init__(self, path, device):
        from solid import ShapeSpec, SolidBody, SolidMaterial

        body = SolidBody(ShapeSpec(kind="mesh", path=path), SolidMaterial(), DX, device=device)
        self.lo, self.hi = (np.asarray(b, dtype=float) for b in body.local_bounds())
        self.origin, self.dx, self.phi = body.origin, body.dx, body.phi
        x = body.cell_centers()
        phi = body.phi.numpy()
        assert phi.min() < -0.8 * r and np.all(self.hi - self.lo > [R, R, 1.9 * r])
        off = (np.hypot(x[..., 0], x[..., 1]) - R) / r    # -1 on the inner side .. +1 outer
        temp = 300.0 + 900.0 * np.clip(0.5 - 0.5 * off, 0.0, 1.0)
        pyro = np.where((phi < 0.5 * DX) & (temp > 600.0), 0.02, 0.0)

        def arr(a):
            return wp.array(a.astype(np.float32), dtype=float, device=device)

        self.temperature, self.pyrolysis_rate = arr(temp), arr(pyro)


@pytest.fixture(scope="module")
def rod_path(tmp_path_factory):
    return quarter_torus_mesh(tmp_path_factory.mktemp("rod") / "quarter_torus.ply")


def _burn_rod(path, device, limiter=True, updates=60):
    rod = Rod(path, device)
    params = FFDParams(kind="box", box_dims=(4, 4, 2), alpha=1.0e-2)
    proxy = FFDProxy(rod.lo, rod.hi, params, device=device)
    assert proxy.lattice.kind == "box" and proxy.tetmap.tet_count == 160
    if not limiter:
        without_limiter(proxy.deformer)
    worst_ratio, worst_edge = np.inf, np.inf
    for _ in range(updates):
        proxy.update(rod, 0.02)
        ratio, edge = host_quality(proxy.lattice)
        worst_ratio, worst_edge = min(worst_ratio, ratio.min()), min(worst_edge, edge)
    return proxy, worst_ratio, worst_edge


def test_box_lattice_on_a_curved_rod_stays_valid_under_uneven_heating(rod_path, device):
    proxy, worst_ratio, worst_edge = _burn_rod(rod_path, device)
    lat = proxy.lattice
    cap = proxy.params.max_contraction
    # the heating is strong: the hot faces reach the contraction cap and the lattice shrinks
    # there by the cap (its edges at their bound), not a little
    assert proxy.deformer.stats()["max_contraction"] == pytest.approx(cap)
    assert np.abs(lat.deformed_numpy() - lat.rest_np).max() > 0.1 * (R + 2 * r)
    q = proxy.quality_stats()
    assert q["limited_vertices"] > 0          # the limiter had work to do
    # after every one of the 60 updates: every tet positive, every tet edge (cell edges and face
    # diagonals) at least 1 - max_contraction of its rest length (host check, float64)
    assert worst_ratio > MIN_VOLUME_RATIO
    assert worst_edge >= (1.0 - cap) * (1.0 - 1e-5)
    assert worst_edge < (1.0 - cap) * 1.05    # and the bound is what holds it
    # the device check saw the same: nothing inverted, the tet map marks every tet valid
    assert q["inverted_tets"] == 0 and q["min_volume_ratio"] > MIN_VOLUME_RATIO
    assert np.all(proxy.tetmap.def_valid.numpy() == 1)


def test_without_the_limiter_the_rod_lattice_inverts_and_the_check_says_so(rod_path, device):
    """The case above as the box lattice behaved before: tets turn inside out and edges shrink
    below the cap; the device check counts them and the tet map no longer marks them valid."""
    proxy, worst_ratio, worst_edge = _burn_rod(rod_path, device, limiter=False)
    ratio, _ = host_quality(proxy.lattice)
    assert worst_ratio < 0.0 and worst_edge < 1.0 - proxy.params.max_contraction
    bad = ratio <= MIN_VOLUME_RATIO
    assert bad.sum() > 0
    proxy.quality_stats()                     # restart the accumulation from the last update
    q = proxy.quality_stats()
    assert q["inverted_tets"] == bad.sum()
    assert q["min_volume_ratio"] == pytest.approx(ratio.min(), rel=1e-4, abs=1e-6)
    assert np.array_equal(proxy.tetmap.def_valid.numpy() == 0, ratio <= 0.0)


# -- the device check -----------------------------------------------------------------------------
def test_device_check_counts_a_tet_inverted_by_hand(device):
    lat = Lattice((0.0, 0.0, 0.0), (0.02, 0.02, 0.02), kind="box", box_dims=(2, 2, 2), device=device)
    tm = TetMap(lat)
    assert tm.quality_stats() == {"min_volume_ratio": pytest.approx(1.0), "inverted_tets": 0,
                                  "min_edge_ratio": pytest.approx(1.0)}
    # push the lattice's corner vertex (0, 0, 0) through its cell's far corner: the corner tet at
    # it turns inside out, and so do the others that hold it
    x = lat.rest_np.copy()
    v = lat.vertex_index(0, 0, 0)
    x[v] = [0.015, 0.015, 0.015]
    lat.deformed.assign(x)
    tm.update()
    ratio, edge = host_quality(lat)
    q = tm.quality_stats()
    assert (ratio < 0.0).sum() >= 1
    assert q["inverted_tets"] == (ratio <= MIN_VOLUME_RATIO).sum()
    assert q["min_volume_ratio"] == pytest.approx(ratio.min(), rel=1e-5)
    assert q["min_edge_ratio"] == pytest.approx(edge, rel=1e-5)
    # the validity flag follows the orientation: inverted tets are not valid, the others are
    valid = tm.def_valid.numpy()
    assert np.array_equal(valid == 0, ratio <= 0.0)
    # the worst is kept until it is read, even when the lattice is repaired meanwhile
    tm.update()
    lat.reset()
    tm.update()
    assert tm.quality_stats()["inverted_tets"] == q["inverted_tets"] >= 1
    assert tm.quality_stats() == {"min_volume_ratio": pytest.approx(1.0), "inverted_tets": 0,
                                  "min_edge_ratio": pytest.approx(1.0)}
    # a flat tet (volume ratio <= MIN_VOLUME_RATIO, not inverted) counts too
    # (the corner moved toward its +z neighbour until its corner tet keeps half that ratio)
    x = lat.rest_np.copy()
    x[v] = [0.0, 0.0, 0.01 * (1.0 - 0.5 * MIN_VOLUME_RATIO)]
    lat.deformed.assign(x)
    tm.update()
    ratio, _ = host_quality(lat)
    q = tm.quality_stats()
    assert ratio.min() == pytest.approx(0.5 * MIN_VOLUME_RATIO, rel=1e-3)
    assert q["inverted_tets"] == 1 and np.all(tm.def_valid.numpy() == 1)


# -- stick and sheet ------------------------------------------------------------------------------
W, TH = 0.08, 0.002    # sheet side, thickness [m]


def _sheet_fold(device, limiter, relax):
    lat = Lattice((0.0, 0.0, 0.0), (W, W, TH), kind="auto", sheet_dims=(8, 8), device=device)
    faces = FaceMap(lat)
    d = SheetDeformer(lat, faces, FFDParams(relax_iterations=relax, alpha=1.0e-3))
    if not limiter:
        without_limiter(d)
    t = np.full((lat.cell_count, 6), 300.0)
    t[lat.cell_index(3, 3, 0), 4], t[lat.cell_index(3, 3, 0), 5] = 900.0, 600.0
    faces.set_faces(t, np.zeros((lat.cell_count, 6)))
    worst_ratio, worst_edge = np.inf, np.inf
    for _ in range(60):
        d.update(0.05)
        ratio, edge = host_quality(lat)
        worst_ratio, worst_edge = min(worst_ratio, ratio.min()), min(worst_edge, edge)
    return d, worst_ratio, worst_edge


def test_sheet_fold_stops_before_a_tet_inverts(device):
    """One cell folding toward the largest fold: eq. 4's strip bends the thin (2 mm) lattice so
    much that tets would invert; the limiter stops the fold where the lattice is still valid, and
    the lattice is then exactly the rebuild of its (held) fold amounts."""
    free, ratio_free, _ = _sheet_fold(device, limiter=False, relax=16)
    assert ratio_free < 0.0
    assert free.stats()["max_fold"] == pytest.approx(math.pi / 4, rel=1e-5)
    d, worst_ratio, worst_edge = _sheet_fold(device, limiter=True, relax=16)
    assert worst_ratio > MIN_VOLUME_RATIO and worst_edge >= MIN_INNER_EDGE
    fold = d.stats()["max_fold"]
    assert 0.2 < fold < math.pi / 4           # folded a lot, but held short of pi/4
    assert d.limiter.read_limited() > 0
    held = d.lattice.deformed_numpy()
    d.rebuild()
    assert np.abs(d.lattice.deformed_numpy() - held).max() < 1e-6 * W


def test_stick_beyond_its_angle_limit_is_held_valid(device):
    """The stick's own angle limit keeps its tets valid; with that limit lifted (by hand) a strong
    bend inverts the inner side, and the limiter holds the stick at its last valid bend."""
    def bent(limiter):
        lo, hi = np.array([0.0, -0.0015, -0.0015]), np.array([0.05, 0.0015, 0.0015])
        lat = Lattice(lo, hi, kind="stick", segments=20, device=device)
        faces = FaceMap(lat)
        d = StickDeformer(lat, faces, FFDParams(anchor="tail", alpha=1.0, max_rotation_rate=2.0,
                                                max_cell_angle=math.pi / 2))
        d.max_angle = math.pi / 2             # beyond the geometric limit
        if not limiter:
            without_limiter(d)
        t = np.full((20, 6), 600.0)
        t[:, 2] = 1200.0
        faces.set_faces(t, np.zeros((20, 6)))
        worst_ratio, worst_edge = np.inf, np.inf
        for _ in range(20):
            d.update(0.05)
            ratio, edge = host_quality(lat)
            worst_ratio, worst_edge = min(worst_ratio, ratio.min()), min(worst_edge, edge)
        return d, worst_ratio, worst_edge

    _, ratio_free, edge_free = bent(False)
    assert ratio_free < 0.0 and edge_free < MIN_INNER_EDGE
    d, worst_ratio, worst_edge = bent(True)
    assert worst_ratio > MIN_VOLUME_RATIO and worst_edge >= MIN_INNER_EDGE * (1.0 - 1e-3)
    # it bent as far as the inner edges allow (the geometric limit is ~ 0.55 rad here), then held
    assert np.linalg.norm(d.theta.numpy(), axis=1).max() > 0.5
    assert d.limiter.read_limited() > 0


# -- the fluid domain and the run -----------------------------------------------------------------
def test_lattice_vertices_outside_the_fluid_domain_are_counted(device):
    from sim import Simulation, load_scene

    sim = Simulation(load_scene(MATCH, TINY + [f'device="{device}"']))
    cs = sim.coupler.solids["match"]
    lat = cs.proxy.lattice
    assert np.allclose(cs.pose_R.numpy()[0], np.eye(3))   # local axes are world axes here
    assert sim.coupler.lattice_outside_domain("match") == 0
    g = sim.grid
    lo = np.asarray(g.origin)
    hi = lo + np.asarray(g.shape) * g.dx
    # lift the last 6 cross-sections (24 vertices) 1 cm above the domain's top (world +y: the
    # match's local y), and push 2 vertices of the tail section just past its -x side
    x = lat.rest_np.copy()
    world = cs.lattice_world()
    head = np.argsort(world[:, 0])[-24:]
    x[head, 1] += (hi[1] - world[head, 1]) + 0.01
    tail = np.nonzero(np.isclose(lat.rest_np[:, 0], 0.0))[0][:2]
    x[tail, 0] -= (world[tail, 0] - lo[0]) + 1e-4
    lat.deformed.assign(x)
    w = cs.lattice_world()
    expected = int(np.any((w < lo) | (w > hi), axis=1).sum())
    assert expected == 26
    assert sim.coupler.lattice_outside_domain("match") == 26
    assert sim.coupler.stats()["solids"]["match"]["lattice_outside_domain"] == 26


def test_a_solid_leaving_the_domain_is_reported_every_frame_and_warned_once(tmp_path):
    from sim.runner import Runner
    from sim.scene import load_scene

    # the match moved 2 cm along +x: its head pokes out of the domain's +x side
    scene = load_scene(MATCH, TINY + ["time.frames=3", "solids.match.pose.position=[0.02, 0.0, 0.0]"])
    runner = Runner(scene, str(tmp_path / "out"))
    with pytest.warns(RuntimeWarning, match=r"solid 'match': \d+ of its 84 FFD lattice vertices are outside"):
        runner.run()
    m = json.load(open(tmp_path / "out" / "run.json"))
    assert m["status"] == "complete" and len(m["warnings"]) == 1
    assert "frame 1" in m["warnings"][0]
    hi = np.asarray(m["grid"]["origin"]) + np.asarray(m["grid"]["shape"]) * m["grid"]["dx"]
    for f in m["frames"]:
        s = f["solids"]["match"]
        lat = np.asarray(s["lattice"])
        assert s["lattice_outside_domain"] == int((lat[:, 0] > hi[0]).sum()) > 0
        assert s["lattice_inverted_tets"] == 0 and s["lattice_min_volume_ratio"] > MIN_VOLUME_RATIO
        assert s["lattice_min_edge_ratio"] > MIN_INNER_EDGE and s["lattice_tets"] == 100


def test_a_lattice_that_cannot_be_kept_valid_stops_the_run_naming_solid_and_frame(tmp_path):
    from sim.runner import RunError, Runner
    from sim.scene import load_scene

    scene = load_scene(MATCH, TINY + ["time.frames=4"])
    runner = Runner(scene, str(tmp_path / "bad"))
    real = runner.sim.advance_frame

    def broken():
        rec = real()
        if rec["index"] == 2:   # a lattice the limiter could not save: inverted by hand, checked
            cs = runner.sim.coupler.solids["match"]
            x = cs.proxy.lattice.rest_np.copy()
            x[cs.proxy.lattice.vertex_index(10, 1, 1)] += [0.0, -0.004, -0.004]
            cs.proxy.lattice.deformed.assign(x)
            cs.proxy.tetmap.update()
            rec.update(runner.sim.stats())
        return rec

    runner.sim.advance_frame = broken
    with pytest.raises(RunError, match=r"FFD lattice of solid 'match' could not be kept valid at frame 2: "
                                       r"\d+ of its 100 tets inverted") as e:
        runner.run()
    assert e.value.exit_code == 1 and "frames 1..1 are intact" in str(e.value)
    m = json.load(open(tmp_path / "bad" / "run.json"))
    assert m["status"] == "failed" and [f["index"] for f in m["frames"]] == [1]
    assert "solid 'match'" in m["error"] and "frame 2" in m["error"]


def test_sheet_held_at_one_cell_keeps_folding_elsewhere(device):
    """One cell folded until the limiter holds it, then a second cell far across the sheet heated
    too: each update undoes the held cell's fold step (it would break a tet bound) but keeps the far
    cell's, whose strip does not reach the failing tets, so the sheet keeps folding behind a burn
    front instead of freezing at the first bound; the lattice stays valid throughout.

    Catches: a limiter that undoes the whole update whenever one tet fails (the far cell then never
    folds), or a per-cell undo that lets the held cell go on (a tet bound broken)."""
    lat = Lattice((0.0, 0.0, 0.0), (W, W, TH), kind="auto", sheet_dims=(8, 8), device=device)
    faces = FaceMap(lat)
    d = SheetDeformer(lat, faces, FFDParams(relax_iterations=16, alpha=1.0e-3))
    held, far = lat.cell_index(3, 3, 0), lat.cell_index(7, 7, 0)  # both even parity: strips along x
    t = np.full((lat.cell_count, 6), 300.0)
    t[held, 4], t[held, 5] = 900.0, 600.0
    faces.set_faces(t, np.zeros((lat.cell_count, 6)))
    for _ in range(60):
        d.update(0.05)
    assert d.limiter.read_limited() > 0                 # the held cell reached a bound
    a_held = d.amount.numpy()[held]
    assert 0.2 < a_held < math.pi / 4
    t[far, 4], t[far, 5] = 900.0, 600.0
    faces.set_faces(t, np.zeros((lat.cell_count, 6)))
    worst_ratio, worst_edge = np.inf, np.inf
    for _ in range(20):
        d.update(0.05)
        ratio, edge = host_quality(lat)
        worst_ratio, worst_edge = min(worst_ratio, ratio.min()), min(worst_edge, edge)
    amount = d.amount.numpy()
    # 0.3 rad/s for 0.05 s an update: the far cell folds freely (0.015 a step) until its own fold
    # meets a bound of the thin lattice (about 0.135 rad); an all-or-nothing undo leaves it at 0
    assert amount[far] > 0.1
    assert amount[held] == pytest.approx(a_held, abs=1e-6)
    assert worst_ratio > MIN_VOLUME_RATIO and worst_edge >= MIN_INNER_EDGE


@pytest.mark.parametrize("side", ["both", "edge"])
def test_sheet_revert_undoes_only_the_cells_whose_strips_reach_a_failing_cell(device, side):
    """``sheet_revert_cells`` with one failing cell, (1, 3), and three cells that folded this update:
    (2, 4) and (6, 4) fold about x (even parity) with their strips across rows 3-5, (4, 1) about y
    far from row 3's strip. Eq. 4's strips run the sheet's whole length, so with "both" (2, 4) and
    (6, 4) reach the failing cell and are undone; with "edge" (6, 4), nearer the x = W edge, moves
    only x beyond it and keeps its fold, while (2, 4) moves x = 0 .. 2 cells and is undone. (4, 1)
    keeps its fold either way.

    Catches: an edge fold whose revert pass still undoes the cells whose moving side does not reach
    the failing tets (the sheet then freezes at the first bound as before), or one that undoes too
    few (the failing cell's neighbour on the moving side kept)."""
    from coupling.ffd import kernels as K

    lat = Lattice((0.0, 0.0, 0.0), (W, W, TH), kind="auto", sheet_dims=(8, 8), device=device)
    nx, ny, _ = lat.dims
    bad = np.zeros(lat.cell_count, dtype=np.int32)
    bad[lat.cell_index(1, 3, 0)] = 1
    cells = {"near": lat.cell_index(2, 4, 0), "far": lat.cell_index(6, 4, 0), "across": lat.cell_index(4, 1, 0)}
    old = np.zeros(lat.cell_count, dtype=np.float32)
    new = old.copy()
    for c in cells.values():
        new[c] = 0.1
    amount = wp.array(new, dtype=float, device=device)
    limited = wp.zeros(1, dtype=wp.int32, device=device)
    wp.launch(K.sheet_revert_cells, lat.cell_count,
              [wp.array(bad, dtype=wp.int32, device=device), wp.array(old, dtype=float, device=device), amount,
               nx, ny, lat.cell_count, lat.normal_axis, 1.5 + 0.5, int(side == "edge"), limited], device=device)
    a = amount.numpy()
    kept = {k: bool(a[c] == np.float32(0.1)) for k, c in cells.items()}
    assert kept == {"near": False, "far": side == "edge", "across": True}
    assert int(limited.numpy()[0]) == 8 * (3 - sum(kept.values()))


def _corner_burn(device, side, steps=48, dt=0.1):
    """A burn spreading from the corner (0, 0) of an 8 x 8 sheet (8 cm, 2 mm thick, the shipped paper's
    FFD parameters): the cells within r = 1 + 0.5 t cells of the corner (t [s]) have a hotter top; per
    update the largest out-of-plane displacement [m] and the host's worst tet quality."""
    lat = Lattice((0.0, 0.0, 0.0), (W, W, TH), kind="auto", sheet_dims=(8, 8), device=device)
    faces = FaceMap(lat)
    d = SheetDeformer(lat, faces, FFDParams(alpha=3.0e-3, beta=20.0, temperature_threshold=400.0,
                                            max_rotation_rate=0.5, relax_iterations=16, fold_side=side))
    ij = np.array([(c % 8, c // 8) for c in range(lat.cell_count)], dtype=float) + 0.5
    r_cell = np.hypot(ij[:, 0], ij[:, 1])
    lift, worst = [], (np.inf, np.inf)
    for n in range(steps):
        t = np.full((lat.cell_count, 6), 300.0)
        burnt = r_cell < 1.0 + 0.5 * n * dt
        t[burnt, 4], t[burnt, 5] = 700.0, 500.0
        faces.set_faces(t, np.zeros((lat.cell_count, 6)))
        d.update(dt)
        lift.append(float(np.abs((lat.deformed_numpy() - lat.rest_np)[:, 2]).max()))
        ratio, edge = host_quality(lat)
        worst = (min(worst[0], float(ratio.min())), min(worst[1], edge))
    return np.asarray(lift), worst


def test_edge_fold_grows_with_the_burnt_area_where_eq4_freezes(device):
    """A burn spreading from a corner over 4.8 s (its radius from 1 to 3.4 cells). With fold_side =
    "edge" the sheet's lift keeps growing as the burnt margin widens: over the last 2.4 s it grows
    by more than half of what it had, and every 1.2 s it is higher than before; the lattice keeps its
    bounds. Eq. 4's two-sided fold ("both") lifts more at first and then freezes at the tet bounds
    (its lift over the last 2.4 s grows by less than a tenth).

    Catches: an edge fold that stops at the first bound as the two-sided one does, one that does not
    grow with the burnt cells, or one that breaks the lattice's bounds."""
    lift, (ratio, edge) = _corner_burn(device, "edge")
    assert lift[-1] > 1.5 * lift[23] > 0.0, lift
    assert np.all(np.diff(lift[11::12]) > 0.0), lift[11::12]
    assert ratio > MIN_VOLUME_RATIO and edge >= MIN_INNER_EDGE
    both, _ = _corner_burn(device, "both")
    assert both[23] > lift[23]
    assert both[-1] < 1.1 * both[23], both
