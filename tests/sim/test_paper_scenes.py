"""The paper's burning sheet, end to end (Melek & Keyser, section 5, fig. 8 and 9).

At low resolution (5.7 mm fluid cells, 3 s of burning): paper_crumple leaves its plane by a
clear margin, toward its hotter upper side, while it loses mass monotonically with closed fuel
books; paper_no_crumple burns the same way with a flat lattice; the largest lattice edge stretch
stays within a bound with the spring relaxation, and without it (paper_no_relax) the most
stretched edge lies on the lattice's border (fig. 9's corners; the full scene stretches it past
twice the springs' limit). Every run's VDB and meshes open. The full-size scenes are the slow
suite (``make test-slow``).
"""
import json
import os

import numpy as np
import pytest

from sim.cli import main
from sim.output.vdb import read_grids
from sim.scene import load_scene, to_dict

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENES = os.path.join(ROOT, "scenes")
PAPER = ("paper_crumple", "paper_no_crumple", "paper_no_relax")
# a quick version of the scenes: 5.7 mm fluid cells, at most 4 substeps, 3 s of burning (the
# sheet's own grid is unchanged: 0.5 mm cells, 2 through its 1 mm thickness); the sheet curls as its
# burnt margin widens (fold_side = "edge"), so it needs the burn's first 3 s to curl clearly
QUICK = ["domain.resolution=21", "time.max_substeps=4", "time.frames=90", "output.every=30"]

#: Bound of the largest lattice edge stretch |l|/l0 - 1 with the scenes' spring relaxation (16
#: Jacobi iterations, max_stretch 0.1): docs/ffd.md measures 0.34 for the worst case the FFD
#: parameters allow (every cell of an 8 x 8 sheet at the largest fold, pi/4), so 0.4 holds for
#: any burn (0.10 with the scenes' fold_side = "edge"); without relaxation the full 6 s scene
#: stretches its edges 0.37 (fig. 9). The quick runs' 3 s stretch the edges 0.06, below the springs'
#: max_stretch, with and without relaxation alike.
STRETCH_BOUND = 0.4
#: The sheet leaves its plane by more than this fraction of its smaller side (3 mm of 6 cm);
#: measured: 4.2 mm at low resolution (3 s), 12.3 mm in the full scene (6 s). The fold comes from the
#: top burning hotter than the underside (the scenes' flame_underside_share 0.5): with a share of 1
#: the full scene rose 0.4 mm by 3 s.
OUT_OF_PLANE_FRACTION = 0.05


def run_scene(out, name, extra=()):
    args = ["run", os.path.join(SCENES, name + ".toml"), "--out", str(out), "--force"]
    for o in list(extra):
        args += ["--set", o]
    assert main(args) == 0
    return out, json.load(open(out / "run.json"))


@pytest.fixture(scope="module")
def quick_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("paper")
    return {name: run_scene(base / name, name, QUICK) for name in PAPER}


# -- helpers --------------------------------------------------------------------------------------
def sheet(frame):
    return frame["solids"]["sheet"]


def sheet_geometry(m):
    """(N, M) lattice cells, (size_x, size_y) [m] of the sheet, from the run's resolved scene."""
    s = m["scene"]["solids"]["sheet"]
    return tuple(s["ffd"]["sheet_dims"]), (s["shape"]["size_x"], s["shape"]["size_y"])


def edge_stretch(lattice, dims, size):
    """(largest axis-edge stretch |l|/l0 - 1, whether that edge lies on the lattice border) of an
    N x M x 1 sheet lattice; l0 = size / cells (the rest lattice spans the sheet's local bounds).
    Vertex v(i, j, k) = i + (N+1) (j + (M+1) k); the thickness edges keep their length by
    construction (both layers move alike) and are left out."""
    nx, ny = dims
    v = np.asarray(lattice, dtype=np.float64).reshape(2, ny + 1, nx + 1, 3)  # [k, j, i]
    si = np.linalg.norm(v[:, :, 1:] - v[:, :, :-1], axis=-1) / (size[0] / nx) - 1.0  # [k, j, i]
    sj = np.linalg.norm(v[:, 1:, :] - v[:, :-1, :], axis=-1) / (size[1] / ny) - 1.0  # [k, j, i]
    if si.max() >= sj.max():
        _, j, _ = np.unravel_index(np.argmax(si), si.shape)
        border = j in (0, ny)  # an edge along i on the first or last row
        return float(si.max()), bool(border)
    _, _, i = np.unravel_index(np.argmax(sj), sj.shape)
    return float(sj.max()), bool(i in (0, nx))


