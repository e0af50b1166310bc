"""Hostile and careless input, and faults of the machine (issue 19): nothing escapes the run
directory, nothing of the user's is deleted, nothing ends in a traceback.

The tests run as root on the development machine, where chmod 000 does not stop a write: a
permission, read-only or disk-full error is simulated by mocking the call that meets it (os.open,
os.makedirs, the scene file's open, np.savez) to raise OSError with that errno. A file size limit
(ulimit -f) is real: resource.setrlimit on this process, restored at once.
"""
import contextlib
import errno
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from sim.cli import main
from sim.output import usd
from sim.runner import LOCK, RunError, RunLock, Runner
from sim.scene import load_scene

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PLUME = os.path.join(ROOT, "scenes", "plume.toml")
MATCH = os.path.join(ROOT, "scenes", "match_bend.toml")
PAPER = os.path.join(ROOT, "scenes", "paper_crumple.toml")
TINY = ["domain.resolution=12", "time.frames=3", "time.max_substeps=1"]
STAGE = ["run.usda"] if usd.available() else []  # the run's USD stage, written where usd-core is installed


def cli(capsys, *args, scene=PLUME, sets=TINY, command="run"):
    argv = [command, str(scene)]
    for o in sets:
        argv += ["--set", o]
    code = main(argv + [str(a) for a in args])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, err


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def tree(d) -> list:
    """Every file and link under ``d``, relative, sorted."""
    out = []
    for base, dirs, files in os.walk(d):
        out += [os.path.relpath(os.path.join(base, f), d) for f in files]
        out += [os.path.relpath(os.path.join(base, x), d) for x in dirs if os.path.islink(os.path.join(base, x))]
    return sorted(out)


def temp_files(d) -> list:
    return [p for p in tree(d) if ".tmp" in os.path.basename(p)]


@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    """Two of three frames of the tiny plume (status complete for --frames 2, one checkpoint)."""
    out = tmp_path_factory.mktemp("base") / "run"
    assert main(["run", PLUME, "--out", str(out), "--frames", "2"] + sum((["--set", o] for o in TINY), [])) == 0
    return out


