"""End to end: the CLI runs a tiny plume; outputs read back with OpenVDB; manifest, resume, NaN."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from sim.cli import main
from sim.output.vdb import read_grids
from sim.runner import RunError, Runner
from sim.scene import load_scene

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PLUME = os.path.join(ROOT, "scenes", "plume.toml")
TINY = ["domain.resolution=16", "time.frames=4", "time.max_substeps=2"]


def tiny_args(out, *extra):
    args = ["run", PLUME, "--out", str(out)]
    for o in TINY:
        args += ["--set", o]
    return args + list(extra)


@pytest.fixture(scope="module")
def plume_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("plume") / "run"
    assert main(tiny_args(out)) == 0
    return out


def test_manifest_lists_every_frame_with_statistics(plume_run):
    m = json.load(open(plume_run / "run.json"))
    assert m["status"] == "complete" and m["device"] == "cpu"
    assert m["scene"]["domain"]["resolution"] == 16 and m["scene"]["time"]["cfl"] == 1.0  # defaults resolved
    assert m["versions"]["warp"] and m["versions"]["firesim"]
    assert [f["index"] for f in m["frames"]] == [1, 2, 3, 4]
    for f in m["frames"]:
        assert f["time"] == pytest.approx(f["index"] / 30.0)
        assert 1 <= f["substeps"] <= 2 and f["wall_s"] > 0
        fl = f["fluid"]
        assert fl["max_temperature"] > 300.0  # the hot plate heats the air
        assert fl["max_divergence"] < 1e-2 and fl["pressure_iterations"] >= 1
        assert fl["fuel_injected_total"] is None  # no solids: does not apply
        assert f["solids"] == {}
        assert os.path.isfile(plume_run / f["files"]["vdb"])
        assert f["files"]["vdb"].endswith(f"_{f['index']:04d}.vdb")


def test_vdb_grids_voxel_size_origin_and_values(plume_run):
    m = json.load(open(plume_run / "run.json"))
    path = str(plume_run / m["frames"][-1]["files"]["vdb"])
    grids = read_grids(path, m["grid"]["shape"])
    assert {"density", "temperature", "flame", "fuel", "velocity"} <= set(grids)
    dx = m["grid"]["dx"]
    arr, meta = grids["temperature"]
    assert meta["voxel_size"] == pytest.approx((dx, dx, dx))
    assert "FOG" in meta["class"].upper()
    # voxel (i,j,k) is the centre of cell (i,j,k): origin + (ijk + 0.5) dx
    assert np.allclose(meta["world_lo"], np.asarray(m["grid"]["origin"]) + (np.asarray(meta["lo"]) + 0.5) * dx)
    assert arr.max() == pytest.approx(m["frames"][-1]["fluid"]["max_temperature"], rel=1e-4)
    if shutil.which("vdb_print"):
        out = subprocess.run(["vdb_print", "-l", path], capture_output=True, text=True, check=True).stdout
        for g in ("density", "temperature", "flame", "fuel", "velocity"):
            assert g in out


def test_non_empty_directory_refused_without_force(plume_run, capsys):
    before = sorted(os.listdir(plume_run))
    assert main(tiny_args(plume_run)) == 2
    assert "is not empty: pass --force" in capsys.readouterr().err
    assert sorted(os.listdir(plume_run)) == before


def test_resume_gives_the_same_result_as_an_uninterrupted_run(tmp_path, plume_run):
    out = tmp_path / "resumed"
    assert main(tiny_args(out, "--frames", "2")) == 0
    assert len(json.load(open(out / "run.json"))["frames"]) == 2
    assert main(tiny_args(out, "--resume")) == 0
    a = json.load(open(out / "run.json"))
    b = json.load(open(plume_run / "run.json"))
    assert [f["index"] for f in a["frames"]] == [1, 2, 3, 4]
    for fa, fb in zip(a["frames"], b["frames"]):
        assert fa["fluid"]["max_temperature"] == fb["fluid"]["max_temperature"]
        assert fa["substeps"] == fb["substeps"]
    shape = a["grid"]["shape"]
    ga = read_grids(str(out / a["frames"][-1]["files"]["vdb"]), shape)
    gb = read_grids(str(plume_run / b["frames"][-1]["files"]["vdb"]), shape)
    for name in ("temperature", "velocity"):
        assert np.array_equal(ga[name][0], gb[name][0])


class Killed(BaseException):
    """A kill -9 as an exception: nothing in firesim handles it, so nothing runs after it but
    ``finally`` blocks (a real kill runs none; see test_hostile_input for those that matter)."""


@pytest.mark.parametrize("kill_frame, listed", [(3, [1, 2, 3]), (1, [1])])
def test_a_kill_before_a_checkpoint_loses_no_frame(tmp_path, plume_run, monkeypatch, kill_frame, listed):
    """The process dies right after frame ``kill_frame`` is listed, before its checkpoint is
    written. Frame 3: --resume goes back to frame 2's checkpoint, drops frame 3 and simulates it
    again. Frame 1 (no checkpoint exists yet): --resume starts from the beginning. Either way
    every frame is listed once and the result equals the uninterrupted run's."""
    from sim import checkpoint

    out = tmp_path / "killed"
    real_save = checkpoint.save

    def dying_save(path, objects, extra):
        if extra["frame"] == kill_frame:
            raise Killed(f"killed before the checkpoint of frame {kill_frame}")
        real_save(path, objects, extra)

    monkeypatch.setattr(checkpoint, "save", dying_save)
    with pytest.raises(Killed):
        main(tiny_args(out))
    m = json.load(open(out / "run.json"))
    assert [f["index"] for f in m["frames"]] == listed and m["status"] == "running"
    assert os.path.exists(out / "checkpoint.npz") == (kill_frame > 1)
    monkeypatch.setattr(checkpoint, "save", real_save)
    assert main(tiny_args(out, "--resume")) == 0
    a = json.load(open(out / "run.json"))
    b = json.load(open(plume_run / "run.json"))
    assert [f["index"] for f in a["frames"]] == [1, 2, 3, 4] and a["status"] == "complete"
    assert [f["fluid"]["max_temperature"] for f in a["frames"]] == [f["fluid"]["max_temperature"] for f in b["frames"]]