def igniter_box_burnable_mass(m):
    """Burnable mass [kg] of the (flat, horizontal) sheet inside the igniter's box: what the burn
    could lose without spreading beyond the flame that lit it."""
    sc = m["scene"]
    s = sc["solids"]["sheet"]
    ig = next(iter(sc["ignition"].values()))
    lo = np.asarray(ig["center"]) - 0.5 * np.asarray(ig["size"])
    hi = np.asarray(ig["center"]) + 0.5 * np.asarray(ig["size"])
    # world footprint of the sheet: x in [px, px + size_x], z in [pz - size_y, pz] (pose: -90 deg
    # about x maps local y to world -z)
    px, _, pz = s["pose"]["position"]
    x = max(0.0, min(hi[0], px + s["shape"]["size_x"]) - max(lo[0], px))
    z = max(0.0, min(hi[2], pz) - max(lo[2], pz - s["shape"]["size_y"]))
    mat = s["material"]
    grammage = mat["density"] * s["shape"]["thickness"]
    return x * z * grammage * (1.0 - mat["char_fraction"])


def ignited_reach(out, m, frame):
    """Largest in-plane (world x-z) distance [m] from the igniter's centre of the mesh vertices at or
    above the paper's ignition temperature in ``frame``'s VTP."""
    import pyvista as pv

    sc = m["scene"]
    ig = np.asarray(next(iter(sc["ignition"].values()))["center"])
    mesh = pv.read(str(out / frame["files"]["meshes"]["sheet"]["vtp"]))
    T = np.asarray(mesh.point_data["temperature"])
    X = np.asarray(mesh.points)
    hot = T >= sc["solids"]["sheet"]["material"]["ignition_temperature"]
    d = np.hypot(X[:, 0] - ig[0], X[:, 2] - ig[2])
    return float(d[hot].max(initial=0.0))


def check_burn_books(m):
    """Mass falls monotonically and visibly; mass + lost = initial; fuel injected = released; the fuel
    is fuel_yield of the burnable mass lost: of all the mass lost but the char that oxidised, at most
    char_fraction of the initial mass."""
    frames = m["frames"]
    masses = [sheet(f)["mass"] for f in frames]
    assert all(b <= a for a, b in zip(masses, masses[1:])), masses
    first = sheet(frames[0])
    assert masses[-1] < first["mass_initial"] * 0.995  # more than 0.5 % of the sheet is gone
    for f in frames:
        s = sheet(f)
        assert s["mass"] == pytest.approx(s["mass_initial"] - s["mass_lost_total"], rel=1e-9, abs=1e-15)
        assert s["fuel_injected_total"] == pytest.approx(s["fuel_released_total"], rel=1e-6, abs=1e-15)
        mat = m["scene"]["solids"]["sheet"]["material"]
        y, lost = mat["fuel_yield"], s["mass_lost_total"]
        assert y * (lost - mat["char_fraction"] * s["mass_initial"]) * (1 - 1e-6) <= s["fuel_released_total"]
        assert s["fuel_released_total"] <= y * lost * (1 + 1e-6) + 1e-15
    assert sheet(frames[-1])["fuel_released_total"] > 0.0
    assert any(sheet(f)["burning"] for f in frames)


def check_spread(out, m):
    """The flame spreads from the corner: far more mass is lost than the paper inside the igniter's
    box holds, and the ignited region grows beyond that box."""
    last = sheet(m["frames"][-1])
    assert last["mass_lost_total"] > 1.2 * igniter_box_burnable_mass(m)
    written = [f for f in m["frames"] if f["files"]["meshes"]]
    reach = [ignited_reach(out, m, f) for f in written]
    ig = next(iter(m["scene"]["ignition"].values()))
    half_diagonal = 0.5 * float(np.hypot(ig["size"][0], ig["size"][2]))
    assert max(reach) > half_diagonal + 0.004, reach  # 4 mm beyond the igniter's box