@pytest.fixture
def copy_of(base_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(base_run, out)
    return out


# -- output confined to the run directory ------------------------------------------------------------
@pytest.mark.parametrize("name", ["/ABS/outside/pwn", "../../x", "a\\u0000b", "x" * 300, "a b", "."])
def test_a_name_that_is_a_path_or_unsafe_is_refused_and_nothing_is_written(tmp_path, capsys, name):
    name = name.replace("/ABS", str(tmp_path))
    code, err = cli(capsys, command="validate", sets=TINY + [f'name="{name}"'])
    assert code == 2 and "name: name " in err and "is not 1 to 64 letters, digits, '_' or '-'" in one_line(err)
    code, err = cli(capsys, "--out", tmp_path / "run", sets=TINY + [f'name="{name}"'])
    assert code == 2 and "is not 1 to 64 letters" in err
    assert os.listdir(tmp_path) == []  # neither the run directory nor anything outside it


def test_solid_names_are_checked_like_the_scene_name(tmp_path, capsys):
    long = "m" * 300
    p = tmp_path / "s.toml"
    p.write_text(open(MATCH).read().replace("solids.match", f"solids.{long}"))
    code, err = cli(capsys, command="validate", scene=p, sets=[])
    assert code == 2 and f"solids.{'m' * 40}...: the name '{'m' * 40}...' is not 1 to 64 letters" in one_line(err)
    p.write_text(open(MATCH).read().replace("solids.match", 'solids."../x"'))
    code, err = cli(capsys, command="validate", scene=p, sets=[])
    assert code == 2 and "the name '../x' is not 1 to 64 letters" in err
    p.write_text(open(MATCH).read().replace("solids.match", "solids.density"))
    code, err = cli(capsys, command="validate", scene=p, sets=[])
    assert code == 2 and "a solid may not be named 'density': its VDB grids are NAME and char_NAME" in err


def test_a_name_taken_from_the_file_name_is_made_safe(tmp_path):
    p = tmp_path / "my scene (v2).toml"
    shutil.copy(PLUME, p)
    assert load_scene(str(p)).name == "my_scene_v2"


@pytest.mark.parametrize("directory, ok", [("/tmp/elsewhere", False), ("../up", False), ("runs/../../up", False),
                                           ("~/x", False), ("runs/plume", True)])
def test_the_scenes_output_directory_stays_below_the_working_directory(capsys, directory, ok):
    code, err = cli(capsys, command="validate", sets=TINY + [f'output.directory="{directory}"'])
    if ok:
        assert code == 0, err
    else:
        assert code == 2 and "output.directory: must be a relative path below the working directory" in err


def test_a_folder_linked_outside_the_run_directory_is_refused(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    runner = Runner(load_scene(PLUME, TINY), str(tmp_path / "run"))
    os.symlink(outside, tmp_path / "run" / "vdb")
    with pytest.raises(RunError, match="refusing to write .*plume_0001.vdb: it resolves to .*outside the run "
                                       "directory") as e:
        runner.run()
    assert e.value.exit_code == 2 and os.listdir(outside) == []
    m = json.load(open(tmp_path / "run" / "run.json"))
    assert m["status"] == "failed" and "outside the run directory" in m["error"]


# -- --force removes only what firesim wrote ---------------------------------------------------------
def test_force_refuses_a_directory_with_the_users_files_and_keeps_them(copy_of, capsys):
    (copy_of / "vdb" / "my_volume.vdb").write_text("mine")
    (copy_of / "plots").mkdir()
    (copy_of / "plots" / "fig1.png").write_text("mine")
    before = {p: open(copy_of / p, "rb").read() for p in tree(copy_of)}
    code, err = cli(capsys, "--out", copy_of, "--force")
    assert code == 2
    assert (f"--force: {copy_of} holds files that firesim did not write: vdb/my_volume.vdb, plots/fig1.png; "
            f"--force removes only firesim's own files" in one_line(err))
    assert {p: open(copy_of / p, "rb").read() for p in tree(copy_of)} == before  # nothing removed or changed


def test_force_removes_firesims_files_only(copy_of, capsys):
    (copy_of / "render").mkdir()
    for p in ("render/plume_0001.png", "render/plume.mp4", "plots/plume_curves.png", "vdb/plume_0007.vdb",
              "vdb/.plume_0003.vdb.abcd1234.tmp"):  # firesim's names: renders, plots, an unlisted frame, a temp file
        os.makedirs(os.path.dirname(copy_of / p), exist_ok=True)
        (copy_of / p).write_text("firesim's")
    (copy_of / "notes.txt").write_text("mine, beside firesim's folders")
    code, err = cli(capsys, "--out", copy_of, "--force", "--frames", "1")
    assert code == 0, err
    assert tree(copy_of) == sorted(["checkpoint.npz", "notes.txt", "run.json", "vdb/plume_0001.vdb"] + STAGE)
    assert (copy_of / "notes.txt").read_text() == "mine, beside firesim's folders"


@pytest.mark.parametrize("text", ["[1, 2]", '{"frames": []}', '{"firesim_manifest": 1, "sce'])
def test_force_refuses_a_run_json_that_is_not_firesims(tmp_path, capsys, text):
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text(text)
    code, err = cli(capsys, "--out", out, "--force")
    assert code == 2 and f"{out / 'run.json'} is " in err and "move it away or choose another --out" in one_line(err)
    assert (out / "run.json").read_text() == text and tree(out) == ["run.json"]


# -- one run at a time -------------------------------------------------------------------------------
def test_a_second_run_into_a_locked_directory_exits_2_naming_the_holder(tmp_path, capsys):
    """Another process holds the lock (as a run does: flock, its PID inside); a run into the same
    directory exits 2 naming that PID and touches nothing. Once that process is gone its lock file
    is stale: the next run takes it over, finishes, and removes it."""
    out = tmp_path / "run"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import fcntl, os, sys
            fd = os.open({str(out / LOCK)!r}, os.O_RDWR | os.O_CREAT)
            fcntl.flock(fd, fcntl.LOCK_EX)
            os.write(fd, f"{{os.getpid()}} otherhost\\n".encode())
            print("locked", flush=True)
            sys.stdin.read()
        """)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        code, err = cli(capsys, "--out", out)
        assert code == 2
        assert one_line(err) == (f"firesim: {out} is in use by another firesim run (PID {holder.pid} on otherhost); "
                                 f"wait for it to end or choose another --out")
        assert tree(out) == [LOCK]
    finally:
        holder.kill()
        holder.wait()
    assert open(out / LOCK).read().startswith(f"{holder.pid} ")  # stale: its process is dead
    code, err = cli(capsys, "--out", out, "--frames", "1")
    assert code == 0, err
    assert tree(out) == sorted(["checkpoint.npz", "run.json", "vdb/plume_0001.vdb"] + STAGE)


def test_the_lock_is_held_for_the_runs_life_in_the_same_process_too(tmp_path):
    runner = Runner(load_scene(PLUME, TINY), str(tmp_path / "run"), frames=1)
    with pytest.raises(RunError, match=rf"is in use by another firesim run \(PID {os.getpid()}\)") as e:
        Runner(load_scene(PLUME, TINY), str(tmp_path / "run"), resume=True)
    assert e.value.exit_code == 2
    runner.run()
    assert not os.path.exists(tmp_path / "run" / LOCK)
    lock = RunLock(str(tmp_path / "run"))
    lock.acquire()  # free again
    lock.release()


# -- the checkpoint belongs to the manifest ----------------------------------------------------------
@pytest.mark.parametrize("key, value, words", [
    ("frame", 999, "is of frame 999, but run.json lists frames 1..2: the two do not belong together"),
    ("time", 5.0, "is at t = 5.0 s, but run.json has frame 2 at t = 0.0666"),
    ("substeps_total", 77, "counts 77 substeps to frame 2, but run.json lists 2"),
    ("scene_sha256", "0" * 64, "was written for another scene than run.json's"),
    ("frame", None, "lacks its frame, time or substep count"),
])
def test_a_tampered_checkpoint_is_refused_on_resume(copy_of, capsys, key, value, words):
    path = copy_of / "checkpoint.npz"
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    if value is None:
        del data[f"__extra__.{key}"]
    else:
        data[f"__extra__.{key}"] = np.asarray(value)
    with open(path, "wb") as fh:
        np.savez(fh, **data)
    before = {p: open(copy_of / p, "rb").read() for p in tree(copy_of)}
    code, err = cli(capsys, "--out", copy_of, "--resume")
    assert code == 2 and f"checkpoint {path} " in err and words in one_line(err)
    assert {p: open(copy_of / p, "rb").read() for p in tree(copy_of)} == before


def truncated(data: bytes) -> bytes:
    return data[: len(data) // 2]


def foreign_npz() -> bytes:
    import io

    buf = io.BytesIO()
    np.savez(buf, temperature=np.zeros(3))
    return buf.getvalue()


@pytest.mark.parametrize("name, make, words", [
    ("checkpoint.npz", lambda d: b"", "is empty"),
    ("checkpoint.npz", truncated, "is not a readable checkpoint"),
    ("checkpoint.npz", lambda d: b"\x00\xff garbage" * 50, "is not a readable checkpoint"),
    ("checkpoint.npz", lambda d: foreign_npz(), "has format 1, this firesim reads format 2 (it was written by another "
                                                "version of firesim, or is not a firesim checkpoint)"),
    ("run.json", truncated, "is not valid JSON"),
    ("run.json", lambda d: b"", "is empty"),
    ("run.json", lambda d: b"[]", "is not a firesim run manifest (a JSON list, not an object)"),
    ("run.json", lambda d: b'{"firesim_manifest": 1, "scene": {}, "frames": 3}', "no 'frames' list"),
    ("run.json", lambda d: b"[" * 100000 + b"]" * 100000, "is not valid JSON"),
])
def test_a_corrupt_or_foreign_run_file_is_refused_on_resume(copy_of, capsys, name, make, words):
    path = copy_of / name
    path.write_bytes(make(path.read_bytes()))
    before = {p: open(copy_of / p, "rb").read() for p in tree(copy_of)}
    code, err = cli(capsys, "--out", copy_of, "--resume")
    assert code == 2 and str(path) in err and words in one_line(err)
    assert {p: open(copy_of / p, "rb").read() for p in tree(copy_of)} == before


# -- OS errors ---------------------------------------------------------------------------------------
def test_an_unreadable_scene_file_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    """Reading the scene file fails with EACCES (mocked: root reads any file)."""
    import builtins

    import sim.scene

    real = builtins.open

    def denied(path, *args, **kw):
        if str(path) == PLUME:
            raise PermissionError(errno.EACCES, "Permission denied", path)
        return real(path, *args, **kw)

    monkeypatch.setattr(sim.scene, "open", denied, raising=False)
    code, err = cli(capsys, command="validate")
    assert code == 2 and one_line(err) == f"firesim: error: {PLUME}: cannot read the scene file: Permission denied"


def _refuse(monkeypatch, name, under, err):
    """os.<name> raises ``err`` (an errno) for paths under ``under`` (a mocked permission or
    read-only file system error), and works as usual elsewhere."""
    real = getattr(os, name)

    def fake(path, *args, **kw):
        if os.path.abspath(str(path)).startswith(str(under)):
            raise OSError(err, os.strerror(err), str(path))
        return real(path, *args, **kw)

    monkeypatch.setattr(os, name, fake)


def test_an_out_below_a_regular_file_is_one_line_exit_2(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    code, err = cli(capsys, "--out", tmp_path / "file" / "run")
    assert code == 2 and one_line(err) == (f"firesim: cannot create the run directory {tmp_path / 'file' / 'run'}: "
                                           f"Not a directory (ENOTDIR)")


@pytest.mark.parametrize("call, err, words", [
    ("makedirs", errno.EACCES, "cannot create the run directory {out}: Permission denied (EACCES)"),
    ("makedirs", errno.EROFS, "cannot create the run directory {out}: Read-only file system (EROFS)"),
    ("open", errno.EROFS, "cannot write {out}/.firesim.lock: Read-only file system (EROFS)"),
    ("open", errno.EACCES, "cannot write {out}/.firesim.lock: Permission denied (EACCES)"),
])
def test_an_out_that_cannot_be_written_is_one_line_exit_2(tmp_path, capsys, monkeypatch, call, err, words):
    """Permission denied and a read-only file system (mocked: os.makedirs or os.open raise for
    the run directory) when the run directory is made or its lock written."""
    out = tmp_path / "run"
    if call == "open":
        out.mkdir()
    _refuse(monkeypatch, call, out, err)
    code, text = cli(capsys, "--out", out)
    assert code == 2 and one_line(text) == "firesim: " + words.format(out=out)
    assert not out.exists() or tree(out) == []


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EFBIG, errno.EROFS, errno.EACCES])
def test_a_write_that_fails_mid_run_fails_the_run_cleanly_and_resume_finishes(tmp_path, capsys, monkeypatch, err):
    """The checkpoint of frame 2 fails half written (mocked np.savez: some bytes, then OSError
    with ``err``): exit 2, one line naming the path and the problem, status "failed" with the
    reason, no temporary file, frames 1 and 2 listed and readable; --resume then finishes."""
    out = tmp_path / "run"
    real = np.savez
    calls = []

    def failing(file, **data):
        calls.append(int(data["__extra__.frame"]))
        if calls[-1] == 2:
            file.write(b"PK partial zip")
            raise OSError(err, os.strerror(err))
        return real(file, **data)

    monkeypatch.setattr(np, "savez", failing)
    code, text = cli(capsys, "--out", out)
    reason = f"{os.strerror(err)} ({errno.errorcode[err]})"
    assert code == 2 and one_line(text).startswith(f"firesim: cannot write {out / 'checkpoint.npz'}: {reason}; "
                                                   f"frames 1..2 are intact (the run's status is 'failed'")
    m = json.load(open(out / "run.json"))
    assert m["status"] == "failed" and m["error"] == f"cannot write {out / 'checkpoint.npz'}: {reason}"
    assert [f["index"] for f in m["frames"]] == [1, 2] and temp_files(out) == []
    from sim.output.vdb import read_grids

    for f in m["frames"]:
        assert read_grids(str(out / f["files"]["vdb"]), m["grid"]["shape"])["temperature"][0].max() > 293.0
    monkeypatch.setattr(np, "savez", real)
    code, text = cli(capsys, "--out", out, "--resume")
    assert code == 0, text
    m = json.load(open(out / "run.json"))
    assert m["status"] == "complete" and "error" not in m and [f["index"] for f in m["frames"]] == [1, 2, 3]


@contextlib.contextmanager
def file_size_limit(nbytes):
    """ulimit -f for this process (SIGXFSZ ignored, as Python does): writes beyond ``nbytes``
    fail with EFBIG."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, old)


def test_every_writer_reports_a_file_size_limit_and_leaves_nothing(tmp_path, capfd):
    """A real EFBIG (resource.setrlimit): the VDB writer (OpenVDB does not report it: the file is
    read back), both mesh writers (VTK's would crash the process), the checkpoint (np.savez's
    clean-up must not fail again) and JSON raise OSError, and leave neither the file nor a temporary."""
    from sim import checkpoint
    from sim.output import meshes, vdb
    from sim.output.files import write_json
    from sim.simulation import Simulation

    sim = Simulation(load_scene(PLUME, TINY))
    fields = sim.fields()
    big = np.random.default_rng(0).random((40, 40, 40)).astype(np.float32)
    v = np.random.default_rng(1).random((3000, 3))
    faces = np.arange(3000).reshape(-1, 3)
    writers = {
        "frame.vdb": lambda p: vdb.write_frame(p, (0, 0, 0), 0.01, {"density": big, "temperature": big},
                                               fields["velocity"]),
        "mesh.ply": lambda p: meshes.write_mesh(p, v, faces, v[:, 0], v[:, 1]),
        "mesh.vtp": lambda p: meshes.write_mesh(p, v, faces, v[:, 0], v[:, 1]),
        "checkpoint.npz": lambda p: checkpoint.save(p, {"x": sim.fluid.state}, {"frame": 1}),
        "run.json": lambda p: write_json(p, {"a": list(range(5000))}),
    }
    for name, write in writers.items():
        with file_size_limit(4096):
            with pytest.raises(OSError) as e:
                write(str(tmp_path / name))
        assert e.value.errno == errno.EFBIG, (name, e.value)
        assert os.listdir(tmp_path) == [], name
    captured = capfd.readouterr()
    assert "Exception ignored" not in captured.err and "Traceback" not in captured.err
    for name, write in writers.items():  # and without the limit they work
        write(str(tmp_path / name))
    assert sorted(os.listdir(tmp_path)) == sorted(writers)


def test_a_file_size_limit_during_a_run_is_one_line_exit_2(base_run, tmp_path, capsys):
    """ulimit -f below one VDB frame (real, this process; the kernels are loaded already): the
    run stops at frame 1 with exit 2 naming the VDB, status "failed", no temporary file."""
    out = tmp_path / "run"
    runner = Runner(load_scene(PLUME, TINY), str(out))
    with file_size_limit(12 * 1024):
        with pytest.raises(RunError) as e:
            runner.run()
    assert e.value.exit_code == 2
    assert str(e.value).startswith(f"cannot write {out / 'vdb' / 'plume_0001.vdb'}: File too large; the file size "
                                   f"limit (ulimit -f) is 12288 bytes (EFBIG); no frame was complete")
    m = json.load(open(out / "run.json"))
    assert m["status"] == "failed" and m["frames"] == [] and temp_files(out) == []


# -- Ctrl-C ------------------------------------------------------------------------------------------
def test_a_second_ctrl_c_in_a_frame_stops_at_once_and_resume_finishes(tmp_path, capsys, monkeypatch):
    """Two SIGINTs (real signals to this process) in the middle of frame 2: exit 130, status
    "interrupted", frame 1 listed, no temporary file; --resume finishes."""
    from sim.simulation import Simulation

    real = Simulation.substep

    def substep(self, dt):
        if self.frame == 1:
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)
        real(self, dt)

    monkeypatch.setattr(Simulation, "substep", substep)
    out = tmp_path / "run"
    code, err = cli(capsys, "--out", out)
    assert code == 130
    assert one_line(err) == "firesim: interrupted during frame 2; frame 1 is intact; continue with --resume"
    m = json.load(open(out / "run.json"))
    assert m["status"] == "interrupted" and [f["index"] for f in m["frames"]] == [1] and temp_files(out) == []
    monkeypatch.setattr(Simulation, "substep", real)
    code, err = cli(capsys, "--out", out, "--resume")
    assert code == 0 and [f["index"] for f in json.load(open(out / "run.json"))["frames"]] == [1, 2, 3]


def test_a_second_ctrl_c_during_the_first_ones_shutdown(tmp_path, capsys, monkeypatch):
    """The first SIGINT in frame 2 asks to stop after it; the second comes while the run writes
    its "interrupted" status: still exit 130, one line, the status written."""
    from sim.simulation import Simulation

    real_step, real_write = Simulation.substep, Runner._write_manifest
    sent = []

    def substep(self, dt):
        if self.frame == 1 and not sent:
            sent.append(1)
            os.kill(os.getpid(), signal.SIGINT)
        real_step(self, dt)

    def write(self):
        if self.manifest["status"] == "interrupted" and len(sent) == 1:
            sent.append(2)
            os.kill(os.getpid(), signal.SIGINT)
        real_write(self)

    monkeypatch.setattr(Simulation, "substep", substep)
    monkeypatch.setattr(Runner, "_write_manifest", write)
    out = tmp_path / "run"
    code, err = cli(capsys, "--out", out)
    assert code == 130 and sent == [1, 2]
    assert one_line(err) == "firesim: interrupted during frame 3; frames 1..2 are intact; continue with --resume"
    m = json.load(open(out / "run.json"))
    assert m["status"] == "interrupted" and [f["index"] for f in m["frames"]] == [1, 2] and temp_files(out) == []


def test_ctrl_c_before_the_run_starts_is_exit_130_without_traceback(capsys, monkeypatch):
    import sim.scene

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sim.scene, "load_scene", interrupted)
    code, err = cli(capsys, "--out", "/nonexistent")
    assert code == 130 and one_line(err) == "firesim: interrupted"


