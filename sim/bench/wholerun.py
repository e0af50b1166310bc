"""Whole runs as ``firesim run`` makes them, timed: how much of the wall time the output costs.

    python -m sim.bench.wholerun scenes/match_bend.toml --device cuda --res 128 --frames 30 --json w128.json
    python -m sim.bench.wholerun --memory --device cuda --res 512 --substeps 5 --json m512.json

A whole run goes through ``sim.runner.Runner``, the code path of ``firesim run``: the frame loop,
its checks, the host copies, the background writer, the VDB frames, the meshes, ``run.json`` and
the checkpoints, as the scene asks for them (``--set key=value`` as for ``firesim run``). Each
resolution runs twice in one process, with output (``on``) and without (``off``: no VDB, no
meshes, a checkpoint only after the last frame, which ``run`` always writes), after an untimed
two-frame warm-up run at resolution 16 with every output, so that every kernel is compiled before
either is timed. Per run, frame 1 (graph captures, the first output) is reported apart and the
figures are of frames 2..N:

* ``wall_s``: from the hand-over of frame 1 to the end of ``Runner.run`` (the writer's last
  frame and checkpoint included); ``sim_s_per_wall_s`` the simulated time over it;
* ``substeps_wall_s``: the sum of the frames' ``substeps_wall_s`` (``Simulation.advance_frame``:
  from the frame's CFL read to the end of its last substep, synchronised); ``outside_share`` the
  rest of ``wall_s`` as a share of it (decomposition, statistics, the NaN test, the host copies,
  waiting for the writer);
* ``output_adds``: on / off - 1 of ``wall_s``, and the same of the time outside the substeps per
  frame over off's ``wall_s`` (``output_adds_outside``, which a different substep count between the
  two runs does not move).

Where OpenVDB does not import (``--vdb auto``, or always with ``--vdb raw``), the VDB writer is
replaced by ``raw_write_frame``: the same arrays' bytes (float32, dense) written atomically to a
file of that size, and the result says ``"vdb": "raw substitute"``. A real VDB prunes inactive
voxels (a smaller file) but spends host time building its trees: the substitute measures the
transfer and the bytes, not OpenVDB.

``--memory``: ``firesim bench``'s coupled match scene (``sim.bench.run.match_scene``) at ``--res``,
the device memory in use after set-up and after ``--substeps`` timed substeps (Warp's memory
pool on CUDA: ``wp.get_mempool_used_mem_current`` / ``_high``; the bytes of every Warp array the
process owns on that device, on any device) per fluid cell, and the substep time (graph replays on
CUDA, each synchronised; median and minimum) after ``--warmup`` untimed substeps.
"""
from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import shutil
import statistics
import sys
import time

import numpy as np

RAW = "raw substitute"


# -- the raw stand-in for the VDB writer -------------------------------------------------------------
def raw_frame_arrays(fog: dict, velocity=None, level_sets: dict | None = None) -> list:
    """The arrays a VDB frame holds, as the contiguous float32 arrays the raw substitute writes:
    the fog grids, the velocity, each level set's values (a ``LevelSetGrid`` or a plain array)."""
    arrays = [np.ascontiguousarray(a, dtype=np.float32) for a in fog.values()]
    if velocity is not None:
        arrays.append(np.ascontiguousarray(velocity, dtype=np.float32))
    for phi in (level_sets or {}).values():
        arrays.append(np.ascontiguousarray(getattr(phi, "values", phi), dtype=np.float32))
    return arrays


def raw_write_frame(path: str, origin, dx: float, fog: dict, velocity=None, level_sets: dict | None = None,
                    **_ignored) -> int:
    """``sim.output.vdb.write_frame``'s stand-in: the frame's arrays' bytes, dense float32, one after
    the other, written to a temporary file renamed to ``path`` (as the VDB writer commits). Returns
    the bytes written (the file's size)."""
    from sim.output.files import commit, remove_quietly, temp_path_for

    tmp = temp_path_for(path)
    n = 0
    try:
        with open(tmp, "wb") as fh:
            for a in raw_frame_arrays(fog, velocity, level_sets):
                fh.write(memoryview(a).cast("B"))
                n += a.nbytes
        commit(tmp, path)
    except BaseException:
        remove_quietly(tmp)
        raise
    return n


class _NoOpenVDB:
    """What ``import_openvdb`` returns while the raw substitute stands in (the manifest's version)."""

    LIBRARY_VERSION = ()


@contextlib.contextmanager
def raw_vdb():
    """While inside: the runner's VDB frames are written by ``raw_write_frame``."""
    from sim.output import vdb

    saved = vdb.import_openvdb, vdb.write_frame
    vdb.import_openvdb, vdb.write_frame = (lambda: _NoOpenVDB), raw_write_frame
    try:
        yield
    finally:
        vdb.import_openvdb, vdb.write_frame = saved