def check_outputs(out, m):
    """The VDB frames open (fluid grids and the sheet's level set) and so do the meshes."""
    import pyvista as pv

    written = [f for f in m["frames"] if f["files"]["vdb"]]
    assert written
    for f in (written[0], written[-1]):
        grids = read_grids(str(out / f["files"]["vdb"]), m["grid"]["shape"])
        assert {"density", "temperature", "flame", "fuel", "velocity", "sheet"} <= set(grids)
        phi, meta = grids["sheet"]
        # the 1 mm sheet is thinner than a fluid cell: its world level set holds negative values only
        # where a fluid cell centre falls inside the (deformed) sheet, so only its kind is checked
        assert "LEVEL" in meta["class"].upper() and np.isfinite(phi).all()
        assert phi.max() <= 3.0 * m["grid"]["dx"] * (1 + 1e-5)  # clipped to 3 fluid cells
        if f is written[0]:  # the first written frame is inside the igniter's window: a flame
            assert grids["temperature"][0].max() > m["scene"]["fluid"]["ignition_temperature"]
        mesh = pv.read(str(out / f["files"]["meshes"]["sheet"]["vtp"]))
        assert mesh.n_points > 0 and mesh.n_cells > 0 and "temperature" in mesh.point_data
        ply = pv.read(str(out / f["files"]["meshes"]["sheet"]["ply"]))
        assert ply.n_points == mesh.n_points
    series = json.load(open(out / "meshes" / "sheet.vtp.series"))
    assert len(series["files"]) == len([f for f in m["frames"] if f["files"]["meshes"]])


def check_crumples(m):
    """The sheet leaves its plane by a clear margin, toward its hotter (upper, flame) side."""
    dims, size = sheet_geometry(m)
    margin = OUT_OF_PLANE_FRACTION * min(size)
    frames = m["frames"]
    oop = [sheet(f)["out_of_plane"] for f in frames]
    assert max(oop) > margin, oop
    assert sheet(frames[-1])["lattice_kind"] == "sheet"
    up = -np.asarray(m["scene"]["domain"]["gravity"], dtype=float)
    up /= np.linalg.norm(up)
    rest = np.asarray(sheet(frames[0])["lattice"])
    rise = [float(((np.asarray(sheet(f)["lattice"]) - rest) @ up).max()) for f in frames]
    assert max(rise) > margin, rise


# -- the scenes themselves ------------------------------------------------------------------------
def test_three_paper_scenes_are_one_burn():
    """paper_no_crumple and paper_no_relax differ from paper_crumple only in the FFD key they
    exist to change: the same sheet, material, flame and air."""
    base = to_dict(load_scene(os.path.join(SCENES, "paper_crumple.toml")))

    def diff(a, b, path=""):
        if isinstance(a, dict) and isinstance(b, dict):
            out = []
            for k in sorted(set(a) | set(b)):
                out += diff(a.get(k), b.get(k), f"{path}.{k}" if path else k)
            return out
        return [] if a == b else [path]

    for name, keys in (("paper_no_crumple", {"ffd.enabled", "solids.sheet.ffd.enabled"}),
                       ("paper_no_relax", {"ffd.relax_iterations", "solids.sheet.ffd.relax_iterations"})):
        other = to_dict(load_scene(os.path.join(SCENES, name + ".toml")))
        changed = set(diff(base, other)) - {"name"}
        assert changed and changed <= keys, (name, changed)
    # the stated thickness rule: a 1 mm sheet with paper's grammage (80 g/m^2)
    s = base["solids"]["sheet"]
    assert s["material"]["density"] * s["shape"]["thickness"] == pytest.approx(0.080)
    up = -np.asarray(base["domain"]["gravity"]) / np.linalg.norm(base["domain"]["gravity"])
    assert s["pose"]["rotation"][:3] == [1.0, 0.0, 0.0] and abs(s["pose"]["rotation"][3]) == 90.0
    # the rest normal (local +z) turned by the pose points up: the sheet lies flat
    a = np.radians(s["pose"]["rotation"][3])
    normal = np.array([0.0, -np.sin(a), np.cos(a)])  # R_x(a) e_z
    assert normal @ up == pytest.approx(1.0)


# -- low resolution -------------------------------------------------------------------------------
def test_paper_crumple_leaves_its_plane_while_burning(quick_runs):
    out, m = quick_runs["paper_crumple"]
    check_crumples(m)
    check_burn_books(m)