def test_stale_temporary_files_are_removed_and_a_resumed_run_leaves_none(copy_of, capsys):
    for p in (".run.json.k1l2m3n4.tmp", "vdb/.plume_0003.vdb.a1b2c3d4.tmp", ".checkpoint.npz.zz99yy88.tmp"):
        (copy_of / p).write_text("left by a killed run")
    (copy_of / ".my.tmp").write_text("mine")  # not a name firesim gives a temporary file
    code, err = cli(capsys, "--out", copy_of, "--resume")
    assert code == 0, err
    assert temp_files(copy_of) == [".my.tmp"]


# -- nesting, numbers, memory ------------------------------------------------------------------------
@pytest.mark.parametrize("text, where", [
    ("a = " + "[" * 500 + "]" * 500, "s.toml:1: arrays or inline tables nest deeper than 32 levels"),
    ("x = 1\na = " + "{b = " * 500 + "1" + "}" * 500, "s.toml:2: arrays or inline tables nest deeper than 32"),
    ("[" + ".".join(["a"] * 5000) + "]\nx = 1", "tables and arrays nest deeper than 32 levels (at a.a.a.a"),
    (".".join(["a"] * 5000) + " = 1", "tables and arrays nest deeper than 32 levels (at a.a.a.a"),
])
def test_deep_nesting_in_a_file_is_one_line_exit_2(tmp_path, capsys, text, where):
    p = tmp_path / "s.toml"
    p.write_text(text)
    code, err = cli(capsys, command="validate", scene=p, sets=[])
    assert code == 2 and where in one_line(err)


