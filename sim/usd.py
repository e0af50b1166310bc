"""``firesim usd RUN_DIR``: (re)build a run's USD stage, ``run.usda``, from the files it lists.

The runner writes the stage after every output frame where usd-core is installed; this command
makes it for a run written without it, or again after the files changed. Each listed frame's mesh
(PLY, else VTP) becomes its clip ``meshes/NAME/NAME_0001.usdc``; the VDB frames are referenced as
they are. The layout is in ``sim/output/usd.py`` and docs/output.md.
"""
from __future__ import annotations

import os
import sys


def add_parser(sub) -> None:
    p = sub.add_parser("usd", help="write a run's USD stage (run.usda: time-sampled meshes, the VDB volume)")
    p.add_argument("dir", help="run directory (holds run.json)")


def main(args) -> int:
    from .output import usd
    from .runner import MANIFEST, RunError, RunLock, read_manifest

    run_dir = args.dir
    if not os.path.isdir(run_dir):
        print(f"firesim: error: {run_dir}: no such run directory", file=sys.stderr)
        return 2
    path = os.path.join(run_dir, MANIFEST)
    if not os.path.isfile(path):
        print(f"firesim: error: {run_dir}: no {MANIFEST} here: not a firesim run directory (make one with "
              f"'firesim run')", file=sys.stderr)
        return 2
    try:
        usd.import_pxr()
    except usd.USDUnavailable as e:
        print(f"firesim: error: {e}", file=sys.stderr)
        return 2
    lock = RunLock(run_dir)
    try:
        lock.acquire()
        manifest = read_manifest(path, hint="'firesim usd' reads the run it describes")
        n = rebuild(run_dir, manifest)
    except RunError as e:
        print(f"firesim: {e}", file=sys.stderr)
        return e.exit_code
    except OSError as e:
        from .runner import os_reason

        print(f"firesim: error: cannot write in {run_dir}: {e.filename + ': ' if e.filename else ''}"
              f"{os_reason(e)}", file=sys.stderr)
        return 2
    finally:
        lock.release()
    stage = os.path.abspath(os.path.join(run_dir, usd.STAGE))
    print(f"usd: {stage} ({n['frames']} frame{'s' if n['frames'] != 1 else ''}, meshes of "
          f"{', '.join(n['solids']) or 'no solid'}, {n['vdb']} VDB frame{'s' if n['vdb'] != 1 else ''})")
    return 0


def read_mesh(path: str):
    """(vertices, faces, temperature, char, velocity) of a firesim PLY or VTP file."""
    import numpy as np

    if path.endswith(".ply"):
        from .output.meshes import read_ply

        verts, faces, arrays = read_ply(path)
        n = len(verts)
        vel = (np.stack([arrays[c] for c in ("vx", "vy", "vz")], axis=1)
               if all(c in arrays for c in ("vx", "vy", "vz")) else np.zeros((n, 3)))
        return verts, faces, arrays.get("temperature", np.zeros(n)), arrays.get("char", np.zeros(n)), vel
    import pyvista as pv

    mesh = pv.read(path)
    n = mesh.n_points
    faces = np.asarray(mesh.faces).reshape(-1, 4)[:, 1:] if mesh.n_cells else np.zeros((0, 3), dtype=np.int64)
    pd = mesh.point_data
    return (np.asarray(mesh.points), faces, np.asarray(pd["temperature"]) if "temperature" in pd else np.zeros(n),
            np.asarray(pd["char"]) if "char" in pd else np.zeros(n),
            np.asarray(pd["velocity"]) if "velocity" in pd else np.zeros((n, 3)))


def _inside(run_dir: str, rel: str) -> str:
    """The path of ``rel`` in ``run_dir``, refused (RunError, exit 2) when it resolves outside it
    (a folder linked elsewhere), as the runner refuses it."""
    from .runner import RunError

    full = os.path.join(run_dir, rel)
    root, real = os.path.realpath(run_dir), os.path.realpath(full)
    if os.path.commonpath([root, real]) != root:
        raise RunError(f"refusing to write {full}: it resolves to {real}, outside the run directory {root}", 2)
    return full


def rebuild(run_dir: str, manifest: dict) -> dict:
    """Every listed frame's mesh clips from its PLY or VTP file, then the stage. Returns counts."""
    from .output import usd
    from .output.usd import _relative

    solids = set()
    frames = 0
    for f in manifest.get("frames", []):
        index = f["index"]
        meshes = (f.get("files") or {}).get("meshes") or {}
        wrote = False
        for name, entry in meshes.items() if isinstance(meshes, dict) else ():
            if not (isinstance(name, str) and usd._NAME.fullmatch(name)) or not isinstance(entry, dict):
                continue
            target = _inside(run_dir, usd.clip_path(name, index))
            for fmt in ("ply", "vtp"):
                rel = _relative(run_dir, entry.get(fmt))
                if rel:
                    v, fc, temp, char, vel = read_mesh(os.path.join(run_dir, rel))
                    usd.write_mesh_clip(target, name, index, v, fc, temp, char, vel)
                    solids.add(name)
                    wrote = True
                    break
        frames += wrote or bool(_relative(run_dir, (f.get("files") or {}).get("vdb")))
    for name in solids:
        _inside(run_dir, usd.manifest_path(name))
    _inside(run_dir, usd.STAGE)
    usd.write_stage(run_dir, manifest)
    _, vdbs = usd.stage_frames(run_dir, manifest)
    return {"frames": frames, "solids": sorted(solids), "vdb": len(vdbs)}