def test_paper_no_crumple_stays_flat_while_decomposing(quick_runs):
    out, m = quick_runs["paper_no_crumple"]
    frames = m["frames"]
    rest = np.asarray(sheet(frames[0])["lattice"])
    for f in frames:
        assert sheet(f)["out_of_plane"] == pytest.approx(0.0, abs=1e-9)
        assert np.abs(np.asarray(sheet(f)["lattice"]) - rest).max() < 1e-9
    assert edge_stretch(rest, *sheet_geometry(m))[0] == pytest.approx(0.0, abs=1e-5)
    check_burn_books(m)
    check_spread(out, m)


def test_relaxation_bounds_the_edge_stretch(quick_runs):
    _, m = quick_runs["paper_crumple"]
    _, m0 = quick_runs["paper_no_relax"]
    with_relax = [edge_stretch(sheet(f)["lattice"], *sheet_geometry(m))[0] for f in m["frames"]]
    without = [edge_stretch(sheet(f)["lattice"], *sheet_geometry(m0)) for f in m0["frames"]]
    assert max(with_relax) < STRETCH_BOUND, with_relax
    worst = max(without)
    # 3 s into the burn the edges stretch 6 %, short of the springs' max_stretch (10 %), so the
    # relaxation has not engaged yet and the two lattices stretch alike; the relaxation never
    # stretches an edge further (the full scene's 6 s takes the unrelaxed edges past twice
    # max_stretch: test_full_paper_no_relax)
    assert max(with_relax) <= worst[0] + 1e-3, (worst, max(with_relax))
    assert worst[0] > 0.02, worst  # the fold does stretch the edges
    assert worst[1], "the most stretched edge of the unrelaxed lattice is on its border (fig. 9)"
    # without relaxation the sheet still crumples and burns like the relaxed one
    check_crumples(m0)
    check_burn_books(m0)


@pytest.mark.parametrize("name", PAPER)
def test_paper_outputs_open(quick_runs, name):
    out, m = quick_runs[name]
    check_outputs(out, m)


# -- full size (slow) -----------------------------------------------------------------------------
def _full(tmp_path, name):
    # deselected by default (pyproject: -m 'not slow'); `make test-slow` runs them
    return run_scene(tmp_path / name, name)


@pytest.mark.slow
def test_full_paper_crumple(tmp_path):
    out, m = _full(tmp_path, "paper_crumple")
    check_crumples(m)
    check_burn_books(m)
    check_spread(out, m)
    # the fold grows with the burnt area: from 2 s to the end (6 s) the sheet leaves its plane by half
    # as much again at least (measured 2.0 -> 12.3 mm; eq. 4's two-sided fold froze at 16.7 mm from 1.7 s)
    t = np.array([f["time"] for f in m["frames"]])
    oop = np.array([sheet(f)["out_of_plane"] for f in m["frames"]])
    area = np.array([sheet(f)["charred_area"] for f in m["frames"]])
    at2 = int(np.argmin(np.abs(t - 2.0)))
    assert oop[-1] > 1.5 * oop[at2] > 0.0 and area[-1] > 2.0 * area[at2], (oop[at2], oop[-1], area[at2], area[-1])
    stretch = [edge_stretch(sheet(f)["lattice"], *sheet_geometry(m))[0] for f in m["frames"]]
    assert max(stretch) < STRETCH_BOUND, stretch
    check_outputs(out, m)


@pytest.mark.slow
def test_full_paper_no_crumple(tmp_path):
    out, m = _full(tmp_path, "paper_no_crumple")
    for f in m["frames"]:
        assert sheet(f)["out_of_plane"] == pytest.approx(0.0, abs=1e-9)
    check_burn_books(m)
    check_spread(out, m)
    check_outputs(out, m)


@pytest.mark.slow
def test_full_paper_no_relax(tmp_path):
    out, m = _full(tmp_path, "paper_no_relax")
    without = [edge_stretch(sheet(f)["lattice"], *sheet_geometry(m)) for f in m["frames"]]
    worst = max(without)
    # without the springs the curled margin's edges stretch past twice the springs' max_stretch
    # (measured 0.37 by 6 s at a 4 ms step, the relaxed scene 0.10; fig. 9)
    limit = m["scene"]["solids"]["sheet"]["ffd"]["max_stretch"]
    assert worst[0] > 2.0 * limit, without
    check_crumples(m)
    check_burn_books(m)
    check_outputs(out, m)