@pytest.mark.parametrize("override, words", [
    (".".join(["a"] * 5000) + "=1", "the key has 5000 parts; tables nest at most 32 deep"),
    ("domain.size=" + "[" * 500 + "]" * 500, "arrays or inline tables nest deeper than 32 levels"),
    ("a=" + "{b=" * 40 + "1" + "}" * 40, "arrays or inline tables nest deeper than 32 levels"),
])
def test_deep_nesting_through_set_is_one_line_exit_2(capsys, override, words):
    code, err = cli(capsys, command="validate", sets=[override])
    assert code == 2 and words in one_line(err)


@pytest.mark.parametrize("override, words", [
    ("domain.size=[1e300, 1, 1]", "domain.size.0: value 1e+300 is out of range: a number other than 0 lies between "
                                  "1e-30 and 1e+30 in magnitude"),
    ("domain.size=[2e4, 1, 1]", "domain.size.0: value 20000.0 is out of range: allowed > 0.0 and <= 10000.0 [m]"),
    ("time.fps=1e-300", "time.fps: value 1e-300 is out of range"),
    ("time.fps=0.001", "time.fps: value 0.001 is out of range: allowed >= 0.01 and <= 1000.0 [1/s]"),
    ("seed=99999999999", "seed: value 99999999999 is out of range: integers are at most 2147483647"),
    ("domain.gravity=[0, -1e5, 0]", "domain.gravity.1: value -100000.0 is out of range"),
])
def test_numbers_must_be_finite_and_physical(capsys, override, words):
    code, err = cli(capsys, command="validate", sets=[override])
    assert code == 2 and words in one_line(err)


