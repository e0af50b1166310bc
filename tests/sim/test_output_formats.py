"""The frame files as an artist's tools read them: the VDB's backgrounds, pruning, metadata and the
solid's narrow-band level set at its own cell size; the meshes' outward winding, per-vertex velocity
and frame time (VTP ``TimeValue``, PLY ``vx vy vz`` and its time comment). Small runs (16 fluid
cells across, a 2 cm match in 0.5 mm cells, a few frames)."""
import json
import os

import numpy as np
import pytest
from test_burn_output import HAVE_VDB, L

import sim
from coupling.coupler import signed_volume
from sim.output.meshes import ply_time, read_ply
from sim.runner import Runner
from sim.scene import scene_from_dict

AMBIENT = 300.0  # K: not the default 293.15, so the temperature background is seen to come from the scene
CELL = 0.0005  # m: the solid's cell size
WIDTH = 0.002  # m: the stick's square cross-section
SPEED = 0.03  # m/s: the scripted pose's speed along +x

needs_vdb = pytest.mark.skipif(not HAVE_VDB, reason="OpenVDB's Python module is not importable")


def _scene(name, pose, frames=3, ignition=None):
    return scene_from_dict({
        "name": name,
        "device": "cpu",
        "domain": {"size": [0.04, 0.0225, 0.0225], "origin": [-0.01, -0.01125, -0.01125], "resolution": 16,
                   "ambient_temperature": AMBIENT},
        "time": {"fps": 30, "frames": frames, "max_substeps": 2},
        "ffd": {"kind": "stick", "segments": 4},
        "ignition": ignition or {},
        "solids": {"match": {
            "cell_size": CELL, "initial_temperature": AMBIENT,
            "shape": {"kind": "match", "length": L, "width": WIDTH, "head_radius": 0.0, "profile": "square"},
            "pose": pose,
        }},
        "output": {"vdb": HAVE_VDB},
    })


@pytest.fixture(scope="module")
def held_run(tmp_path_factory):
    """A held match with a hot box of gas beside its head (no solid heating): (runner, dir, manifest)."""
    out = str(tmp_path_factory.mktemp("held") / "run")
    ignition = {"box": {"center": [0.025, 0.0, 0.0], "size": [0.006, 0.006, 0.006], "temperature": 900.0}}
    runner = Runner(_scene("held", {"kind": "held", "held_end": "tail"}, ignition=ignition), out)
    return runner, out, runner.run()


@pytest.fixture(scope="module")
def moving_run(tmp_path_factory):
    """A cold match carried along +x at SPEED by a scripted pose: (dir, manifest)."""
    out = str(tmp_path_factory.mktemp("moving") / "run")
    pose = {"kind": "scripted", "keyframes": [{"time": 0.0, "position": [0.0, 0.0, 0.0]},
                                              {"time": 1.0, "position": [SPEED, 0.0, 0.0]}]}
    return out, Runner(_scene("moving", pose), out).run()


def _last(manifest):
    return manifest["frames"][-1]


# -- VDB -----------------------------------------------------------------------------------------
def _vdb(out, frame):
    from sim.output.vdb import import_openvdb

    vdb = import_openvdb()
    grids, file_md = vdb.readAll(os.path.join(out, frame["files"]["vdb"]))
    return vdb, {g.name: g for g in grids}, file_md


@needs_vdb
def test_temperature_background_is_the_ambient_temperature(held_run):
    from sim.output.vdb import read_grids

    _, out, m = held_run
    f = _last(m)
    vdb, grids, _ = _vdb(out, f)
    T = grids["temperature"]
    assert T.background == pytest.approx(AMBIENT, rel=1e-6)
    # the hot box is stored, the ambient air is not: most voxels inactive, read back as ambient
    n = int(np.prod(m["grid"]["shape"]))
    assert 0 < T.activeVoxelCount() < 0.5 * n
    assert all(abs(v - AMBIENT) > 1e-6 * AMBIENT for v in (x.value for x in T.citerOnValues()))
    dense = read_grids(os.path.join(out, f["files"]["vdb"]), m["grid"]["shape"])["temperature"][0]
    assert dense.max() > 600.0 and np.median(dense) == pytest.approx(AMBIENT, rel=1e-5)
    # the other fog grids keep 0
    for name in ("density", "flame", "fuel", "char_match"):
        assert grids[name].background == 0.0