def test_frames_are_written_behind_the_simulation_from_host_copies(tmp_path, plume_run):
    """The writer thread writes frame 1 only once the main thread has simulated frame 3 (held
    back here): its VDB and checkpoint still hold frame 1's fields (host copies, not views of the
    arrays the simulation goes on changing, as ``numpy()`` gives on the CPU), the simulation runs
    at most two frames ahead of the frame being written, and the run equals one written in step."""
    import threading

    from sim import checkpoint
    from sim.output import vdb

    out = tmp_path / "behind"
    runner = Runner(load_scene(PLUME, TINY), str(out))
    real_write, real_save, real_advance = vdb.write_frame, checkpoint.save, runner.sim.advance_frame
    at_boundary, saved, ahead, threads = {}, {}, [], set()
    third = threading.Event()

    def advance():
        rec = real_advance()
        at_boundary[rec["index"]] = runner.sim.fluid.temperature.numpy().copy()
        if rec["index"] == 3:
            third.set()
        return rec

    def write_frame(path, *args, metadata, **kw):
        threads.add(threading.current_thread().name)
        index = metadata["frame"]
        if index == 1:
            assert third.wait(120), "the simulation did not go on while frame 1 was being written"
        ahead.append(runner.sim.frame - index)
        real_write(path, *args, metadata=metadata, **kw)

    def save(path, states, extra):
        saved[int(extra["frame"])] = np.array(states["fluid.temperature"])
        real_save(path, states, extra)

    runner.sim.advance_frame = advance
    try:
        vdb.write_frame, checkpoint.save = write_frame, save
        m = runner.run()
    finally:
        vdb.write_frame, checkpoint.save = real_write, real_save
    assert threads == {"firesim-writer"}
    assert ahead[0] == 2 and max(ahead) <= 2  # frame 1 in the writer, 2 queued, 3 simulated
    assert m["status"] == "complete" and [f["index"] for f in m["frames"]] == [1, 2, 3, 4]
    assert 1 in saved and 4 in saved
    for k, temperature in saved.items():
        assert np.array_equal(temperature, at_boundary[k]), k
    ref = json.load(open(plume_run / "run.json"))
    shape = m["grid"]["shape"]
    for fa, fb in zip(m["frames"], ref["frames"]):
        ga = read_grids(str(out / fa["files"]["vdb"]), shape)
        gb = read_grids(str(plume_run / fb["files"]["vdb"]), shape)
        for name in ("temperature", "density", "velocity"):
            assert np.array_equal(ga[name][0], gb[name][0]), (fa["index"], name)
    assert main(tiny_args(out, "--resume")) == 0  # the last checkpoint is the last frame's: nothing to redo


BARE = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in ("pyvista", "vtk", "openvdb", "pyopenvdb", "pxr"):
            raise ImportError("blocked for this test: " + name)
        return None