@pytest.mark.parametrize("scene, override, key, part", [
    (PLUME, "domain.resolution=1024", "domain.resolution", "the fluid grid of 512x1024x512 = 268,435,456 cells"),
    (MATCH, "ffd.segments=1e9", "solids.match.ffd.segments", "match's stick FFD lattice of 1000000000 segments"),
    (PAPER, "ffd.sheet_dims=[100000, 100000]", "solids.sheet.ffd.sheet_dims", "sheet FFD lattice of 100000x100000"),
    (MATCH, "solids.match.cell_size=2e-6", "solids.match.cell_size", "match's local grid of"),
])
def test_the_memory_estimate_refuses_a_scene_too_large_naming_the_key(tmp_path, capsys, monkeypatch,
                                                                       scene, override, key, part):
    """The machine has 16 GB free (mocked, so the test does not depend on the machine's memory)."""
    import sim.resources

    monkeypatch.setattr(sim.resources, "host_memory_available", lambda: 16e9)
    code, err = cli(capsys, command="validate", scene=scene, sets=[override])
    line = one_line(err)
    assert code == 2 and f"{key}: the run needs an estimated " in line and part in line
    assert "of memory on cpu" in line and "more than the 16 GB available" in line
    code, err = cli(capsys, "--out", tmp_path / "run", scene=scene, sets=[override])
    assert code == 2 and f"{key}: the run needs an estimated " in err
    assert not (tmp_path / "run").exists()  # refused before anything was made or allocated


