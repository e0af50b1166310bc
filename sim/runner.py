"""The time loop of ``firesim run``: frames, files, the run manifest, checkpoints and resume.

Per frame, in this order: simulate, check every field for NaN/Inf (on the device, one small host
read) and the temperatures against ``domain.max_temperature``, copy the frame's output to the host
(the gas fields, each solid's world surface, level set and char, and the checkpoint's arrays where
one is due: the state at the frame boundary), and hand that copy to the background writer
(``output/writer.py``) while the next frame simulates. The writer, one thread, takes the frames in
order and for each writes the VDB and meshes under temporary names and renames them, lists the
frame in ``run.json``, and only then writes the checkpoint. A crash or Ctrl-C therefore never
leaves a listed frame half written, and ``--resume`` continues from the last checkpoint as if the
run had never stopped: frames listed after it are dropped and simulated again, and without any
checkpoint yet it starts over. (The other order loses a frame: a process killed between a
checkpoint and the listing of its frame would resume after a frame it never listed.) The status
is ``complete`` only once the last frame's checkpoint is written, and ``run`` returns only when the
writer has written everything. At most ``output.writer.DEPTH`` (2) frames are in flight, being
written or waiting, in host memory; the main thread waits before it hands over another. The
progress callback sees a frame once it is handed over. A failure of the simulation
(NaN, too hot, a lattice), a Ctrl-C and the end of the run first let the writer finish the frames
handed to it, so every frame simulated before is listed; a write error stops the writer (the
frames queued after it are dropped) and the run, as before, with exit 2.

The run directory is the run's own:
- Every path written is checked to resolve inside it (a symlinked ``vdb/`` pointing elsewhere is
  refused), and the names in paths (the scene's, the solids') are validated by the scene schema.
- A lock (``LOCK``: an flock held for the run's life, the holder's PID inside) makes a second run
  into the same directory exit 2 naming the holder; the lock of a process that died is free again
  (the kernel drops it), and the stale file is taken over.
- ``--force`` removes only what firesim wrote there: the files ``run.json`` lists, the names
  firesim gives files in ``vdb/``, ``meshes/``, ``render/`` and ``plots/`` for that run's scene,
  its checkpoint and its temporary files; anything else in those folders (or a ``run.json`` that
  is not a firesim manifest) makes it refuse with exit 2, naming the file. Other files at the top
  of the directory are left alone.
- An OS error while writing (permission, read-only, not a directory, disk full, file too large)
  stops the run with exit 2 and one line naming the path and the problem; its status becomes
  "failed" with the reason, its temporary files are removed, and the frames listed before stay
  complete (free space and ``--resume``). A corrupt, truncated or foreign ``run.json`` or
  ``checkpoint.npz`` is refused on ``--resume`` with exit 2, and so is a checkpoint whose frame,
  time, substeps or scene hash does not match ``run.json``.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import platform
import re
import functools
import signal
import socket
import threading
import time
import warnings
from typing import NamedTuple

import numpy as np

from . import checkpoint
from .output.files import TEMP_NAME, remove_quietly, write_json
from .output.writer import FrameWriter
from .scene import Scene, TimeConfig, to_dict
from .schema import NAME_PATTERN, SceneError

MANIFEST = "run.json"
CHECKPOINT = "checkpoint.npz"
STAGE_FILES = ("run.usda", "run.usdc")
"""The run's USD stage (``output/usd.py`` writes run.usda); ``--force`` removes them when they are
firesim's (``_is_stage``)."""
LOCK = ".firesim.lock"
OUTPUT_DIRS = ("vdb", "meshes", "render", "plots", "blender")
"""firesim's folders in a run directory (``render/``, ``plots/`` and ``blender/`` are ``firesim render``,
``firesim plot`` and ``firesim blender``'s)."""


def _max_frames() -> int:
    import dataclasses

    for f in dataclasses.fields(TimeConfig):
        if f.name == "frames":
            return int(f.metadata["le"])
    raise AssertionError("TimeConfig.frames has no bound")


MAX_FRAMES = _max_frames()
"""The bound of ``time.frames``, which ``--frames`` obeys too."""


class RunError(RuntimeError):
    """A run that cannot go on (NaN, an inverted lattice, interrupted, a file it cannot write);
    earlier frames and checkpoints stay intact. ``exit_code``: 1 the simulation failed, 2 the run
    directory or its files are in the way, 130 interrupted."""

    def __init__(self, message: str, exit_code: int = 1):
        super().__init__(message)
        self.exit_code = exit_code


class _WriteFailed(Exception):
    """A file of the run that could not be written (an OSError), or that would land outside the
    run directory (``text``)."""

    def __init__(self, path: str, error: OSError | None = None, text: str | None = None):
        super().__init__(path)
        self.path, self.error, self.text = path, error, text

    def message(self) -> str:
        return self.text or f"cannot write {self.path}: {os_reason(self.error)}"


def os_reason(e: OSError) -> str:
    """An OSError in words: 'No space left on device (ENOSPC)'."""
    name = errno.errorcode.get(e.errno or 0)
    text = e.strerror or str(e)
    return f"{text} ({name})" if name and name not in text else text