sys.meta_path.insert(0, Block())
from sim.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_meshes_are_written_without_pyvista_openvdb_or_usd(tmp_path):
    """As on a bare GPU machine: the surface comes from Warp's marching cubes, the PLY and VTP
    from firesim's own writers, so a run with output.vdb = false needs none of them."""
    from coupling.coupler import signed_volume
    from sim.output.meshes import read_ply

    out = tmp_path / "bare"
    args = ["run", os.path.join(ROOT, "scenes", "match_bend.toml"), "--out", str(out), "--frames", "1"]
    for o in ("domain.resolution=12", "time.max_substeps=1", "output.vdb=false"):
        args += ["--set", o]
    p = subprocess.run([sys.executable, "-c", BARE, *args], cwd=ROOT, capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=ROOT), timeout=600)
    assert p.returncode == 0, p.stderr
    m = json.load(open(out / "run.json"))
    entry = m["frames"][0]["files"]["meshes"]["match"]
    assert set(entry) == {"ply", "vtp"} and os.path.isfile(out / entry["vtp"])
    verts, faces, arrays = read_ply(str(out / entry["ply"]))
    assert len(faces) > 100 and signed_volume(verts, faces) > 0.0
    assert np.all(arrays["temperature"] > 250.0)


def test_nonfinite_is_found_on_the_device_in_vector_and_float64_arrays():
    """The per-frame NaN/Inf test names the first bad array in walk order, for float32 grids,
    vec3 grids and float64 books alike, and finds nothing in a healthy state."""
    from sim import checkpoint
    from sim.simulation import Simulation

    sim = Simulation(load_scene(PLUME, TINY))
    objs = sim.checked_arrays()
    assert checkpoint.nonfinite(objs) is None
    f = sim.fluid
    sv = f.solid_velocity.numpy().copy()
    sv[1, 2, 3] = (0.0, np.inf, 0.0)
    f.solid_velocity.assign(sv)
    assert checkpoint.nonfinite(objs) == "fluid.scratch.solid_velocity"
    acc = f.scratch.fuel_acc.numpy().copy()
    acc[0] = np.nan
    f.scratch.fuel_acc.assign(acc)  # float64, and before solid_velocity in walk order
    assert checkpoint.nonfinite(objs) == "fluid.scratch.fuel_acc"
    t = f.temperature.numpy().copy()
    t[0, 0, 0] = np.nan
    f.temperature.assign(t)  # a state array, and states come first
    assert checkpoint.nonfinite(objs) == "fluid.temperature"


def test_nan_stops_the_run_naming_field_and_frame_keeping_earlier_frames(tmp_path):
    scene = load_scene(PLUME, TINY)
    runner = Runner(scene, str(tmp_path / "nan"))
    real = runner.sim.advance_frame

    def poisoned():
        rec = real()
        if rec["index"] == 3:
            t = runner.sim.fluid.temperature.numpy()
            t[2, 2, 2] = np.nan
            runner.sim.fluid.temperature.assign(t)
        return rec

    runner.sim.advance_frame = poisoned
    with pytest.raises(RunError, match=r"NaN or Inf in field fluid\.temperature at frame 3"):
        runner.run()
    m = json.load(open(tmp_path / "nan" / "run.json"))
    assert [f["index"] for f in m["frames"]] == [1, 2] and m["status"] == "failed"
    for f in m["frames"]:
        assert os.path.isfile(tmp_path / "nan" / f["files"]["vdb"])
    assert not [p for p in os.listdir(tmp_path / "nan" / "vdb") if p.endswith(".tmp")]


def test_ctrl_c_stops_at_a_frame_boundary_and_resume_finishes(tmp_path):
    """SIGINT (Ctrl-C) to a running `firesim run`: it stops after the frame in progress with exit
    code 130, every listed frame complete, and --resume finishes the run."""
    import signal
    import sys
    import time

    out = tmp_path / "interrupted"
    args = [sys.executable, "-m", "sim.cli", *tiny_args(out), "--set", "time.frames=400"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    deadline = time.time() + 120
    while time.time() < deadline:
        if (out / "run.json").exists() and json.load(open(out / "run.json"))["frames"]:
            break
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "continue with --resume" in err and "Traceback" not in err
    m = json.load(open(out / "run.json"))
    assert m["status"] == "interrupted"
    n = len(m["frames"])
    assert 1 <= n < 400
    for f in m["frames"]:
        assert os.path.isfile(out / f["files"]["vdb"])
    assert main(tiny_args(out, "--resume", "--set", "time.frames=400", "--frames", str(n + 2))) == 0
    m = json.load(open(out / "run.json"))
    assert [f["index"] for f in m["frames"]] == list(range(1, n + 3))