def test_the_memory_estimate_is_within_a_factor_of_what_is_allocated():
    """Per part, the estimate's device bytes lie within [0.7, 2] of the Warp arrays the part
    really allocates (a large lattice, so its fixed overhead does not count)."""
    import warp as wp

    from sim.resources import estimate
    from sim.simulation import Simulation

    from test_checkpoint_state import all_arrays

    scene = load_scene(MATCH, ["domain.resolution=16", "ffd.segments=3000"])
    parts = {p["key"][-1]: p["device"] for p in estimate(scene)}
    sim = Simulation(scene)

    def size(arrays):
        return sum(a.capacity for a in arrays.values() if isinstance(a, wp.array))

    body = size(all_arrays(sim.bodies["match"]))
    coupler = size(all_arrays(sim.coupler)) - body
    for key, measured in (("resolution", size(all_arrays(sim.fluid))), ("cell_size", body), ("segments", coupler)):
        assert 0.7 <= parts[key] / measured <= 2.0, (key, parts[key], measured)


@pytest.mark.parametrize("sets, words", [
    (["time.fps=0.01", "solids.match.material.conductivity=100"],
     "time.fps: a frame of 100 s would take solid 'match' 1.68e+07 conduction sub-cycles"),
    (["solids.match.material.conductivity=1e4"],
     "solids.match.material: a frame of 0.0333 s would take solid 'match' 5.61e+05 conduction sub-cycles"),
])
def test_a_frame_that_would_sub_cycle_the_solid_for_ever_is_refused(tmp_path, capsys, sets, words):
    code, err = cli(capsys, "--out", tmp_path / "run", scene=MATCH, sets=["domain.resolution=12"] + sets)
    assert code == 2 and words in one_line(err) and "more than 100,000" in err
    assert not (tmp_path / "run" / "run.json").exists()