def versions() -> dict:
    import warp as wp

    from . import __version__

    out = {"firesim": __version__, "python": platform.python_version(), "warp": wp.__version__,
           "numpy": np.__version__}
    try:
        from .output.vdb import import_openvdb

        v = import_openvdb()
        out["openvdb"] = ".".join(str(x) for x in getattr(v, "LIBRARY_VERSION", ()))
    except Exception:
        out["openvdb"] = None
    try:  # usd-core, for the run's USD stage (optional)
        from pxr import Usd

        major, minor, patch = Usd.GetVersion()  # (0, 26, 11) is release 26.11
        out["usd"] = f"{minor}.{patch:02d}" if major == 0 else f"{major}.{minor}.{patch}"
    except Exception:
        out["usd"] = None
    return out


def frame_name(scene: Scene, index: int) -> str:
    return f"{scene.name}_{index:04d}"


def run_scene(scene_dict: dict) -> dict:
    """What must be the same for a run to continue: the resolved scene (``to_dict``, or
    ``run.json``'s ``scene``) but where its output goes (a run directory may be moved)."""
    out = dict(scene_dict)
    if isinstance(out.get("output"), dict):
        out["output"] = {k: v for k, v in out["output"].items() if k != "directory"}
    return out


def scene_hash(scene_dict: dict) -> str:
    """SHA-256 of ``run_scene(scene_dict)`` as canonical JSON."""
    text = json.dumps(run_scene(scene_dict), sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# -- the lock --------------------------------------------------------------------------------------
class RunLock:
    """An exclusive flock on ``DIR/.firesim.lock`` that holds the PID and host of its holder. The
    kernel releases it when the holder dies, so a stale lock file is simply taken over; the file is
    removed when the lock is released (a taker checks it locked the file that is still there)."""

    def __init__(self, directory: str):
        self.directory = directory
        self.path = os.path.join(directory, LOCK)
        self.fd = None
        self.stale = None  # the text of a dead holder's lock file that was taken over

    def acquire(self) -> None:
        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
            except OSError as e:
                raise RunError(f"cannot write {self.path}: {os_reason(e)}", 2) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = self._holder(fd)
                os.close(fd)
                raise RunError(f"{self.directory} is in use by another firesim run ({holder}); wait for it to end "
                               f"or choose another --out", 2) from None
            except OSError as e:
                os.close(fd)
                raise RunError(f"cannot lock {self.path}: {os_reason(e)}", 2) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # its holder removed it between our open and our lock: take the new one
                os.close(fd)
                continue
            old = os.pread(fd, 200, 0).decode("utf-8", "replace").strip()
            self.stale = old or None
            try:
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()} {socket.gethostname()}\n".encode(), 0)
            except OSError as e:
                os.close(fd)
                raise RunError(f"cannot write {self.path}: {os_reason(e)}", 2) from None
            self.fd = fd
            return
        raise RunError(f"cannot lock {self.path}: it keeps being replaced", 2)

    @staticmethod
    def _holder(fd) -> str:
        for _ in range(10):  # the holder writes its PID right after locking
            text = os.pread(fd, 200, 0).decode("utf-8", "replace").split()
            if text:
                pid = text[0]
                host = f" on {text[1]}" if len(text) > 1 and text[1] != socket.gethostname() else ""
                return f"PID {pid}{host}"
            time.sleep(0.02)
        return "PID unknown"

    @property
    def held(self) -> bool:
        return self.fd is not None

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None


# -- what is in a run directory --------------------------------------------------------------------
_RESUME_HINT = "use --force to start over (it refuses a run.json that is not firesim's)"


def read_manifest(path: str, hint: str = _RESUME_HINT) -> dict:
    """``run.json`` as firesim wrote it, or RunError (exit 2) naming the path, the problem and
    ``hint``."""
    try:
        with open(path, encoding="utf-8") as fh:
            m = json.load(fh)
    except OSError as e:
        raise RunError(f"cannot read {path}: {os_reason(e)}", 2) from None
    except (ValueError, UnicodeDecodeError, RecursionError) as e:
        what = "empty" if os.path.getsize(path) == 0 else f"not valid JSON ({str(e)[:120]})"
        raise RunError(f"{path} is {what}: a truncated or foreign file, not a firesim run manifest; {hint}",
                       2) from None
    problem = manifest_problem(m)
    if problem:
        raise RunError(f"{path} is not a firesim run manifest ({problem}); {hint}", 2)
    return m


def manifest_problem(m) -> str | None:
    """Why ``m`` is not a firesim run manifest, or None."""
    if not isinstance(m, dict):
        return f"a JSON {type(m).__name__}, not an object"
    if m.get("firesim_manifest") != 1:
        return "no 'firesim_manifest': 1"
    if not isinstance(m.get("scene"), dict):
        return "no 'scene' object"
    frames = m.get("frames")
    if not isinstance(frames, list):
        return "no 'frames' list"
    for n, f in enumerate(frames, 1):
        if not isinstance(f, dict):
            return f"frame entry {n} is not an object"
        if type(f.get("index")) is not int or f["index"] != n:
            return f"frame entry {n} has index {f.get('index')!r}, not {n}"
        if type(f.get("time")) not in (int, float) or type(f.get("substeps")) is not int:
            return f"frame {n} lacks its time or substeps"
    return None


