"""The run's USD stage (``run.usda``), opened with pxr as a user's tool would: stage units and up
axis, time codes, the solids' time-sampled meshes with their primvars, the gas volume's fields
pointing at the VDB frames; ``firesim usd`` rebuilding it and refusing what is not a run; and
Blender's USD importer (where bpy is installed, in its own process)."""
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from test_burn_output import HAVE_VDB, L

from sim.cli import main
from sim.output import usd
from sim.output.meshes import read_ply
from sim.runner import Runner
from sim.scene import scene_from_dict

pxr = pytest.importorskip("pxr", reason="usd-core is not installed (pip install -e .[usd])")
from pxr import Usd, UsdGeom, UsdVol  # noqa: E402


def _scene(gravity=(0.0, -9.81, 0.0), every=2, frames=5, vdb=HAVE_VDB):
    return scene_from_dict({
        "name": "stage",
        "device": "cpu",
        "domain": {"size": [0.04, 0.0225, 0.0225], "origin": [-0.01, -0.01125, -0.01125], "resolution": 16,
                   "gravity": list(gravity)},
        "time": {"fps": 30, "frames": frames, "max_substeps": 2},
        "ffd": {"kind": "stick", "segments": 4},
        "solids": {"match": {
            "cell_size": 0.0005,
            "shape": {"kind": "match", "length": L, "width": 0.002, "head_radius": 0.0},
            "pose": {"kind": "scripted", "keyframes": [{"time": 0.0, "position": [0.0, 0.0, 0.0]},
                                                       {"time": 1.0, "position": [0.03, 0.0, 0.0]}]},
        }},
        "output": {"vdb": vdb, "every": every},
    })


@pytest.fixture(scope="module")
def stage_run(tmp_path_factory):
    """Frames 2, 4 and 5 (every 2, and the last) of a match carried along +x: (dir, manifest)."""
    out = tmp_path_factory.mktemp("stage") / "run"
    m = Runner(_scene(), str(out)).run()
    return out, m


def written(m):
    return [f for f in m["frames"] if f["files"]["meshes"]]


def test_stage_units_axis_and_time_codes(stage_run):
    out, m = stage_run
    stage = Usd.Stage.Open(str(out / "run.usda"))
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert stage.GetTimeCodesPerSecond() == 30.0
    idx = [f["index"] for f in written(m)]
    assert idx == [2, 4, 5]
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (2.0, 5.0)
    assert stage.GetDefaultPrim().GetPath() == "/Run"
    data = stage.GetRootLayer().customLayerData["firesim"]
    assert data["scene"] == "stage" and tuple(data["gravity"]) == pytest.approx((0.0, -9.81, 0.0))


def test_mesh_time_samples_primvars_extent(stage_run):
    out, m = stage_run
    stage = Usd.Stage.Open(str(out / "run.usda"))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Run/Solids/match"))
    assert mesh
    frames = written(m)
    assert mesh.GetPointsAttr().GetTimeSamples() == [float(f["index"]) for f in frames]
    pv = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    for name in ("temperature", "char"):
        assert pv.GetPrimvar(name).GetInterpolation() == UsdGeom.Tokens.vertex
    for f in frames:
        t = Usd.TimeCode(f["index"])
        pts = np.asarray(mesh.GetPointsAttr().Get(t))
        verts, faces, arrays = read_ply(str(out / f["files"]["meshes"]["match"]["ply"]))
        assert np.allclose(pts, verts, atol=1e-6) and len(pts) > 100
        assert np.array_equal(np.asarray(mesh.GetFaceVertexIndicesAttr().Get(t)).reshape(-1, 3), faces)
        assert set(mesh.GetFaceVertexCountsAttr().Get(t)) == {3}
        temp = np.asarray(pv.GetPrimvar("temperature").Get(t))
        char = np.asarray(pv.GetPrimvar("char").Get(t))
        assert len(temp) == len(char) == len(pts)
        assert np.allclose(temp, arrays["temperature"]) and np.all((char >= 0) & (char <= 1))
        vel = np.asarray(mesh.GetVelocitiesAttr().Get(t))
        assert vel.shape == pts.shape and np.allclose(vel, [0.03, 0.0, 0.0], atol=1e-4)
        lo, hi = np.asarray(mesh.GetExtentAttr().Get(t))
        assert np.all(pts >= lo - 1e-9) and np.all(pts <= hi + 1e-9)
        assert lo[0] == pytest.approx(0.03 * f["time"], abs=1e-6)  # the extent moves with the mesh
    # a time between two written frames holds a sample of the neighbouring frames, not nothing
    assert mesh.GetPointsAttr().Get(Usd.TimeCode(3)) is not None