# -- meaningless input -------------------------------------------------------------------------------
@pytest.mark.parametrize("override, key, words", [
    ("solids.match.pose.position=[1.0, 0.0, 0.0]", "solids.match.pose.position", "lies entirely outside the domain"),
    ("solids.match.shape.length=0.5", "solids.match.shape", "the solid is 0.5 m along x (posed), larger than the "
                                                            "domain's 0.06 m"),
    ("ignition.lighter.center=[0.5, 0.0, 0.0]", "ignition.lighter.center", "lies outside the domain"),
    ("domain.ambient_temperature=1e6", "domain.ambient_temperature", "1e+06 K is not below domain.max_temperature "
                                                                     "= 5000 K"),
    ("ignition.lighter.temperature=1e8", "ignition.lighter.temperature", "1e+08 K is not below"),
    ("solids.match.material.flame_temperature=6000", "solids.match.material.flame_temperature", "6000 K is not below"),
])
def test_geometry_and_temperatures_that_mean_nothing_are_refused(capsys, override, key, words):
    code, err = cli(capsys, command="validate", scene=MATCH, sets=[override])
    assert code == 2 and f"{key}: " in err and words in one_line(err)


def test_a_higher_ceiling_admits_a_hotter_igniter(capsys):
    code, err = cli(capsys, command="validate", scene=MATCH,
                    sets=["ignition.lighter.temperature=1e4", "domain.max_temperature=2e4"])
    assert code == 0, err


