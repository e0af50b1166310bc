"""Char and the burn in a run's output: the meshes' per-vertex ``char``, the VDB's ``char_NAME`` grid,
the burn statistics in run.json (null where they do not apply), and their curves in ``firesim plot``.
The char physics is not needed: a short run gives the files, then char is set on the body by hand and
the frame's files are written again."""
import json
import os

import numpy as np
import pytest

from sim.output.meshes import read_ply
from sim.output.vdb import VDBUnavailable, import_openvdb
from sim.runner import Runner
from sim.scene import scene_from_dict

try:
    import_openvdb()
    HAVE_VDB = True
except VDBUnavailable:
    HAVE_VDB = False

L = 0.02  # match length [m]


def _scene():
    return scene_from_dict({
        "name": "burn",
        "device": "cpu",
        "domain": {"size": [0.04, 0.0225, 0.0225], "origin": [-0.01, -0.01125, -0.01125], "resolution": 16},
        "time": {"fps": 30, "frames": 1, "max_substeps": 2},
        "ffd": {"kind": "stick", "segments": 4},
        "solids": {"match": {
            "cell_size": 0.0005,
            "shape": {"kind": "match", "length": L, "width": 0.002, "head_radius": 0.0},
            "pose": {"kind": "held", "held_end": "tail"},
        }},
        "output": {"vdb": HAVE_VDB},
    })


@pytest.fixture
def burn_run(tmp_path):
    """A fresh one-frame run per test (the tests rewrite its files): (runner, directory, manifest)."""
    out = str(tmp_path / "run")
    runner = Runner(_scene(), out)
    manifest = runner.run()
    return runner, out, manifest


def test_run_json_has_the_burn_statistics_with_nulls(burn_run):
    _, out, _ = burn_run
    with open(os.path.join(out, "run.json")) as fh:
        text = fh.read()
    s = json.loads(text)["frames"][0]["solids"]["match"]
    assert {"charred_area", "pyrolysing_area", "burn_front", "charred_length"} <= set(s)
    # cold and virgin after one frame: nothing charred or pyrolysing, so no front (JSON null)
    assert s["burn_front"] is None and '"burn_front": null' in text
    assert s["charred_area"] == 0.0 and s["pyrolysing_area"] == 0.0 and s["charred_length"] == 0.0


def test_meshes_carry_char(burn_run):
    import pyvista as pv

    runner, out, m = burn_run
    files = m["frames"][0]["files"]["meshes"]["match"]
    vtp = pv.read(os.path.join(out, files["vtp"]))
    verts, faces, arrays = read_ply(os.path.join(out, files["ply"]))
    assert set(arrays) == {"temperature", "char", "vx", "vy", "vz"}
    assert len(verts) == vtp.n_points > 0 and len(faces) == vtp.n_cells
    assert np.allclose(verts, vtp.points, atol=1e-7)
    assert "char" in vtp.point_data and "temperature" in vtp.point_data
    assert np.all(vtp.point_data["char"] == 0.0) and np.all(arrays["char"] == 0.0)  # virgin
    assert np.allclose(arrays["temperature"], vtp.point_data["temperature"])

    # the head half charred by hand, the frame's files written again
    body = runner.sim.bodies["match"]
    body.char.assign((body.cell_centers()[..., 0] > 0.5 * L).astype(np.float32))
    files = runner._write_files(1)
    vtp = pv.read(os.path.join(out, files["meshes"]["match"]["vtp"]))
    verts, faces, arrays = read_ply(os.path.join(out, files["meshes"]["match"]["ply"]))
    # held by the tail along +x and hardly deformed: world x ~ local x
    for x, c in ((np.asarray(vtp.points)[:, 0], vtp.point_data["char"]), (verts[:, 0], arrays["char"])):
        assert np.all(c[x > 0.5 * L + 0.002] > 0.99) and np.all(c[x < 0.5 * L - 0.002] < 0.01)
        assert np.all((c >= 0.0) & (c <= 1.0))


@pytest.mark.skipif(not HAVE_VDB, reason="OpenVDB's Python module is not importable")
def test_vdb_char_grid(burn_run):
    from sim.output.vdb import read_grids

    runner, out, m = burn_run
    shape = m["grid"]["shape"]
    grids = read_grids(os.path.join(out, m["frames"][0]["files"]["vdb"]), shape)
    assert "char_match" in grids and "FOG" in grids["char_match"][1]["class"].upper()
    assert np.all(grids["char_match"][0] == 0.0)  # virgin
    # charred by hand: 1 inside the solid, 0 outside
    body = runner.sim.bodies["match"]
    body.char.assign(np.ones(body.shape, np.float32))
    files = runner._write_files(1)
    grids = read_grids(os.path.join(out, files["vdb"]), shape)
    char, meta = grids["char_match"]
    phi = runner.sim.coupler.solids["match"].world_phi.numpy()  # the solid's level set on the fluid grid
    dx = m["grid"]["dx"]
    assert meta["voxel_size"] == pytest.approx((dx, dx, dx))
    inside, outside = phi < -0.25 * dx, phi > 0.25 * dx
    assert inside.sum() >= 4 and outside.sum() > 0.9 * phi.size
    assert np.all(char[inside] == 1.0) and np.all(char[outside] == 0.0)
    # the grid list in the scene turns it off
    runner.scene.output.grids = [g for g in runner.scene.output.grids if g != "char"]
    try:
        files = runner._write_files(1)
    finally:
        runner.scene.output.grids.append("char")
    assert "char_match" not in read_grids(os.path.join(out, files["vdb"]), shape) and \
        "match" in read_grids(os.path.join(out, files["vdb"]), shape)