def openvdb_available() -> bool:
    from sim.output.vdb import VDBUnavailable, import_openvdb

    try:
        import_openvdb()
        return True
    except VDBUnavailable:
        return False


# -- memory ------------------------------------------------------------------------------------------
def owned_array_bytes(device: str) -> int:
    """Bytes of every Warp array this process owns (not views) on ``device``, from the garbage
    collector's objects."""
    import warp as wp

    total, seen = 0, set()
    for o in gc.get_objects():
        if isinstance(o, wp.array) and o.deleter is not None and o.ptr and str(o.device) == str(device):
            if o.ptr not in seen:
                seen.add(o.ptr)
                total += int(o.capacity)
    return total


def device_memory(device: str) -> dict:
    """The device's memory in use now: Warp's pool (CUDA: current and high-water mark), the
    device's used bytes as the driver tells them (total - free) and the arrays owned here."""
    import warp as wp

    d = wp.get_device(device)
    out = {"arrays_bytes": owned_array_bytes(device), "mempool_current": None, "mempool_high": None,
           "driver_used": None}
    if d.is_cuda:
        out["driver_used"] = int(d.total_memory - d.free_memory)
        if wp.is_mempool_enabled(d):
            out["mempool_current"] = int(wp.get_mempool_used_mem_current(d))
            out["mempool_high"] = int(wp.get_mempool_used_mem_high(d))
    return out


def per_cell(mem: dict, cells: int, base: dict | None = None) -> dict:
    """Each of ``device_memory``'s figures per cell (the baseline ``base`` taken off where given)."""
    out = {}
    for k, v in mem.items():
        if v is None:
            out[k] = None
            continue
        b = (base or {}).get(k) or 0
        out[k] = (v - b) / cells if k != "mempool_high" else v / cells
    return out


# -- a whole run -------------------------------------------------------------------------------------
def load(scene_path: str, res: int, device: str, overrides=(), output: bool = True, frames: int = 1):
    """The scene as ``firesim run --set ...`` loads it; ``output`` False: no VDB, no meshes, a
    checkpoint after the last frame only."""
    from sim.scene import load_scene

    sets = [f"domain.resolution={int(res)}", f"device={json.dumps(device)}", *overrides]
    if not output:
        sets += ["output.vdb=false", "output.mesh_format=[]", f"output.checkpoint_every={int(frames)}"]
    return load_scene(scene_path, sets)


def _du(path: str) -> tuple[int, int]:
    n = size = 0
    for d, _, files in os.walk(path):
        for f in files:
            try:
                size += os.path.getsize(os.path.join(d, f))
                n += 1
            except OSError:
                pass
    return n, size


def run_whole(scene_path: str, res: int, frames: int, device: str, out_dir: str, overrides=(),
              output: bool = True, raw: bool = False, log=None) -> dict:
    """One ``firesim run`` into ``out_dir`` (cleared first), timed (see the module's text)."""
    from sim.runner import Runner

    scene = load(scene_path, res, device, overrides, output, frames)
    if os.path.isdir(out_dir):
        shutil.rmtree(out_dir)
    scene.output.directory = out_dir
    stamps, records = [], []

    def progress(rec):
        stamps.append(time.perf_counter())
        records.append({k: rec[k] for k in ("index", "time", "substeps", "wall_s", "substeps_wall_s")})
        if log:
            log(f"  frame {rec['index']}: {rec['substeps']} substeps, {rec['wall_s']:.3f} s "
                f"(substeps {rec['substeps_wall_s']:.3f} s)")

    gc.collect()  # the previous runs' arrays freed before the baseline
    base = device_memory(device)
    with raw_vdb() if raw else contextlib.nullcontext():
        t0 = time.perf_counter()
        runner = Runner(scene, out_dir, frames=frames, force=True, progress=progress)
        t_setup = time.perf_counter()
        mem = device_memory(runner.sim.device)
        runner.run()
        t_end = time.perf_counter()
    sim = runner.sim
    cells = int(sim.fluid.temperature.size)
    later = records[1:]
    wall = t_end - stamps[0] if later else t_end - t_setup
    sub = sum(r["substeps_wall_s"] for r in later)
    n_sub = sum(r["substeps"] for r in later)
    files, nbytes = _du(out_dir)
    o = scene.output
    rec = {
        "scene": scene_path, "resolution": int(res), "grid": list(sim.grid.shape), "cells": cells,
        "device": sim.device, "frames": frames, "timed_frames": len(later), "frame_dt": scene.frame_dt,
        "overrides": list(overrides), "output": output,
        "vdb": (RAW if raw else "openvdb") if (output and o.vdb) else None,
        "output_settings": {"vdb": o.vdb, "grids": list(o.grids), "mesh_format": list(o.mesh_format),
                            "every": o.every, "checkpoint_every": o.checkpoint_every},
        "setup_s": t_setup - t0, "first_frame_s": stamps[0] - t_setup,
        "first_frame_substeps": records[0]["substeps"],
        "wall_s": wall, "wall_to_last_frame_s": stamps[-1] - stamps[0] if later else 0.0,
        "substeps_wall_s": sub, "frame_wall_s": sum(r["wall_s"] for r in later), "substeps": n_sub,
        "ms_per_substep": 1e3 * sub / n_sub if n_sub else None,
        "outside_s": wall - sub, "outside_share": (wall - sub) / wall if wall > 0 else None,
        "sim_s_per_wall_s": len(later) * scene.frame_dt / wall if wall > 0 else None,
        "files": files, "bytes_written": nbytes, "memory_after_setup": mem,
        "memory_before": base,
        "memory_after_setup_per_cell": per_cell(mem, cells, base), "records": records,
    }
    return rec