@needs_vdb
def test_metadata_on_the_file_and_every_grid(held_run):
    _, out, m = held_run
    f = _last(m)
    _, grids, file_md = _vdb(out, f)
    want = {"scene": "held", "frame": f["index"], "firesim_version": sim.__version__}
    for md in [file_md] + [g.metadata for g in grids.values()]:
        assert {k: md[k] for k in want} == want
        assert md["time"] == pytest.approx(f["time"], rel=1e-12) and md["time"] == pytest.approx(3 / 30.0)
    units = {"density": "kg/m^3", "temperature": "K", "flame": "1", "fuel": "kg/m^3", "velocity": "m/s",
             "match": "m", "char_match": "1"}
    assert set(units) == set(grids)
    assert {n: grids[n].metadata["units"] for n in units} == units


@needs_vdb
def test_fog_grids_hold_no_zeros_or_denormals(held_run):
    """Values of 1e-45 (denormals) and 1e-31 set by hand into the smoke are pruned; real smoke stays."""
    runner, out, m = held_run
    index = _last(m)["index"]
    d = np.zeros(runner.sim.grid.shape, np.float32)
    d[2, 2, 2], d[3, 3, 3], d[4, 4, 4], d[5, 5, 5] = 1e-45, 1e-31, 0.5, 0.5 * (1 + 1e-9)
    saved = runner.sim.fluid.density.numpy().copy()
    runner.sim.fluid.density.assign(d)
    try:
        files = runner._write_files(index)
    finally:
        runner.sim.fluid.density.assign(saved)
    vdb, grids, _ = _vdb(out, {"files": files})
    assert grids["density"].activeVoxelCount() == 2  # the two 0.5s
    for name in ("density", "flame", "fuel", "char_match"):
        vals = [x.value for x in grids[name].citerOnValues()]
        assert all(abs(v) >= 1e-30 for v in vals), name
    speeds = [np.linalg.norm(x.value) for x in grids["velocity"].citerOnValues()]
    assert speeds and min(speeds) > 0.0


