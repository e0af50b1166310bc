"""The paper's burning match, end to end at low resolution: it bends upward, its held end stays,
it never passes through itself, its mass falls; with the deformation off it stays straight."""
import json
import os

import numpy as np
import pytest

from sim.cli import main
from sim.output.vdb import read_grids

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENES = os.path.join(ROOT, "scenes")
# a quick version of the scenes: 24 cells of 2.5 mm along x (the match axis still on cell faces), a
# coarser solid grid, 1.5 s of burning
QUICK = ["domain.resolution=24", "domain.origin=[-0.0075,-0.015,-0.0125]", "domain.size=[0.06,0.045,0.025]", "solids.match.cell_size=0.0005", "time.frames=45", "time.max_substeps=10",
         "output.every=15"]


def run_scene(tmp_path, name, *extra):
    out = tmp_path / name
    args = ["run", os.path.join(SCENES, name + ".toml"), "--out", str(out)]
    for o in QUICK + list(extra):
        args += ["--set", o]
    assert main(args) == 0
    return out, json.load(open(out / "run.json"))


def stick_centres(frame, segments):
    lat = np.asarray(frame["solids"]["match"]["lattice"])
    layer = np.arange(len(lat)) % (segments + 1)
    return np.stack([lat[layer == s].mean(axis=0) for s in range(segments + 1)])


@pytest.fixture(scope="module")
def bend_run(tmp_path_factory):
    return run_scene(tmp_path_factory.mktemp("bend"), "match_bend", "ffd.alpha=4e-3")


def test_match_bends_upward_with_its_held_end_in_place(bend_run):
    out, m = bend_run
    frames = m["frames"]
    up = -np.asarray(m["scene"]["domain"]["gravity"]) / np.linalg.norm(m["scene"]["domain"]["gravity"])
    n = m["scene"]["solids"]["match"]["ffd"]["segments"]
    c0 = stick_centres(frames[0], n)
    rises = [f["solids"]["match"]["tip_rise"] for f in frames]
    width = m["scene"]["solids"]["match"]["shape"]["width"]
    # the free end (the head) rises above its start by a clear margin: half the stick's width
    assert max(rises) > 0.5 * width, rises
    assert rises[-1] > 0.5 * width
    last = stick_centres(frames[-1], n)
    assert (last[-1] - c0[-1]) @ up > 0.5 * width
    # the held end (the tail) stays put
    for f in frames:
        assert np.linalg.norm(stick_centres(f, n)[0] - c0[0]) < 1e-6
    # the bend is toward the hotter side: the faces of the head region are hotter on top
    assert frames[-1]["solids"]["match"]["bend_angle"] > 2.0


def test_match_never_passes_through_itself_and_loses_mass_monotonically(bend_run):
    out, m = bend_run
    n = m["scene"]["solids"]["match"]["ffd"]["segments"]
    width = m["scene"]["solids"]["match"]["shape"]["width"]
    masses = [f["solids"]["match"]["mass"] for f in m["frames"]]
    assert masses[-1] < masses[0]
    assert all(b <= a for a, b in zip(masses, masses[1:]))
    for f in m["frames"]:
        c = stick_centres(f, n)
        seg = np.linalg.norm(np.diff(c, axis=0), axis=1)
        d = np.linalg.norm(c[:, None] - c[None], axis=-1)
        far = np.abs(np.arange(n + 1)[:, None] - np.arange(n + 1)[None]) > 2
        # non-neighbouring parts of the axis stay more than a stick width apart, and no segment folds
        assert d[far].min() > width
        assert seg.min() > 0.5 * seg.max()
        s = f["solids"]["match"]
        assert s["fuel_injected_total"] == pytest.approx(s["fuel_released_total"], rel=1e-6)


def test_match_outputs_open(bend_run):
    import pyvista as pv

    out, m = bend_run
    written = [f for f in m["frames"] if f["files"]["vdb"]]
    assert written
    f = written[-1]
    grids = read_grids(str(out / f["files"]["vdb"]), m["grid"]["shape"])
    assert {"density", "temperature", "flame", "fuel", "velocity", "match"} <= set(grids)
    assert "LEVEL" in grids["match"][1]["class"].upper() and grids["match"][0].min() < 0.0
    mesh = pv.read(str(out / f["files"]["meshes"]["match"]["vtp"]))
    assert mesh.n_points > 0 and "temperature" in mesh.point_data
    ply = pv.read(str(out / f["files"]["meshes"]["match"]["ply"]))
    assert ply.n_points == mesh.n_points
    series = json.load(open(out / "meshes" / "match.vtp.series"))
    assert len(series["files"]) == len(written)


def test_match_no_bend_stays_straight_while_burning(tmp_path):
    out, m = run_scene(tmp_path, "match_no_bend", "ffd.alpha=4e-3")
    n = m["scene"]["solids"]["match"]["ffd"]["segments"]
    c0 = stick_centres(m["frames"][0], n)
    last = m["frames"][-1]
    assert np.abs(stick_centres(last, n) - c0).max() < 1e-9
    assert last["solids"]["match"]["bend_angle"] == pytest.approx(0.0, abs=1e-6)
    assert last["solids"]["match"]["mass_lost_total"] > 0.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["match_bend", "match_curl", "match_no_bend"])
def test_full_match_scenes(tmp_path, name):
    """The scenes as shipped (minutes each on the 2-core CPU): `make test-slow`."""
    out = tmp_path / name
    assert main(["run", os.path.join(SCENES, name + ".toml"), "--out", str(out)]) == 0
    m = json.load(open(out / "run.json"))
    s = m["frames"][-1]["solids"]["match"]
    width = m["scene"]["solids"]["match"]["shape"]["width"]
    assert s["mass"] < s["mass_initial"]
    assert s["fuel_injected_total"] == pytest.approx(s["fuel_released_total"], rel=1e-6)
    if name == "match_no_bend":
        assert s["bend_angle"] == pytest.approx(0.0, abs=1e-6)
    else:
        assert s["tip_rise"] > width


@pytest.mark.parametrize("name", ["match_bend", "match_curl", "match_no_bend"])
@pytest.mark.parametrize("resolution", [20, 40, 60])
def test_match_grids_are_mirror_symmetric_about_the_stick(name, resolution):
    """At the shipped resolution and at the halved and doubled cells the fluid grid has as many cells
    on either side of the match's axis across it (world z), the axis on a cell face or centre: the
    grid rounds its cell count, so the width has to be chosen for it. (At resolution 30 the 10.5-cell
    width rounds to 10 and the axis sits 5.25 cells from one wall; docs/physics.md, "Where the stick
    sits in the cells", says why the scenes keep it.)"""
    from sim import load_scene

    d = load_scene(os.path.join(SCENES, name + ".toml"), [f"domain.resolution={resolution}"]).domain
    dx = d.cell_size()
    nz = d.grid_shape()[2]
    axis_z = load_scene(os.path.join(SCENES, name + ".toml")).solids["match"].pose.position[2]
    below = (axis_z - d.origin[2]) / dx
    assert below == pytest.approx(nz - below, abs=1e-6), (below, nz)
    assert below == pytest.approx(round(2 * below) / 2, abs=1e-6)  # on a cell face or centre
