"""Times alternative forms of firesim's heaviest kernels on the arrays of a running scene, so a
kernel change is chosen by measurement (docs/performance.md).

    python -m sim.bench.variants --device cuda --res 128,256 --json out.json

For each resolution it builds the benchmark's coupled match scene (sim/bench/run.py), runs a few
substeps, then times on the scene's own arrays, in one process and on one device:

* ``cells``: the cell advection (MacCormack, four fields packed per cell by ``pack4``): the
  solver's two kernels (register cap 128) against other caps and none;
* ``face``: the face advection (semi-Lagrangian, one component) as it is and with register caps;
* ``cg``: the solver's true-residual reduction (``residual_norm``, cap 48) against it uncapped,
  and ``matvec_dot``;
* ``mg``: the finest level's restriction, prolongation and first smoothing sweep with caps, and
  its half sweep with the division by the neighbour count or a multiplication by its reciprocal;
* ``poisson``: the benchmark's Poisson solve with solver options (``POISSON_OPTIONS``: the small
  levels in one launch or not, one to four smoothing sweeps, one or two coarse sweep pairs, the
  first sweep split in two launches from a level size on or never, the one-block small levels
  from 8^3 or 16^3 with 512 or 1024 threads).

``--parts`` picks among them (default all).

Earlier rounds, whose winners the solver now has: the register caps of the cell advection and of
residual_norm, loads before the activity test in the solver's stencils, the face force and the
pressure correction, the small levels in one launch; a shift/mask decode gained nothing there, and
a split advection (one trace kernel, then one single-field kernel per field and pass) was 2.3 times
slower than the fused pair and was dropped (docs/performance.md, "Where the time goes").

GPU time per launch comes from Warp's CUDA activity timing (medians over the launches), so launch
gaps are not counted. On the CPU only the outputs are compared (every variant must agree with the
solver's kernel), which is also the dry run of this script.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys

os.environ.setdefault("WARP_CACHE_PATH", os.path.expanduser("~/.cache/firesim/warp"))

import numpy as np  # noqa: E402
import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_ERROR

from fluid import advection  # noqa: E402
from fluid.pressure import cg, multigrid, stencil  # noqa: E402
from fluid.reduce import BLOCK_DIM  # noqa: E402


# ------------------------------------------------------------------------------------------------
# half-sweep variants: the division by the neighbour count replaced by a multiplication with its
# reciprocal (selected from the count, or read from a 7-entry table), which changes the rounding

@wp.func
def _recip_count(dc: float) -> float:
    return wp.where(dc < 1.5, 1.0, wp.where(dc < 2.5, 0.5, wp.where(dc < 3.5, 1.0 / 3.0, wp.where(
        dc < 4.5, 0.25, wp.where(dc < 5.5, 0.2, 1.0 / 6.0)))))


@wp.kernel(module="unique")
def smooth_colour_select(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=wp.uint8),
                         nx: int, ny: int, nz: int, half_nz: int, sh: wp.vec3i, h2: float, colour: int):
    p = multigrid._red_of_pair(wp.tid(), ny, half_nz, sh)
    i = p[0]
    j = p[1]
    k = p[2] ^ colour
    if k < nz:
        g = (i * ny + j) * nz + k
        dc = float(diag[g])
        val = (h2 * b[g] + stencil._nsum(x, g, i, j, k, nx, ny, nz)) * _recip_count(dc)
        if dc > 0.0:
            x[g] = val


@wp.kernel(module="unique")
def smooth_colour_table(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=wp.uint8),
                        nx: int, ny: int, nz: int, half_nz: int, sh: wp.vec3i, h2: float, colour: int,
                        recip: wp.array(dtype=float)):
    p = multigrid._red_of_pair(wp.tid(), ny, half_nz, sh)
    i = p[0]
    j = p[1]
    k = p[2] ^ colour
    if k < nz:
        g = (i * ny + j) * nz + k
        n = int(diag[g])
        val = (h2 * b[g] + stencil._nsum(x, g, i, j, k, nx, ny, nz)) * recip[n]
        if n > 0:
            x[g] = val


def capped(kernel, regs):
    """``kernel`` as the solver has it (regs None), recompiled without a register cap (regs 0),
    or with at most ``regs`` registers a thread (CUDA; the CPU ignores caps)."""
    if regs is None:
        return kernel
    if regs == 0:
        return wp.kernel(kernel.func, module="unique")
    return wp.kernel(kernel.func, cuda_max_registers=regs, module="unique")


def gpu_ms(fn, device, count):
    """Median GPU time [ms] per launch of each kernel ``fn`` launches, over ``count`` calls
    (CUDA activity timing); {} on the CPU."""
    fn()
    wp.synchronize_device(device)
    if wp.get_device(device).is_cpu:
        return {}
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
    for _ in range(count):
        fn()
    res = wp.timing_end()
    per = {}
    for r in res:
        per.setdefault(r.name.split("_cuda_kernel")[0], []).append(r.elapsed)
    # per call: the sum over the kernels of (median launch time x launches per call)
    return {"total_ms": sum(statistics.median(v) * len(v) / count for v in per.values()),
            "kernels": {k: {"median_ms": statistics.median(v), "launches": len(v) / count} for k, v in per.items()}}


def run(res, device, count, log, parts):
    from sim.bench.run import match_scene
    from sim.simulation import Simulation

    from sim.bench.run import U_REF

    scene = match_scene(res, device)
    sim = Simulation(scene, device=device, capture=False)
    dt = min(scene.frame_dt, sim.grid.dx / U_REF)  # the benchmark's substep
    for _ in range(3):
        sim.substep(dt)
    wp.synchronize_device(device)
    f = sim.fluid
    adv = f.advector
    dtdx = dt / f.grid.dx
    ins = (f.temperature, f.fuel, f.density, f.flame)
    amb4 = (f.ambient_temperature, 0.0, 0.0, 0.0)
    lo, hi = adv.open_lo, adv.open_hi
    shape = f.grid.shape
    n = shape[0] * shape[1] * shape[2]
    z3 = lambda: wp.zeros(shape, dtype=float, device=device)  # noqa: E731
    packed = wp.zeros(shape, dtype=wp.vec4, device=device)
    hat = wp.zeros(shape, dtype=wp.vec4, device=device)
    out = [z3() for _ in range(4)]
    lo4 = wp.zeros(shape, dtype=wp.vec4, device=device)
    hi4 = wp.zeros(shape, dtype=wp.vec4, device=device)
    fwd = wp.zeros(shape, dtype=wp.vec3, device=device)
    u, v, w = f.u, f.v, f.w
    rec = {"res": res, "cells": n, "variants": {}}

    def fused(kt, km):
        def go():
            wp.launch(advection.pack4, n, [*ins, packed, u, v, w, f.solid, wp.vec4(0.0, 1.0, 1.0, 0.0), dtdx],
                      device=device)
            wp.launch(kt, n, [u, v, w, packed, *out, hat, lo4, hi4, fwd, f.solid, lo, hi, wp.vec4(*amb4), dtdx, 1],
                      device=device)
            wp.launch(km, n, [packed, hat, *out, lo4, hi4, fwd, f.solid, lo, hi, wp.vec4(*amb4), wp.vec4(1.0)],
                      device=device)
        return go

    reference = None
    cells = [("cells packed (solver, cap 128)", fused(advection.advect_cells_traced, advection.advect_cells_mc2))]
    if "cells" in parts:
        cells += [(f"cells packed regs {r}", fused(capped(advection.advect_cells_traced, r), capped(advection.advect_cells_mc2, r)))
                  for r in (0, 96, 112, 160)]
    for name, fn in cells:
        t = gpu_ms(fn, device, count)
        res_out = np.stack([o.numpy() for o in out])
        if reference is None:
            reference = res_out.copy()
        t["max_abs_diff"] = float(np.max(np.abs(res_out - reference)))
        rec["variants"][name] = t
        log(f"{res}^3 {name}: {t.get('total_ms', float('nan')):.4f} ms  (diff {t['max_abs_diff']:.3g})")

    fout = wp.zeros_like(u)
    for r in ((None, 48, 64) if "face" in parts else (None,)):
        kern = capped(advection.advect_face_traced, r)
        t = gpu_ms(lambda: wp.launch(kern, u.size, [u, v, w, u, fout, 0, dtdx, lo, hi], device=device), device, count)
        rec["variants"][f"face u regs {r}"] = t
        log(f"{res}^3 face u regs {r}: {t.get('total_ms', float('nan')):.4f} ms")

    ps = f.pressure_solver
    if "cg" not in parts and "mg" not in parts:
        if "poisson" in parts:
            rec["poisson"] = poisson(res, device, log)
        return rec
    lev = ps.levels[0]
    x = wp.array(np.random.default_rng(1).standard_normal(n).astype(np.float32) * lev.mask.numpy(), device=device)
    xlo = wp.array(np.random.default_rng(2).standard_normal(n).astype(np.float32) * 1e-7 * lev.mask.numpy(),
                   device=device)
    r_out = wp.zeros(n, dtype=float, device=device)
    scal = wp.zeros(cg.SCALAR_COUNT, dtype=wp.float64, device=device)
    nx, ny, nz = shape
    blocks = ps._blocks
    reference = None
    for name, kern, nb in [("residual_norm", cg.residual_norm, blocks),
                           ("residual_norm uncapped", capped(cg.residual_norm, 0), blocks)]:
        def go(kern=kern, nb=nb):
            scal.zero_()
            wp.launch_tiled(kern, dim=[nb], inputs=[x, xlo, ps._b, lev.diag, r_out, nx, ny, nz, lev.shifts,
                                                    ps._inv_h2_64, scal, cg.S_RNORM, 1, n, nb],
                            block_dim=BLOCK_DIM, device=device)
        t = gpu_ms(go, device, count)
        got = (scal.numpy()[[cg.S_RNORM, cg.S_RACC]].copy(), r_out.numpy().copy())
        if reference is None:
            reference = got
        t["rel_diff_norms"] = float(np.max(np.abs(got[0] - reference[0]) / np.maximum(np.abs(reference[0]), 1e-300)))
        t["max_abs_diff_r"] = float(np.max(np.abs(got[1] - reference[1])))
        rec["variants"][name] = t
        log(f"{res}^3 {name}: {t.get('total_ms', float('nan')):.4f} ms (norm rel diff {t['rel_diff_norms']:.2g},"
            f" r diff {t['max_abs_diff_r']:.2g})")
    reference = None
    for name, kern, nb in [("matvec_dot", cg.matvec_dot, blocks)]:
        def go(kern=kern, nb=nb):
            scal.zero_()
            wp.launch_tiled(kern, dim=[nb], inputs=[x, lev.diag, nx, ny, nz, lev.shifts, 1.0 / ps.dx ** 2, scal, n, nb],
                            block_dim=BLOCK_DIM, device=device)
        t = gpu_ms(go, device, count)
        got = scal.numpy()[cg.S_DQ]
        if reference is None:
            reference = got
        t["rel_diff"] = float(abs(got - reference) / max(abs(reference), 1e-300))
        rec["variants"][name] = t
        log(f"{res}^3 {name}: {t.get('total_ms', float('nan')):.4f} ms (rel diff {t['rel_diff']:.2g})")
    # multigrid kernels of the finest level (solver scratch arrays: the next substep rewrites them)
    lv0, lv1 = ps.levels[0], ps.levels[1]
    fx_, fy_, fz_ = lv0.shape
    for name, kern, dim, args in (
            ("restrict_residual", multigrid.restrict_residual, lv1.count,
             [lv0.tmp, lv1.diag, lv1.b, fx_, fy_, fz_, lv1.shape[1], lv1.shape[2], lv1.shifts, ps._fold_lo,
              ps._fold_hi]),
            ("prolong_add", multigrid.prolong_add, fx_ * fy_ * lv0.half_nz,
             [lv1.x, lv0.diag, lv0.x, fy_, fz_, lv0.half_nz, lv0.shifts, *lv1.shape, ps._fold_lo, ps._fold_hi]),
            ("smooth_first", multigrid.smooth_first, fx_ * fy_ * lv0.half_nz,
             [lv0.x, lv0.b, lv0.diag, *lv0.shape, lv0.half_nz, lv0.shifts, 1.0])):
        caps = {"restrict_residual": (None, 64, 80, 96), "prolong_add": (None, 32, 48),
                "smooth_first": (None, 32)}[name]
        for r in caps:
            kk = capped(kern, r)
            t = gpu_ms(lambda kk=kk, dim=dim, args=args: wp.launch(kk, dim, args, device=device), device, count)
            rec["variants"][f"{name} regs {r}"] = t
            log(f"{res}^3 {name} regs {r}: {t.get('total_ms', float('nan')):.4f} ms")
    # the finest level's half sweep (both colours) with the division or a reciprocal
    recip = wp.array([1.0, 1.0, 0.5, 1.0 / 3.0, 0.25, 0.2, 1.0 / 6.0, 1.0], dtype=float, device=device)
    x0 = wp.clone(lv0.x)
    reference = None
    for name, kern, extra in (("smooth_colour (solver, division)", multigrid.smooth_colour, []),
                              ("smooth_colour reciprocal by select", smooth_colour_select, []),
                              ("smooth_colour reciprocal from a table", smooth_colour_table, [recip])):
        def go(kern=kern, extra=extra):
            for colour in (0, 1):
                wp.launch(kern, fx_ * fy_ * lv0.half_nz, [lv0.x, lv0.b, lv0.diag, fx_, fy_, fz_, lv0.half_nz,
                                                           lv0.shifts, lv0.h * lv0.h, colour, *extra], device=device)
        t = gpu_ms(go, device, count)
        wp.copy(lv0.x, x0)
        go()
        got = lv0.x.numpy().copy()
        wp.copy(lv0.x, x0)
        if reference is None:
            reference = got
        t["max_rel_diff"] = float(np.max(np.abs(got - reference)) / max(float(np.max(np.abs(reference))), 1e-30))
        rec["variants"][name] = t
        log(f"{res}^3 {name}: {t.get('total_ms', float('nan')):.4f} ms (rel diff {t['max_rel_diff']:.2g})")
    if "poisson" in parts:
        rec["poisson"] = poisson(res, device, log)
    return rec


def poisson(res, device, log):
    """The benchmark's Poisson solve (``sim.bench.run.bench_poisson``) with the small levels in one
    launch or not: ms per solve (graph replay on CUDA), iterations, kernel launches of one solve."""
    from sim.bench.run import bench_poisson

    import fluid.pressure.solver as P

    out = {}
    solver_kernel = multigrid.vcycle_small
    for opts in POISSON_OPTIONS:
        opts = dict(opts)
        block = opts.pop("_block", P.BLOCK_DIM)
        regs = opts.pop("_regs", None)
        # the one-block small levels with a wider block (and a register cap so that it fits an SM)
        P.SMALL_LEVEL_BLOCK = block
        multigrid.vcycle_small = capped(solver_kernel, regs)
        try:
            r = bench_poisson(wp, res, device, 1e-5, 7, **opts)
        finally:
            P.SMALL_LEVEL_BLOCK = P.BLOCK_DIM
            multigrid.vcycle_small = solver_kernel
        if block != P.BLOCK_DIM:
            opts.update(block=block, regs=regs)
        launches = r["kernel_profile"]["launches"] if r["kernel_profile"] else None
        key = ",".join(f"{k}={v}" for k, v in opts.items())
        out[key] = {"ms": r["ms"], "iterations": r["iterations"], "residual": r["true_residual"],
                    "launches_per_solve": launches}
        log(f"{res}^3 poisson {key}: {r['ms']:.3f} ms, {r['iterations']} it, true residual "
            f"{r['true_residual']:.2g}, launches {launches}")
    return out


#: solver options of the Poisson variants (``PressureSolver`` keywords)
POISSON_OPTIONS = (
    {"small_level_cells": 0},
    {"small_level_cells": 512},
    {"small_level_cells": 512, "smoothing_sweeps": 1},
    {"small_level_cells": 512, "smoothing_sweeps": 3},
    {"small_level_cells": 512, "smoothing_sweeps": 4},
    {"small_level_cells": 512, "coarse_sweeps": 1},
    {"small_level_cells": 512, "split_first_cells": 0},
    {"small_level_cells": 512, "split_first_cells": 1 << 15},
    {"small_level_cells": 512, "split_first_cells": 1 << 18},
    {"small_level_cells": 512, "split_first_cells": 1 << 21},
    {"small_level_cells": 512, "split_first_cells": 1 << 24},
    {"small_level_cells": 512, "_block": 1024, "_regs": 64},
    {"small_level_cells": 4096, "_block": 1024, "_regs": 64},
    {"small_level_cells": 4096, "_block": 512, "_regs": 128},
)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--res", default="128,256")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--json", default=None)
    ap.add_argument("--parts", default="cells,face,cg,mg,poisson",
                    help="which variants to time: cells (advection caps), face, cg, mg, poisson")
    a = ap.parse_args(argv)
    wp.init()
    dev = wp.get_device(a.device)
    out = {"device": dev.name, "warp": wp.__version__, "runs": []}
    for r in [int(s) for s in a.res.split(",")]:
        out["runs"].append(run(r, a.device, a.count, lambda m: print(m, flush=True), set(a.parts.split(","))))
        if a.json:
            with open(a.json, "w") as fh:
                json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