@needs_vdb
def test_solid_level_set_is_a_narrow_band_at_the_solid_cell_size(held_run):
    from scipy.spatial import cKDTree

    _, out, m = held_run
    f = _last(m)
    vdb, grids, _ = _vdb(out, f)
    g = grids["match"]
    assert g.gridClass == vdb.GridClass.LEVEL_SET
    assert g.transform.voxelSize() == pytest.approx((CELL,) * 3, rel=1e-9)
    band = g.background
    assert band == pytest.approx(3 * CELL, rel=1e-6)
    lo, hi = g.evalActiveVoxelBoundingBox()
    dims = tuple(int(h - l + 1) for l, h in zip(lo, hi))
    phi = np.zeros(dims, np.float32)
    g.copyToArray(phi, ijk=lo)
    active = np.array([x.value for x in g.citerOnValues()])
    # a band on both sides: active voxels outside (> 0) and inside (< 0), none beyond the band
    assert (active > 0.5 * CELL).sum() > 100 and (active < -0.5 * CELL).sum() > 20
    assert np.all(np.abs(active) < band)
    # voxel centres in the world (the grid's own transform)
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in dims], indexing="ij"), axis=-1) + np.asarray(lo)
    centres = np.array([g.transform.indexToWorld(tuple(map(float, c))) for c in idx.reshape(-1, 3)]).reshape(
        dims + (3,))
    # on the stick's axis, halfway along, phi is minus the half width (a 2 mm square, held along +x)
    mid = np.argmin(np.linalg.norm(centres - np.array([0.5 * L, 0.0, 0.0]), axis=-1))
    assert phi.reshape(-1)[mid] == pytest.approx(-0.5 * WIDTH, abs=0.5 * CELL)
    # the zero crossing lies within one solid cell of the mesh surface (sampled densely)
    verts, faces, _ = read_ply(os.path.join(out, f["files"]["meshes"]["match"]["ply"]))
    w = np.array([(a, b, 1 - a - b) for a in np.linspace(0, 1, 7) for b in np.linspace(0, 1, 7) if a + b <= 1])
    tri = verts[faces]  # (F, 3, 3)
    samples = np.einsum("sk,fkd->fsd", w, tri).reshape(-1, 3)
    tree = cKDTree(samples)
    crossings = []
    for ax in range(3):
        a = np.moveaxis(phi, ax, 0)
        c = np.moveaxis(centres, ax, 0)
        s = (a[:-1] < 0) != (a[1:] < 0)
        t = a[:-1][s] / (a[:-1][s] - a[1:][s])
        crossings.append(c[:-1][s] + t[:, None] * (c[1:][s] - c[:-1][s]))
    crossings = np.concatenate(crossings)
    assert len(crossings) > 200
    dist, _ = tree.query(crossings)
    assert dist.max() < CELL, dist.max()
    # and the band covers the whole surface: every mesh vertex has a voxel within one cell
    assert cKDTree(centres.reshape(-1, 3)).query(verts)[0].max() < CELL


@needs_vdb
def test_level_set_follows_a_moving_solid(moving_run):
    out, m = moving_run
    vdb, grids, _ = _vdb(out, _last(m))
    g = grids["match"]
    lo, hi = g.evalActiveVoxelBoundingBox()
    x_lo = g.transform.indexToWorld(tuple(map(float, lo)))[0]
    x_hi = g.transform.indexToWorld(tuple(map(float, hi)))[0]
    shift = SPEED * _last(m)["time"]  # 3 mm after 0.1 s
    assert x_lo == pytest.approx(shift - 3 * CELL, abs=1.5 * CELL)
    assert x_hi == pytest.approx(shift + L + 3 * CELL, abs=1.5 * CELL)


# -- meshes --------------------------------------------------------------------------------------
def test_meshes_are_wound_outward(held_run):
    import pyvista as pv

    _, out, m = held_run
    files = _last(m)["files"]["meshes"]["match"]
    verts, faces, _ = read_ply(os.path.join(out, files["ply"]))
    vol = signed_volume(verts, faces)
    assert vol > 0 and vol == pytest.approx(L * WIDTH * WIDTH, rel=0.1)
    vtp = pv.read(os.path.join(out, files["vtp"]))
    tris = np.asarray(vtp.faces).reshape(-1, 4)[:, 1:]
    assert signed_volume(vtp.points, tris) == pytest.approx(vol, rel=1e-6)
    # outward: a face's normal points away from the stick's axis
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    c = tri.mean(axis=1)
    side = (c[:, 0] > 0.002) & (c[:, 0] < L - 0.002)  # away from the ends
    radial = c[side] * np.array([0.0, 1.0, 1.0])
    assert np.all(np.einsum("ij,ij->i", n[side], radial) > 0)