@pytest.mark.skipif(not HAVE_VDB, reason="OpenVDB's Python module is not importable")
def test_volume_fields_point_at_the_vdb_frames(stage_run):
    from sim.output.vdb import read_grids

    out, m = stage_run
    stage = Usd.Stage.Open(str(out / "run.usda"))
    vol = UsdVol.Volume(stage.GetPrimAtPath("/Run/Gas"))
    fields = vol.GetFieldPaths()
    assert set(fields) == {"density", "temperature", "flame", "fuel", "velocity"}
    frames = [f for f in m["frames"] if f["files"]["vdb"]]
    assert [f["index"] for f in frames] == [2, 4, 5]
    for name, path in fields.items():
        asset = UsdVol.OpenVDBAsset(stage.GetPrimAtPath(path))
        assert asset.GetFieldNameAttr().Get() == name
        fp = asset.GetFilePathAttr()
        assert fp.GetTimeSamples() == [float(f["index"]) for f in frames]
        for f in frames:
            resolved = fp.Get(Usd.TimeCode(f["index"])).resolvedPath
            assert resolved and os.path.samefile(resolved, out / f["files"]["vdb"])
            assert name in read_grids(resolved)
    # the solid's own grids: a guide volume (not rendered by default) with its level set and char
    solid = UsdVol.Volume(stage.GetPrimAtPath("/Run/SolidFields/match"))
    assert solid.GetPurposeAttr().Get() == UsdGeom.Tokens.guide
    paths = solid.GetFieldPaths()
    assert UsdVol.OpenVDBAsset(stage.GetPrimAtPath(paths["levelset"])).GetFieldNameAttr().Get() == "match"
    assert UsdVol.OpenVDBAsset(stage.GetPrimAtPath(paths["char"])).GetFieldNameAttr().Get() == "char_match"


def test_up_axis_from_gravity():
    assert usd.up_axis((0, -9.81, 0)) == "Y" and usd.up_axis((0, 0, -9.81)) == "Z"
    assert usd.up_axis((0, -3.0, -9.0)) == "Z" and usd.up_axis((0, -9.0, -3.0)) == "Y"
    assert usd.up_axis((-9.81, 0, 0)) == "Y" and usd.up_axis((0, 9.81, 0)) == "Y"  # no up among Y, Z: USD's default


def _open(path):
    """The stage at ``path`` as it is on disk now (USD's layer registry keeps layers it has open)."""
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(path))
    layer.Reload(force=True)
    return Usd.Stage.Open(layer)