def compare(on: dict, off: dict) -> dict:
    """What output adds: on / off - 1 of the wall time, and of the time outside the substeps (per
    timed frame) over off's wall time."""
    out_on = on["outside_s"] / max(on["timed_frames"], 1)
    out_off = off["outside_s"] / max(off["timed_frames"], 1)
    per_frame_off = off["wall_s"] / max(off["timed_frames"], 1)
    return {"output_adds": on["wall_s"] / off["wall_s"] - 1.0 if off["wall_s"] > 0 else None,
            "output_adds_outside": (out_on - out_off) / per_frame_off if per_frame_off > 0 else None,
            "same_substeps": on["substeps"] == off["substeps"]}


def warm_up(scene_path: str, device: str, out_dir: str, overrides=(), raw: bool = False, log=None) -> float:
    """Two frames at resolution 16 with every output each frame: every kernel compiled. Seconds."""
    t0 = time.perf_counter()
    run_whole(scene_path, 16, 2, device, out_dir, [*overrides, "output.every=1"], True, raw)
    shutil.rmtree(out_dir, ignore_errors=True)
    return time.perf_counter() - t0


# -- the substep and its memory at one resolution ---------------------------------------------------
def memory_bench(res: int, device: str, substeps: int = 5, warmup: int = 2, log=None) -> dict:
    """``firesim bench``'s coupled scene at ``res``: memory per cell after set-up and after the
    substeps, and the substep's time (see the module's text)."""
    import warp as wp

    from sim.bench.run import U_REF, match_scene
    from sim.simulation import Simulation

    wp.synchronize_device(device)
    gc.collect()
    base = device_memory(device)
    t0 = time.perf_counter()
    scene = match_scene(res, device)
    sim = Simulation(scene, device=device)
    wp.synchronize_device(sim.device)
    setup_s = time.perf_counter() - t0
    cells = int(sim.fluid.temperature.size)
    gc.collect()
    after_setup = device_memory(sim.device)
    if log:
        log(f"memory {res}^3: set-up {setup_s:.1f} s, {cells} cells, {per_cell(after_setup, cells, base)}")
    dt = min(scene.frame_dt, sim.grid.dx / U_REF)
    t1 = time.perf_counter()
    for _ in range(warmup):
        sim.substep(dt)
    wp.synchronize_device(sim.device)
    warm_s = time.perf_counter() - t1
    samples = []
    for _ in range(substeps):
        s0 = time.perf_counter()
        sim.substep(dt)
        wp.synchronize_device(sim.device)
        samples.append((time.perf_counter() - s0) * 1e3)
    gc.collect()
    after = device_memory(sim.device)
    st = sim.fluid.pressure_solver.stats()
    return {"resolution": res, "grid": list(sim.grid.shape), "cells": cells, "device": sim.device,
            "device_name": wp.get_device(sim.device).name, "captured": sim.capture, "dt_s": dt,
            "setup_s": setup_s, "warmup": warmup, "warmup_s": warm_s, "substeps": substeps,
            "substep_ms": samples, "substep_ms_median": statistics.median(samples), "substep_ms_min": min(samples),
            "pressure_iterations": st["iterations"], "pressure_residual": st["residual"],
            "solid_cells": sum(int(b.phi.size) for b in sim.bodies.values()),
            "memory_before": base, "memory_after_setup": after_setup, "memory_after_substeps": after,
            "bytes_per_cell_after_setup": per_cell(after_setup, cells, base),
            "bytes_per_cell_after_substeps": per_cell(after, cells, base)}