@pytest.mark.parametrize("overrides, words", [
    (["ignition.lighter.center=[0.01, 0.02, 0.0]"],
     "firesim: warning: ignition.lighter: the hot box [0.006, 0.017, -0.003] .. [0.014, 0.023, 0.003] m touches no "
     "solid: it heats only the gas"),
    (["ignition.lighter.end=31", "ignition.lighter.start=30"],
     "firesim: warning: ignition.lighter.start: the igniter turns on at 30 s, when the run has ended (600 frames at "
     "30 fps = 20 s): it never acts"),
    (["solids.match.pose.position=[0.03, 0.0, 0.0]"],
     "firesim: warning: solids.match: part of the solid (world box [0.03, -0.0016, -0.0016] .. [0.075, 0.0016, "
     "0.0016] m) lies outside the domain"),
])
def test_meaningless_but_allowed_input_is_warned_about(capsys, overrides, words):
    code, err = cli(capsys, command="validate", scene=MATCH, sets=overrides)
    assert code == 0 and words in err


@pytest.mark.parametrize("frames", [0, 100001])
def test_frames_obeys_the_bound_of_time_frames(tmp_path, capsys, frames):
    code, err = cli(capsys, "--out", tmp_path / "run", "--frames", frames)
    assert code == 2 and one_line(err) == (f"firesim: error: --frames {frames}: must be between 1 and 100000 "
                                           f"(the bound of time.frames)")
    assert not (tmp_path / "run").exists()


def test_a_gas_hotter_than_the_ceiling_stops_the_run_naming_field_and_frame(tmp_path):
    runner = Runner(load_scene(PLUME, TINY), str(tmp_path / "run"))
    real = runner.sim.advance_frame

    def overheated():
        rec = real()
        if rec["index"] == 2:
            t = runner.sim.fluid.temperature.numpy()
            t[2, 2, 2] = 1.0e5  # finite, so not a NaN: the ceiling finds it
            runner.sim.fluid.temperature.assign(t)
            rec.update(runner.sim.stats())
        return rec

    runner.sim.advance_frame = overheated
    with pytest.raises(RunError, match=r"the simulation blew up: the gas temperature reached 1e\+05 K in field "
                                       r"fluid\.temperature at frame 2 \(t = 0\.0667 s\), above "
                                       r"domain\.max_temperature = 5000 K; frames 1\.\.1 are intact") as e:
        runner.run()
    assert e.value.exit_code == 1
    m = json.load(open(tmp_path / "run" / "run.json"))
    assert m["status"] == "failed" and [f["index"] for f in m["frames"]] == [1]
    assert "above domain.max_temperature = 5000 K at frame 2" in m["error"]
    # a solid's temperature, from the same per-frame statistics
    record = {"index": 4, "time": 0.13, "fluid": {"max_temperature": 900.0},
              "solids": {"match": {"max_temperature": 7000.0}}}
    with pytest.raises(RunError, match=r"the solid 'match' temperature reached 7000 K in field "
                                       r"solid:match\.temperature at frame 4"):
        runner._check_temperatures(record)


# -- files and messages ------------------------------------------------------------------------------
def test_files_honour_the_umask(tmp_path, capsys):
    old = os.umask(0o027)
    try:
        code, err = cli(capsys, "--out", tmp_path / "run", "--frames", "1")
    finally:
        os.umask(old)
    assert code == 0, err
    out = tmp_path / "run"
    for p in ("run.json", "checkpoint.npz", "vdb/plume_0001.vdb"):
        assert oct(os.stat(out / p).st_mode & 0o777) == oct(0o640), p
    for p in (out, out / "vdb"):
        assert oct(os.stat(p).st_mode & 0o777) == oct(0o750), p


def test_no_cuda_warning_on_a_machine_without_a_gpu_unless_one_is_asked_for(tmp_path):
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("a CUDA device exists here")
    env = dict(os.environ, PYTHONPATH=ROOT)
    info = subprocess.run([sys.executable, "-m", "sim.cli", "info"], capture_output=True, text=True, cwd=ROOT,
                          env=env, timeout=120)
    assert info.returncode == 0 and "Warp CUDA warning" not in info.stderr and "Warp CUDA" not in info.stdout
    assert "no CUDA driver found" in info.stdout
    run = subprocess.run([sys.executable, "-m", "sim.cli", "run", PLUME, "--device", "cuda", "--out",
                          str(tmp_path / "run")], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert run.returncode == 2 and "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver" in run.stderr
    assert "no CUDA device is available here (use --device cpu)" in run.stderr