def _copy(stage_run, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(stage_run[0], out)
    return out


def test_firesim_usd_rebuilds_the_stage(stage_run, tmp_path, capsys):
    out = _copy(stage_run, tmp_path)
    before = _open(out / "run.usda")
    pts = {t: np.asarray(UsdGeom.Mesh(before.GetPrimAtPath("/Run/Solids/match")).GetPointsAttr().Get(t))
           for t in (2, 4, 5)}
    os.remove(out / "run.usda")
    for f in (out / "meshes" / "match").iterdir():
        if f.suffix in (".usdc", ".usda"):
            f.unlink()
    # a gravity along -z, as if the scene had it: the rebuilt stage's up axis is Z
    m = json.load(open(out / "run.json"))
    m["scene"]["domain"]["gravity"] = [0.0, 0.0, -9.81]
    json.dump(m, open(out / "run.json", "w"))
    assert main(["usd", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "run.usda" in printed and "3 frames" in printed
    stage = _open(out / "run.usda")
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Run/Solids/match"))
    assert mesh.GetPointsAttr().GetTimeSamples() == [2.0, 4.0, 5.0]
    for t, p in pts.items():
        assert np.allclose(np.asarray(mesh.GetPointsAttr().Get(t)), p, atol=1e-7)
        assert np.allclose(np.asarray(mesh.GetVelocitiesAttr().Get(t)), [0.03, 0, 0], atol=1e-4)  # from the PLY
    # without VDB frames (as a run with output.vdb = false): meshes only
    for f in m["frames"]:
        f["files"]["vdb"] = None
    json.dump(m, open(out / "run.json", "w"))
    assert main(["usd", str(out)]) == 0
    stage = _open(out / "run.usda")
    assert not stage.GetPrimAtPath("/Run/Gas") and stage.GetPrimAtPath("/Run/Solids/match")


@pytest.mark.parametrize("make, words", [
    (lambda d: None, "no such run directory"),
    (lambda d: d.mkdir(), "no run.json here"),
    (lambda d: (d.mkdir(), (d / "run.json").write_text('{"firesim_manifest": 1, "sce')), "not valid JSON"),
    (lambda d: (d.mkdir(), (d / "run.json").write_text('{"frames": []}')), "not a firesim run manifest"),
])
def test_firesim_usd_refuses_what_is_not_a_run(tmp_path, capsys, make, words):
    d = tmp_path / "r"
    make(d)
    assert main(["usd", str(d)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and words in err and "Traceback" not in err
    assert not (d / "run.usda").exists()


def test_force_removes_the_stage_and_clips_and_refuses_a_foreign_stage(stage_run, tmp_path, capsys):
    out = _copy(stage_run, tmp_path)
    assert Runner(_scene(frames=1), str(out), force=True).run()["status"] == "complete"
    clips = sorted(p.name for p in (out / "meshes" / "match").iterdir() if p.suffix in (".usdc", ".usda"))
    assert clips == ["match_0001.usdc", "match_manifest.usda"]  # the old ones removed, frame 1's written
    assert "match_0001.usdc" in (out / "run.usda").read_text()
    (out / "run.usda").write_text("#usda 1.0\n(\n    doc = \"mine\"\n)\n")
    from sim.runner import RunError

    with pytest.raises(RunError, match="run.usda"):
        Runner(_scene(frames=1), str(out), force=True)
    assert "mine" in (out / "run.usda").read_text()


@pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="Blender's bpy module is not installed")
def test_blender_imports_the_stage(stage_run):
    """Blender's own USD importer (bpy, in its own process: it bundles its own USD): an animated
    mesh with the primvars as attributes, and the gas as a VDB sequence."""
    out, _ = stage_run
    code = textwrap.dedent("""
        import sys, bpy
        bpy.ops.wm.read_factory_settings(use_empty=True)
        assert bpy.ops.wm.usd_import(filepath=sys.argv[1]) == {"FINISHED"}
        objs = {o.name: o for o in bpy.data.objects}
        mesh = objs["match"]
        assert "MESH_SEQUENCE_CACHE" in [m.type for m in mesh.modifiers]
        xs = []
        for f in (2, 5):
            bpy.context.scene.frame_set(f)
            ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
            me = ev.to_mesh()
            assert {"temperature", "char"} <= set(me.attributes.keys()), list(me.attributes.keys())
            xs.append(min(v.co.x for v in me.vertices))
            ev.to_mesh_clear()
        assert xs[1] - xs[0] > 0.0005, xs  # it moved along +x between frames 2 and 5
        if "Gas" in objs:
            assert objs["Gas"].type == "VOLUME" and objs["Gas"].data.is_sequence
        print("ok")
    """)
    r = subprocess.run([sys.executable, "-c", code, str(out / "run.usda")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and "ok" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]


def test_the_usd_writers_report_a_file_size_limit_and_leave_nothing(stage_run, tmp_path):
    """A real EFBIG (ulimit -f, this process): USD's crate writer raises its own error, which
    becomes OSError naming the file; the stage (text) fails the same way; no file or temporary stays."""
    import errno

    from test_hostile_input import file_size_limit

    out = _copy(stage_run, tmp_path)
    v = np.random.default_rng(0).random((3000, 3))
    faces = np.arange(3000).reshape(-1, 3)
    clip = out / "meshes" / "match" / "match_0009.usdc"
    m = json.load(open(out / "run.json"))
    before = sorted(p.name for p in out.rglob("*"))
    os.remove(out / "run.usda")
    for write in (lambda: usd.write_mesh_clip(str(clip), "match", 9, v, faces, v[:, 0], v[:, 1], v),
                  lambda: usd.write_stage(str(out), m)):
        with file_size_limit(1024):
            with pytest.raises(OSError) as e:
                write()
        assert e.value.errno == errno.EFBIG and e.value.filename in (str(clip), str(out / "run.usda"))
    assert sorted(p.name for p in out.rglob("*")) == [n for n in before if n != "run.usda"]
    usd.write_stage(str(out), m)  # and without the limit it works
    assert (out / "run.usda").stat().st_size > 1024


def test_firesim_usd_writes_nothing_outside_the_run_directory(stage_run, tmp_path, capsys):
    out = _copy(stage_run, tmp_path)
    elsewhere = tmp_path / "elsewhere"
    shutil.move(str(out / "meshes" / "match"), str(elsewhere))
    os.symlink(elsewhere, out / "meshes" / "match")
    before = sorted(p.name for p in elsewhere.iterdir())
    assert main(["usd", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "outside the run directory" in err
    assert sorted(p.name for p in elsewhere.iterdir()) == before