def test_vtp_and_ply_carry_the_frame_time_and_velocity(held_run):
    import pyvista as pv

    _, out, m = held_run
    for f in m["frames"]:
        files = f["files"]["meshes"]["match"]
        vtp = pv.read(os.path.join(out, files["vtp"]))
        assert "TimeValue" in vtp.field_data and vtp.field_data["TimeValue"][0] == pytest.approx(f["time"], rel=1e-12)
        assert ply_time(os.path.join(out, files["ply"])) == pytest.approx(f["time"], rel=1e-12)
        verts, faces, arrays = read_ply(os.path.join(out, files["ply"]))
        assert set(arrays) == {"temperature", "char", "vx", "vy", "vz"}
        v = np.stack([arrays["vx"], arrays["vy"], arrays["vz"]], axis=1)
        assert vtp.point_data["velocity"].shape == (len(verts), 3)
        assert np.allclose(vtp.point_data["velocity"], v, atol=1e-7)
    series = json.load(open(os.path.join(out, "meshes", "match.vtp.series")))
    assert [e["time"] for e in series["files"]] == [f["time"] for f in m["frames"]]


def test_velocity_is_zero_for_a_held_cold_match(held_run):
    _, out, m = held_run
    _, _, arrays = read_ply(os.path.join(out, _last(m)["files"]["meshes"]["match"]["ply"]))
    speed = np.sqrt(arrays["vx"] ** 2 + arrays["vy"] ** 2 + arrays["vz"] ** 2)
    assert len(speed) > 100 and speed.max() < 1e-6


def test_velocity_is_the_scripted_pose_motion(moving_run):
    out, m = moving_run
    (a, b) = m["frames"][-2:]
    va, fa, _ = read_ply(os.path.join(out, a["files"]["meshes"]["match"]["ply"]))
    vb, fb, arrays = read_ply(os.path.join(out, b["files"]["meshes"]["match"]["ply"]))
    v = np.stack([arrays["vx"], arrays["vy"], arrays["vz"]], axis=1)
    assert np.allclose(v, [SPEED, 0.0, 0.0], atol=1e-3 * SPEED)
    # and the vertices moved by it: the same cold mesh, shifted by SPEED * dt between the frames
    assert np.array_equal(fa, fb)
    step = (vb - va) / (b["time"] - a["time"])
    assert np.allclose(step, v, atol=1e-3)
    # at the frame's time: x runs from SPEED * t (the tail) to SPEED * t + L
    assert vb[:, 0].min() == pytest.approx(SPEED * b["time"], abs=1e-6)


@needs_vdb
def test_level_set_interior_beyond_the_band_reads_inside(tmp_path):
    """A thick solid (a sphere of radius 12 voxels): only the band is active, and the voxels deeper
    inside read -band (OpenVDB's signed flood fill), those far outside +band."""
    from sim.output.vdb import LevelSetGrid, import_openvdb, write_frame

    h, r, band = 0.001, 0.012, 0.003
    n = 40
    c = (np.arange(n) + 0.5) * h - 0.02
    X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
    phi = np.clip(np.sqrt(X ** 2 + Y ** 2 + Z ** 2) - r, -band, band).astype(np.float32)
    ls = LevelSetGrid(phi, (5, 5, 5), h, (-0.025, -0.025, -0.025), band)
    path = str(tmp_path / "s.vdb")
    write_frame(path, (0, 0, 0), 0.01, {}, None, {"ball": ls}, metadata={"frame": 1})
    vdb = import_openvdb()
    g = vdb.read(path, "ball")
    acc = g.getConstAccessor()
    centre = (5 + n // 2, 5 + n // 2, 5 + n // 2)
    assert acc.getValue(centre) == pytest.approx(-band) and not acc.isValueOn(centre)
    assert acc.getValue((5, 5, 5)) == pytest.approx(band) and not acc.isValueOn((5, 5, 5))
    assert acc.getValue((-100, 0, 0)) == pytest.approx(band)  # outside the array: the background
    active = np.array([x.value for x in g.citerOnValues()])
    shell = 4 * np.pi * r ** 2 * 2 * band / h ** 3  # voxels within the band of the sphere
    assert 0.7 * shell < len(active) < 1.3 * shell and np.all(np.abs(active) < band)
    assert g.transform.indexToWorld((5.0, 5.0, 5.0)) == pytest.approx((-0.025 + 5.5 * h,) * 3)