def _is_checkpoint(path: str) -> bool:
    """Whether ``path`` is an npz with firesim's format key (cheap: the zip's names only)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            return "__format_version__.npy" in z.namelist()
    except (OSError, zipfile.BadZipFile, ValueError):
        return False


def _is_stage(path: str) -> bool:
    """Whether ``path`` is a USD stage firesim wrote (not a link; its layer data names firesim)."""
    if os.path.islink(path) or not os.path.isfile(path):
        return False
    from .output import usd

    if path.endswith(".usda"):
        return usd.is_firesim_stage(path)
    try:
        from pxr import Sdf

        layer = Sdf.Layer.OpenAsAnonymous(path)
        return layer is not None and "firesim" in dict(layer.customLayerData)
    except Exception:
        return False


def owned(manifest: dict | None):
    """A predicate on paths relative to the run directory: whether firesim wrote that file in
    ``OUTPUT_DIRS`` for the run of ``manifest`` (the files it lists, and the names firesim gives
    frames, meshes, series, renders and plots of that scene) or it is a temporary file of a
    firesim writer."""
    listed = set()
    pats = []
    if manifest:
        for f in manifest.get("frames", []):
            files = f.get("files") if isinstance(f, dict) else None
            if not isinstance(files, dict):
                continue
            if isinstance(files.get("vdb"), str):
                listed.add(os.path.normpath(files["vdb"]))
            for entry in (files.get("meshes") or {}).values() if isinstance(files.get("meshes"), dict) else ():
                if isinstance(entry, dict):
                    listed.update(os.path.normpath(p) for p in entry.values() if isinstance(p, str))
        scene = manifest.get("scene") or {}
        name = scene.get("name")
        if isinstance(name, str) and NAME_PATTERN.fullmatch(name):
            n = re.escape(name)
            pats += [rf"blender/{n}_\d{{4,}}\.png", rf"blender/{n}\.blend"]  # firesim blender's renders and .blend
            pats += [rf"vdb/{n}_\d{{4,}}\.vdb", rf"render/{n}_\d{{4,}}\.png", rf"render/{n}\.mp4",
                     rf"render/{n}\.mp4\.part\.mp4", rf"plots/{n}_curves\.png",
                     # firesim render --compare: NAME_vs_OTHER_0001.png, NAME_vs_OTHER.mp4
                     rf"render/{n}_vs_[A-Za-z0-9_-]{{1,64}}_\d{{4,}}\.png",
                     rf"render/{n}_vs_[A-Za-z0-9_-]{{1,64}}\.mp4(\.part\.mp4)?"]
        solids = scene.get("solids")
        for s in solids if isinstance(solids, dict) else ():
            if isinstance(s, str) and NAME_PATTERN.fullmatch(s):
                e = re.escape(s) + r"(?:_\d+)?"  # the solid, and the pieces that split off it (NAME_k)
                pats += [rf"meshes/(?P<s{len(pats)}>{e})/(?P=s{len(pats)})_\d{{4,}}\.(ply|vtp|usdc)",
                         rf"meshes/{e}\.vtp\.series",
                         rf"meshes/(?P<m{len(pats)}>{e})/(?P=m{len(pats)})_manifest\.usda"]
    rx = re.compile("|".join(f"(?:{p})" for p in pats)) if pats else None

    def test(rel: str) -> bool:
        rel = os.path.normpath(rel)
        if TEMP_NAME.match(os.path.basename(rel)):
            return True
        return rel in listed or bool(rx and rx.fullmatch(rel.replace(os.sep, "/")))

    return test


def foreign_files(out_dir: str, manifest: dict | None) -> list:
    """Paths (relative to ``out_dir``) in firesim's folders that firesim did not write for the run
    of ``manifest``: other files, links, and a folder that is not a directory."""
    test = owned(manifest)
    found = []
    for top in OUTPUT_DIRS:
        root = os.path.join(out_dir, top)
        if os.path.islink(root) or (os.path.lexists(root) and not os.path.isdir(root)):
            found.append(top)
            continue
        if not os.path.isdir(root):
            continue
        for d, dirs, files in os.walk(root, followlinks=False):
            for name in sorted(files):
                rel = os.path.relpath(os.path.join(d, name), out_dir)
                if os.path.islink(os.path.join(d, name)) or not test(rel):
                    found.append(rel)
            for name in sorted(dirs):
                if os.path.islink(os.path.join(d, name)):
                    found.append(os.path.relpath(os.path.join(d, name), out_dir))
            dirs[:] = [x for x in sorted(dirs) if not os.path.islink(os.path.join(d, x))]
    return found


def _listing(paths, n=5) -> str:
    shown = ", ".join(paths[:n])
    return shown + (f" and {len(paths) - n} more" if len(paths) > n else "")


class Runner:
    """Runs a scene into a directory. ``progress`` is called with each frame's record.

    The directory is locked from here until ``run`` returns (or ``close``)."""

    def __init__(self, scene: Scene, out_dir: str, *, device: str | None = None, frames: int | None = None,
                 force: bool = False, resume: bool = False, progress=None):
        from .resources import check_memory
        from .simulation import Simulation, resolve_device

        dev = resolve_device(device or scene.device)  # a missing GPU is refused before the directory is touched
        self.frames = frames or scene.time.frames
        if not 1 <= self.frames <= MAX_FRAMES:
            raise SceneError(f"must be between 1 and {MAX_FRAMES} (the bound of time.frames)",
                             source=f"frames = {self.frames}")
        check_memory(scene, dev)  # so is a scene too large for the memory here
        self.scene = scene
        self.out_dir = out_dir
        self.progress = progress
        self.stop_requested = False
        self.warned_outside = set()  # solids already warned about leaving the fluid domain
        self.manifest_path = os.path.join(out_dir, MANIFEST)
        self.checkpoint_path = os.path.join(out_dir, CHECKPOINT)
        self.lock = RunLock(out_dir)
        self._manifest_lock = threading.RLock()  # the writer thread lists frames; this one adds warnings
        self._writer = None  # the background FrameWriter while run() runs
        try:
            manifest, previous = self._open(force, resume)
            self.sim = Simulation(scene, device=device)
            if force and not resume:
                self._clear_outputs(previous)
            self.manifest = manifest or {
                "firesim_manifest": 1,
                "scene": to_dict(scene),
                "scene_file": scene.source,
                "versions": versions(),
                "device": self.sim.device,
                "grid": {"shape": list(self.sim.grid.shape), "dx": self.sim.grid.dx,
                         "origin": list(self.sim.grid.origin)},
                "status": "running",
                "frames": [],
            }
            if manifest is not None:
                self._restore()
            self._remove_temp_files()  # those of a run that was killed here
            if self.sim.frame < self.frames:
                self.manifest["status"] = "running"
                self.manifest.pop("error", None)
            self._write_manifest()
        except _WriteFailed as e:
            self.lock.release()
            raise RunError(e.message(), 2) from None
        except BaseException:
            self.lock.release()
            raise

    # -- the directory ----------------------------------------------------------------------------
    def _open(self, force: bool, resume: bool):
        """Create and lock the directory; refuse what is in the way. Returns (the manifest to
        continue, or None; the previous run's manifest that --force clears, or None)."""
        out = self.out_dir
        if os.path.lexists(out) and not os.path.isdir(out):
            raise SceneError(f"output path {out} exists and is not a directory")
        try:
            os.makedirs(out, exist_ok=True)
        except OSError as e:
            raise RunError(f"cannot create the run directory {out}: {os_reason(e)}", 2) from None
        self.lock.acquire()
        try:
            entries = [e for e in os.listdir(out) if e != LOCK and not TEMP_NAME.match(e)]
        except OSError as e:
            raise RunError(f"cannot read the run directory {out}: {os_reason(e)}", 2) from None
        if entries and not (force or resume):
            raise SceneError(f"output directory {out} is not empty: pass --force to overwrite it "
                             f"or --resume to continue the run in it")
        has_manifest = os.path.lexists(self.manifest_path)
        if resume:
            if has_manifest:
                manifest = read_manifest(self.manifest_path)
                if run_scene(manifest["scene"]) != run_scene(to_dict(self.scene)):
                    raise SceneError(f"--resume: the scene differs from the one that started the run in {out} "
                                     f"(compare with its run.json 'scene'); use --force to start over")
                return manifest, None
            foreign = foreign_files(out, None)
            if foreign:
                raise RunError(f"--resume: {out} holds no {MANIFEST}, so there is no run to continue, and firesim "
                               f"cannot tell its files from yours in it: {_listing(foreign)}; move them away or "
                               f"choose another --out", 2)
            return None, None
        if not force:
            return None, None
        previous = None
        if has_manifest:
            previous = read_manifest(self.manifest_path, hint="--force cannot tell firesim's files from yours "
                                                              "without it: move it away or choose another --out")
        foreign = foreign_files(out, previous)
        if os.path.lexists(self.checkpoint_path) and previous is None and not _is_checkpoint(self.checkpoint_path):
            foreign.append(CHECKPOINT)
        foreign += [n for n in STAGE_FILES if os.path.lexists(os.path.join(out, n))
                    and not _is_stage(os.path.join(out, n))]
        if foreign:
            raise RunError(f"--force: {out} holds files that firesim did not write: {_listing(foreign)}; "
                           f"--force removes only firesim's own files: move these away or choose another --out", 2)
        return None, previous

    def _clear_outputs(self, previous):
        """--force: remove the previous run's files (``foreign_files`` found nothing else), then its
        folders where they are empty."""
        out = self.out_dir
        test = owned(previous)
        try:
            for top in OUTPUT_DIRS:
                root = os.path.join(out, top)
                if not os.path.isdir(root) or os.path.islink(root):
                    continue
                for d, dirs, files in os.walk(root, topdown=False):
                    for name in files:
                        p = os.path.join(d, name)
                        if not os.path.islink(p) and test(os.path.relpath(p, out)):
                            os.remove(p)
                    try:
                        os.rmdir(d)
                    except OSError:  # not empty: a folder of the user's stays
                        pass
            for name in (MANIFEST, CHECKPOINT) + STAGE_FILES:
                p = os.path.join(out, name)
                if os.path.isfile(p) and not os.path.islink(p):
                    os.remove(p)
        except OSError as e:
            raise RunError(f"--force: cannot remove {e.filename}: {os_reason(e)}", 2) from None

    def _remove_temp_files(self) -> None:
        """Remove firesim's temporary files from the run directory and its folders (a run killed
        while writing leaves them; the lock keeps any other firesim run away)."""
        out = self.out_dir
        dirs = [out] + [os.path.join(out, t) for t in OUTPUT_DIRS]
        meshes = os.path.join(out, "meshes")
        if os.path.isdir(meshes) and not os.path.islink(meshes):
            dirs += [os.path.join(meshes, s) for s in self.sim.bodies]  # the scene's solids and their pieces
        for d in dirs:
            if not os.path.isdir(d) or os.path.islink(d):
                continue
            try:
                names = os.listdir(d)
            except OSError:
                continue
            for name in names:
                if TEMP_NAME.match(name) and not os.path.isdir(os.path.join(d, name)):
                    remove_quietly(os.path.join(d, name))

    def _path(self, rel: str) -> str:
        """The absolute path of ``rel`` in the run directory, refused (exit 2) when it resolves
        outside it (a name with a path in it, a symlinked folder)."""
        full = os.path.join(self.out_dir, rel)
        root = os.path.realpath(self.out_dir)
        real = os.path.realpath(full)
        if os.path.commonpath([root, real]) != root:
            raise _WriteFailed(full, text=f"refusing to write {full}: it resolves to {real}, outside the run "
                                          f"directory {root}")
        return full

    @contextlib.contextmanager
    def _writing(self, path: str):
        """OSError while writing ``path`` -> _WriteFailed naming it."""
        try:
            yield
        except OSError as e:
            raise _WriteFailed(path, e) from e

    def _write_manifest(self) -> None:
        path = self._path(MANIFEST)
        with self._manifest_lock, self._writing(path):
            write_json(path, self.manifest)

    def _restore(self):
        """Continue from the checkpoint: frames listed after it are dropped (they will be redone).
        Without a checkpoint (a run stopped before its first one was written) the run starts
        again from the beginning, its listed frames dropped and simulated again. A checkpoint that
        is not this run's (its frame not listed, its time, substeps or scene hash not those of
        run.json) or not readable is refused with exit 2 before anything is restored."""
        if not os.path.lexists(self.checkpoint_path):
            self.manifest["frames"] = []
            return
        path = self.checkpoint_path
        listed = {f["index"]: f for f in self.manifest["frames"]}
        want = scene_hash(self.manifest["scene"])

        def verify(extra):
            try:
                frame, t, n = int(extra["frame"]), float(extra["time"]), int(extra["substeps_total"])
            except (KeyError, TypeError, ValueError):
                raise checkpoint.CheckpointError(f"checkpoint {path} lacks its frame, time or substep count: it is "
                                                 f"not this run's; use --force to start over") from None
            if frame not in listed:
                have = f"frames 1..{len(listed)}" if listed else "no frames"
                raise checkpoint.CheckpointError(
                    f"checkpoint {path} is of frame {frame}, but {MANIFEST} lists {have}: the two do not belong "
                    f"together (a checkpoint is written only after its frame is listed); use --force to start over")
            if t != float(listed[frame]["time"]):
                raise checkpoint.CheckpointError(f"checkpoint {path} is at t = {t!r} s, but {MANIFEST} has frame "
                                                 f"{frame} at t = {listed[frame]['time']!r} s; use --force to start over")
            subs = sum(listed[i]["substeps"] for i in range(1, frame + 1))
            if n != subs:
                raise checkpoint.CheckpointError(f"checkpoint {path} counts {n} substeps to frame {frame}, but "
                                                 f"{MANIFEST} lists {subs}; use --force to start over")
            h = extra.get("scene_sha256")
            if h is not None and str(h) != want:
                raise checkpoint.CheckpointError(f"checkpoint {path} was written for another scene than {MANIFEST}'s "
                                                 f"(scene hash {str(h)[:12]}.., not {want[:12]}..); use --force "
                                                 f"to start over")

        try:  # the pieces that split off and the rigid world exist before their states are restored
            saved = checkpoint.extras(checkpoint.read(path))
            if "structure" in saved:
                try:
                    self.sim.rebuild(json.loads(str(saved["structure"])))
                except (ValueError, KeyError, TypeError) as e:
                    raise checkpoint.CheckpointError(f"checkpoint {path}: its solids cannot be rebuilt ({e}); "
                                                     f"use --force to start over") from None
            extra = checkpoint.load(path, self.sim.states(), verify=verify)
        except checkpoint.CheckpointError as e:
            raise RunError(str(e), 2) from None
        self.sim.restored()
        frame = int(extra["frame"])
        self.sim.frame = frame
        self.sim.time = float(extra["time"])
        self.sim.substeps_total = int(extra["substeps_total"])
        self.manifest["frames"] = [f for f in self.manifest["frames"] if f["index"] <= frame]

    # -- the loop ---------------------------------------------------------------------------------
    def close(self) -> None:
        """Release the run directory's lock (``run`` does this when it returns)."""
        self.lock.release()

    def run(self) -> dict:
        if not self.lock.held:  # a second run() of this Runner: the directory is locked again
            self.lock.acquire()
        old = None
        try:
            old = signal.signal(signal.SIGINT, self._on_sigint)
        except ValueError:  # not the main thread
            pass
        try:
            self._writer = FrameWriter()
            self._loop()
        except _WriteFailed as e:
            msg = e.message()
            self._stop("failed", msg)
            fix = "remove the link" if e.text else "make room or fix the permissions"
            raise RunError(f"{msg}; {self._intact()} (the run's status is 'failed': {fix}, then continue "
                           f"with --resume)", 2) from None
        except KeyboardInterrupt:  # a second Ctrl-C: stop now, in the middle of a frame
            try:
                signal.signal(signal.SIGINT, signal.SIG_IGN)  # a third one must not break the clean-up
            except ValueError:
                pass
            self._stop("interrupted", None)
            raise RunError(f"interrupted during frame {len(self.manifest['frames']) + 1}; {self._intact()}; "
                           f"continue with --resume", 130) from None
        except RunError:
            raise
        except Exception as e:
            self._stop("failed", f"{type(e).__name__}: {e}")
            raise
        finally:
            self._stop_writer()
            if old is not None:
                try:
                    signal.signal(signal.SIGINT, old)
                except ValueError:
                    pass
            self.lock.release()
        return self.manifest

    def _intact(self) -> str:
        n = len(self.manifest["frames"])
        return {0: "no frame was complete", 1: "frame 1 is intact"}.get(n, f"frames 1..{n} are intact")

    def _stop_writer(self) -> None:
        """Let the writer finish the frames handed to it (up to one that fails) and end it."""
        if self._writer is not None:
            self._writer.stop()
            self._writer = None

    def _drain(self) -> None:
        """Wait until the writer has written every frame handed to it (raises its write error)."""
        if self._writer is not None:
            self._writer.wait()

    def _stop(self, status: str, error: str | None) -> None:
        """Best effort after a failure: the writer finishes the frames handed to it (or stops at
        its first error), then the status (and reason) into run.json, temporary files removed. A
        second failure here (the disk still full) leaves the previous run.json."""
        self._stop_writer()
        self._remove_temp_files()
        self.manifest["status"] = status
        if error:
            self.manifest["error"] = error
        try:
            self._write_manifest()
        except (_WriteFailed, OSError):
            pass
        self._remove_temp_files()

    def _fail(self, error: str, message: str) -> None:
        """The simulation failed (NaN, too hot, a lattice): status "failed", RunError exit code 1.
        The frames handed to the writer are written first (a write error among them is the one
        reported, as it came first)."""
        self._drain()
        self.manifest["status"] = "failed"
        self.manifest["error"] = error
        try:
            self._write_manifest()
        except _WriteFailed as e:  # the failure to report is the simulation's; say this one too
            message += f" (and {e.message()})"
        raise RunError(message)

    def _loop(self) -> None:
        while self.sim.frame < self.frames:
            if self.stop_requested:
                self._drain()  # every frame simulated is written and listed first
                self.manifest["status"] = "interrupted"
                self._write_manifest()
                raise RunError(f"interrupted after frame {self.sim.frame}; continue with --resume", 130)
            record = self.sim.advance_frame()
            index = record["index"]
            bad = checkpoint.nonfinite(self.sim.checked_arrays())
            if bad is not None:
                self._fail(f"NaN or Inf in {bad} at frame {index}",
                           f"the simulation blew up: NaN or Inf in field {bad} at frame {index} "
                           f"(t = {record['time']:.4f} s); frames 1..{index - 1} are intact. "
                           f"Try a smaller time.cfl or more time.max_substeps.")
            self._check_temperatures(record)
            self._check_lattices(record)
            # host copies, taken here before the next frame changes the device arrays
            output = self._frame_output(index)
            record["files"] = output.files
            state = None
            if index % self.scene.output.checkpoint_every == 0 or index == self.frames:
                state = (checkpoint.host_states(self.sim.states()),
                         {"frame": self.sim.frame, "time": self.sim.time, "substeps_total": self.sim.substeps_total,
                          "scene_sha256": scene_hash(self.manifest["scene"]),
                          "structure": json.dumps(self.sim.structure(), sort_keys=True)})
            job = functools.partial(self._write_frame, output, _jsonable(record), state, self.sim.frame >= self.frames)
            self._writer.submit(job)
            if self.progress:
                self.progress(record)
        self._drain()

    def _write_frame(self, output: "_FrameOutput", entry: dict, state, last: bool) -> None:
        """The writer thread's job for one frame: its files, its listing in run.json, then its
        checkpoint (``state``: host arrays and extra values, or None), and for the ``last`` frame
        the status ``complete``."""
        self._write_output(output)
        with self._manifest_lock:
            self.manifest["frames"].append(entry)
            self.manifest["status"] = "running"
        self._write_manifest()
        if state is not None:
            path = self._path(CHECKPOINT)
            with self._writing(path):
                checkpoint.save(path, *state)
        if last:  # complete only once its last checkpoint is written
            self.manifest["status"] = "complete"
            self._write_manifest()
            self._remove_temp_files()

    def _check_temperatures(self, record: dict) -> None:
        """Gas or solid temperatures above ``domain.max_temperature`` stop the run as a NaN does
        (from the frame's statistics: no further host reads)."""
        ceiling = self.scene.domain.max_temperature
        index, t = record["index"], record["time"]
        hot = [("fluid.temperature", "gas", record["fluid"].get("max_temperature"))]
        hot += [(f"solid:{name}.temperature", f"solid {name!r}", s.get("max_temperature"))
                for name, s in record.get("solids", {}).items()]
        for field, what, value in hot:
            if value is not None and value > ceiling:
                self._fail(f"{what} temperature {value:.4g} K (field {field}) above domain.max_temperature "
                           f"= {ceiling:g} K at frame {index}",
                           f"the simulation blew up: the {what} temperature reached {value:.4g} K in field {field} "
                           f"at frame {index} (t = {t:.4f} s), above domain.max_temperature = {ceiling:g} K; "
                           f"frames 1..{index - 1} are intact. Try a smaller time.cfl or more time.max_substeps.")

    def _check_lattices(self, record: dict) -> None:
        """Per solid, from the frame's statistics: a lattice with inverted (or flat) tets stops
        the run, as a NaN does (the frame is not listed, status "failed", exit code 1); a lattice
        leaving the fluid domain is warned about once per solid and noted in ``warnings``."""
        index, t = record["index"], record["time"]
        for name, s in record.get("solids", {}).items():
            bad = s.get("lattice_inverted_tets") or 0
            if bad > 0:
                msg = (f"the FFD lattice of solid {name!r} could not be kept valid at frame {index}: {bad} of "
                       f"its {s.get('lattice_tets')} tets inverted or flat (smallest volume ratio "
                       f"{s.get('lattice_min_volume_ratio'):.3g})")
                self._fail(msg, f"{msg} (t = {t:.4f} s); frames 1..{index - 1} are intact. Try a smaller "
                                f"ffd.alpha or ffd.max_rotation_rate, or a finer ffd lattice.")
            out = s.get("lattice_outside_domain") or 0
            if out > 0 and name not in self.warned_outside:
                self.warned_outside.add(name)
                with self._manifest_lock:  # the writer thread may be writing run.json
                    if any(w.startswith(f"solid {name!r}: ") for w in self.manifest.get("warnings", [])):
                        continue  # a resumed run: warned before
                    msg = (f"solid {name!r}: {out} of its {len(s.get('lattice') or [])} FFD lattice vertices are "
                           f"outside the fluid domain at frame {index} (t = {t:.4f} s); the fluid sees that part "
                           f"of the solid only through its border cells (docs/ffd.md, 'Outside the fluid domain')")
                    self.manifest.setdefault("warnings", []).append(msg)
                warnings.warn(f"firesim: {msg}", RuntimeWarning, stacklevel=2)

    def _on_sigint(self, signum, frame):
        if self.stop_requested:  # a second Ctrl-C: stop now
            raise KeyboardInterrupt
        self.stop_requested = True

    # -- files ------------------------------------------------------------------------------------
    def _write_files(self, index: int) -> dict:
        """The frame's files, written now on this thread (``_frame_output`` then ``_write_output``):
        the VDB, the meshes and, where usd-core is installed, each solid's mesh clip and the run's
        USD stage (``output/usd.py``), each written atomically. Returns the frame's ``files``."""
        output = self._frame_output(index)
        self._write_output(output)
        return output.files

    def _frame_output(self, index: int) -> "_FrameOutput":
        """What frame ``index`` writes, as host arrays (main thread: the device work and the copies
        to the host happen here; nothing is written). Fresh arrays, so the next frame's steps
        cannot change them while the writer writes them (on the CPU, ``wp.array.numpy()`` is a view
        of the simulation's own memory: those are copied)."""
        out = self.scene.output
        files = {"vdb": None, "meshes": {}}
        t = self.sim.time
        if index % out.every != 0 and index != self.frames:
            return _FrameOutput(index, t, files, None, {})
        name = frame_name(self.scene, index)
        coupler = self.sim.coupler
        surfaces = {}

        def surface(sname):  # the deformed world surface, once per solid and frame
            if sname not in surfaces:
                surfaces[sname] = coupler.world_surface(sname, t)
            return surfaces[sname]

        vdb = None
        if out.vdb and out.grids:
            from . import __version__
            from .output.vdb import import_openvdb

            import_openvdb()  # without OpenVDB the run stops here, as it did when it wrote on this thread
            fields = self.sim.fields()
            private = _is_cpu(self.sim.device)
            fog = {g: (fields[g].copy() if private else fields[g])
                   for g in out.grids if g in ("density", "temperature", "flame", "fuel")}
            vel = fields["velocity"] if "velocity" in out.grids else None  # computed: already a fresh array
            level_sets = {}
            if "levelset" in out.grids and coupler is not None:
                for sname in self.sim.bodies:  # LEVEL_SET NAME, at the solid's own cell size
                    level_sets[sname] = coupler.world_level_set(sname, surface(sname))
            if "char" in out.grids and coupler is not None:
                for sname in self.sim.bodies:  # FOG_VOLUME char_NAME [0..1], beside the level set NAME
                    fog[f"char_{sname}"] = coupler.world_char(sname, t)
            rel = os.path.join("vdb", name + ".vdb")
            meta = {"scene": self.scene.name, "frame": int(index), "time": float(t),
                    "fps": float(self.scene.time.fps), "firesim_version": __version__}
            vdb = {"rel": rel, "origin": self.sim.grid.origin, "dx": self.sim.grid.dx, "fog": fog, "velocity": vel,
                   "level_sets": level_sets, "metadata": meta}
            files["vdb"] = rel
        meshes = {}
        if out.mesh_format and coupler is not None:
            usd = _usd_module()
            for sname in self.sim.bodies:
                meshes[sname] = surface(sname)
                entry = {fmt: os.path.join("meshes", sname, f"{sname}_{index:04d}.{fmt}") for fmt in out.mesh_format}
                if usd is not None:
                    entry["usdc"] = usd.clip_path(sname, index)
                files["meshes"][sname] = entry
        return _FrameOutput(index, t, files, vdb, meshes)

    def _write_output(self, output: "_FrameOutput") -> None:
        """Write the files of ``output`` (the writer thread, or ``_write_files``), each atomically;
        host work only (no Warp calls)."""
        index, t, files = output.index, output.time, output.files
        if output.vdb is not None:
            from .output import vdb

            v = output.vdb
            path = self._path(v["rel"])
            with self._writing(path):
                vdb.write_frame(path, v["origin"], v["dx"], v["fog"], v["velocity"], v["level_sets"],
                                backgrounds={"temperature": float(self.scene.domain.ambient_temperature)},
                                metadata=v["metadata"])
        usd = _usd_module()
        if output.meshes:
            from .output import meshes

            for sname, s in output.meshes.items():
                entry = files["meshes"][sname]
                for fmt, rel in entry.items():
                    if fmt == "usdc":
                        continue
                    path = self._path(rel)
                    with self._writing(path):
                        meshes.write_mesh(path, s.vertices, s.faces, s.temperature, s.char, s.velocity, time=t)
                if "usdc" in entry:
                    path = self._path(entry["usdc"])
                    with self._writing(path):
                        usd.write_mesh_clip(path, sname, index, s.vertices, s.faces, s.temperature, s.char,
                                            s.velocity)
                if "vtp" in entry:
                    series = [(os.path.relpath(f["files"]["meshes"][sname]["vtp"], "meshes"), f["time"])
                              for f in self.manifest["frames"] if f.get("index") != index
                              and f.get("files", {}).get("meshes", {}).get(sname, {}).get("vtp")]
                    series.append((os.path.relpath(entry["vtp"], "meshes"), t))
                    path = self._path(os.path.join("meshes", f"{sname}.vtp.series"))
                    with self._writing(path):
                        meshes.write_series(path, series)
        if usd is not None and (files["vdb"] or files["meshes"]):
            for sname in files["meshes"]:
                self._path(usd.manifest_path(sname))  # confined, as every path written
            path = self._path(usd.STAGE)
            frames = [f for f in self.manifest["frames"] if f.get("index") != index]
            frames.append({"index": index, "time": t, "files": files})
            with self._writing(path):
                usd.write_stage(self.out_dir, self.manifest, frames)


class _FrameOutput(NamedTuple):
    """One frame's output as host data, from the main thread to the writer (``Runner._frame_output``)."""

    index: int
    time: float
    files: dict
    """The run-relative paths the frame lists in run.json (``vdb``, ``meshes``: solid -> format -> path)."""
    vdb: dict | None
    """``vdb.write_frame``'s arguments (numpy arrays) and the path, or None: no VDB this frame."""
    meshes: dict
    """solid name -> ``coupling.coupler.WorldSurface`` (numpy arrays) of the frames with meshes."""


def _is_cpu(device: str) -> bool:
    """Whether ``device`` is Warp's CPU, where ``wp.array.numpy()`` shares the array's memory."""
    return str(device) == "cpu"


def _usd_module():
    """``sim.output.usd`` where usd-core (pxr) is importable, else None (the run writes no stage;
    ``firesim usd`` makes it later)."""
    from .output import usd

    return usd if usd.available() else None


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x