# -- the command line --------------------------------------------------------------------------------
def _fmt_run(r: dict) -> str:
    return (f"{r['resolution']} ({'x'.join(map(str, r['grid']))}) output {'on' if r['output'] else 'off'}"
            f"{' [' + r['vdb'] + ']' if r['vdb'] else ''}: frames 2..{r['frames']} {r['wall_s']:.2f} s wall, "
            f"{r['sim_s_per_wall_s']:.4f} sim s / wall s, substeps {r['substeps_wall_s']:.2f} s "
            f"({r['substeps']} substeps, {r['ms_per_substep']:.2f} ms each), outside {100 * r['outside_share']:.1f} %; "
            f"frame 1 {r['first_frame_s']:.1f} s, set-up {r['setup_s']:.1f} s, {r['files']} files "
            f"{r['bytes_written'] / 1e6:.0f} MB")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim.bench.wholerun", description=__doc__.split("\n\n")[0])
    p.add_argument("scene", nargs="?", default="scenes/match_bend.toml")
    p.add_argument("--device", default="cuda")
    p.add_argument("--res", default="128", help="resolutions, comma separated (domain.resolution)")
    p.add_argument("--frames", default="30", help="frames per resolution, comma separated (one for all, or one each)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--modes", default="off,on", help="which runs, in order: off, on")
    p.add_argument("--vdb", choices=("auto", "raw"), default="auto",
                   help="auto: OpenVDB where it imports, else the raw substitute; raw: always the substitute")
    p.add_argument("--no-warmup", dest="warmup", action="store_false")
    p.add_argument("--out", default=os.path.join("out", "wholerun"), help="run directories go below this")
    p.add_argument("--keep", action="store_true", help="keep the run directories")
    p.add_argument("--memory", action="store_true", help="the substep time and memory per cell instead (--substeps)")
    p.add_argument("--substeps", type=int, default=5)
    p.add_argument("--warmup-substeps", type=int, default=2)
    p.add_argument("--json", metavar="FILE")
    args = p.parse_args(argv)

    from sim.cli import _warp_setup

    wp = _warp_setup(cuda=args.device.startswith("cuda"))
    from sim.simulation import resolve_device

    device = resolve_device(args.device)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    out = {"device": device, "device_name": wp.get_device(device).name, "warp_version": wp.__version__,
           "python": sys.version.split()[0], "numpy": np.__version__}

    def save():
        if args.json:
            os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
            with open(args.json + ".tmp", "w") as fh:
                json.dump(out, fh, indent=1)
            os.replace(args.json + ".tmp", args.json)

    res_list = [int(r) for r in args.res.split(",") if r.strip()]
    if args.memory:
        out["memory"] = {}
        for res in res_list:
            r = memory_bench(res, device, args.substeps, args.warmup_substeps, log)
            out["memory"][str(res)] = r
            save()
            b = r["bytes_per_cell_after_setup"]
            print(f"memory {res}^3 on {r['device_name']}: substep {r['substep_ms_median']:.1f} ms median "
                  f"(min {r['substep_ms_min']:.1f}, {r['substeps']} after {r['warmup']} warm-up; "
                  f"{r['pressure_iterations']} pressure it); bytes/cell after set-up: mempool "
                  f"{b['mempool_current']}, arrays {b['arrays_bytes']:.1f}, driver {b['driver_used']}; "
                  f"after the substeps: {r['bytes_per_cell_after_substeps']}", flush=True)
        return 0

    frames = [int(f) for f in args.frames.split(",") if f.strip()]
    if len(frames) == 1:
        frames = frames * len(res_list)
    if len(frames) != len(res_list):
        p.error("--frames: one count, or one per resolution")
    raw = args.vdb == "raw" or not openvdb_available()
    out["vdb"] = RAW if raw else "openvdb"
    if raw:
        log("wholerun: OpenVDB does not import here (or --vdb raw): VDB frames are a raw substitute of the same bytes")
    if args.warmup:
        out["warmup_s"] = warm_up(args.scene, device, os.path.join(args.out, "warmup"), args.overrides, raw, log)
        log(f"warm-up: {out['warmup_s']:.1f} s")
    out["runs"] = {}
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    for res, n in zip(res_list, frames):
        per = out["runs"][str(res)] = {}
        for mode in modes:
            d = os.path.join(args.out, f"r{res}_{mode}")
            r = run_whole(args.scene, res, n, device, d, args.overrides, mode == "on", raw, log)
            per[mode] = r
            if not args.keep:
                shutil.rmtree(d, ignore_errors=True)
            save()
            print(_fmt_run(r), flush=True)
        if "on" in per and "off" in per:
            per["compare"] = compare(per["on"], per["off"])
            c = per["compare"]
            print(f"{res}: output adds {100 * c['output_adds']:.1f} % of the wall time "
                  f"({100 * c['output_adds_outside']:.1f} % from the time outside the substeps; "
                  f"same substeps: {c['same_substeps']})", flush=True)
            save()
    return 0


if __name__ == "__main__":
    sys.exit(main())
