"""Times alternative forms of firesim's heaviest kernels on the arrays of a running scene, so a
kernel change is chosen by measurement (docs/performance.md). Not part of the package.

    PYTHONPATH=$PWD python scripts/kernel_variants.py --device cuda --res 128,256 --json out.json

For each resolution it builds the benchmark's coupled match scene (sim/bench.py), runs a few
substeps, then times on the scene's own arrays, in one process and on one device:

* the cell advection (MacCormack, four fields): the solver's two fused kernels as they are, the
  same kernels compiled with a register cap (``cuda_max_registers``), and a split form (one trace
  kernel storing the departure and forward points, then one single-field kernel per field and pass);
* the face advection (semi-Lagrangian, one component) as it is and with register caps;
* the solver's true-residual reduction (``residual_norm``) and ``matvec_dot`` as they are, with
  register caps, and with four times the blocks.

docs/bench/h100_variants_1.txt holds the first round (which chose the register cap of the cell
advection and the loads-before-the-test form of the solver's stencils).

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
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402
import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_ERROR

import fluid.kernels as K  # noqa: E402
import fluid.kernels_pressure as KP  # noqa: E402
from fluid.kernels import decode, ghost_index, sample_velocity  # noqa: E402
from fluid.reduce import BLOCK_DIM  # noqa: E402


# ------------------------------------------------------------------------------------------------
# the split advection: one field per pass

@wp.func
def stencil1(a: wp.array3d(dtype=float), solid: wp.array3d(dtype=float), p: wp.vec3,
             open_lo: wp.vec3i, open_hi: wp.vec3i, ambient: float, fallback: float) -> wp.vec3:
    """``fluid.kernels.stencil4`` for one field: (value, min, max)."""
    nx = a.shape[0]
    ny = a.shape[1]
    nz = a.shape[2]
    gx = wp.clamp(p[0] - 0.5, -1.0, float(nx))
    gy = wp.clamp(p[1] - 0.5, -1.0, float(ny))
    gz = wp.clamp(p[2] - 0.5, -1.0, float(nz))
    i0 = int(wp.floor(gx))
    j0 = int(wp.floor(gy))
    k0 = int(wp.floor(gz))
    fx = gx - float(i0)
    fy = gy - float(j0)
    fz = gz - float(k0)
    acc = float(0.0)
    wsum = float(0.0)
    lo = float(1.0e30)
    hi = float(-1.0e30)
    for corner in range(8):
        di = corner & 1
        dj = (corner >> 1) & 1
        dk = (corner >> 2) & 1
        wx = wp.where(di == 1, fx, 1.0 - fx)
        wy = wp.where(dj == 1, fy, 1.0 - fy)
        wz = wp.where(dk == 1, fz, 1.0 - fz)
        wgt = wx * wy * wz
        ci = ghost_index(i0 + di, nx, open_lo[0], open_hi[0])
        cj = ghost_index(j0 + dj, ny, open_lo[1], open_hi[1])
        ck = ghost_index(k0 + dk, nz, open_lo[2], open_hi[2])
        ghost = ci < 0 or cj < 0 or ck < 0
        li = wp.max(ci, 0)
        lj = wp.max(cj, 0)
        lk = wp.max(ck, 0)
        fluid = solid[li, lj, lk] <= 0.5
        sample = wp.where(ghost, ambient, a[li, lj, lk])
        if wgt > 0.0 and (ghost or fluid):
            acc += wgt * sample
            wsum += wgt
            lo = wp.min(lo, sample)
            hi = wp.max(hi, sample)
    if wsum > 1.0e-6:
        return wp.vec3(acc / wsum, lo, hi)
    return wp.vec3(fallback, fallback, fallback)


@wp.kernel
def advect1_sl(a: wp.array3d(dtype=float), o: wp.array3d(dtype=float), dep: wp.array3d(dtype=wp.vec3),
               solid: wp.array3d(dtype=float), open_lo: wp.vec3i, open_hi: wp.vec3i, ambient: float):
    tid = wp.tid()
    c = decode(tid, a.shape[1], a.shape[2])
    own = a[c[0], c[1], c[2]]
    val = own
    if solid[c[0], c[1], c[2]] <= 0.5:
        val = stencil1(a, solid, dep[c[0], c[1], c[2]], open_lo, open_hi, ambient, own)[0]
    o[c[0], c[1], c[2]] = val


@wp.kernel
def advect1_mc2(a: wp.array3d(dtype=float), h: wp.array3d(dtype=float), o: wp.array3d(dtype=float),
                dep: wp.array3d(dtype=wp.vec3), fwd: wp.array3d(dtype=wp.vec3), solid: wp.array3d(dtype=float),
                open_lo: wp.vec3i, open_hi: wp.vec3i, ambient: float):
    tid = wp.tid()
    c = decode(tid, a.shape[1], a.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    own = a[i, j, k]
    res = own
    if solid[i, j, k] <= 0.5:
        hat = h[i, j, k]
        bar = stencil1(h, solid, fwd[i, j, k], open_lo, open_hi, ambient, hat)[0]
        s = stencil1(a, solid, dep[i, j, k], open_lo, open_hi, ambient, own)
        res = wp.min(wp.max(hat + 0.5 * (own - bar), s[1]), s[2])
    o[i, j, k] = res


_ = sample_velocity  # imported for the kernels' module scope


# ------------------------------------------------------------------------------------------------
# face kernels: loads issued before the tests, and a shift/mask decode

@wp.func
def decode_sh(tid: int, sy: int, sz: int, sh: wp.vec2i) -> wp.vec3i:
    """``fluid.kernels.decode`` with shifts for the axes whose length is a power of two
    (sh = (log2 sz or -1, log2 sy or -1))."""
    k = int(0)
    t = int(0)
    if sh[0] >= 0:
        k = tid & (sz - 1)
        t = tid >> sh[0]
    else:
        t = tid // sz
        k = tid - t * sz
    i = int(0)
    j = int(0)
    if sh[1] >= 0:
        j = t & (sy - 1)
        i = t >> sh[1]
    else:
        i = t // sy
        j = t - i * sy
    return wp.vec3i(i, j, k)


@wp.func
def face_boundary_lf(value: float, solid: wp.array3d(dtype=float), solid_velocity: wp.array3d(dtype=wp.vec3),
                     c: wp.vec3i, comp: int, wall_lo: int, wall_hi: int) -> float:
    """``fluid.kernels.face_boundary`` with both solid loads issued at once."""
    n = solid.shape[comp]
    d = K.axis_unit(comp)
    a = c[comp]
    q = c - d
    qa = wp.where(a > 0, q, c)
    ca = wp.where(a < n, c, q)
    sq = solid[qa[0], qa[1], qa[2]]
    sc = solid[ca[0], ca[1], ca[2]]
    inq = a > 0 and sq > 0.5
    inc = a < n and sc > 0.5
    res = value
    if inq or inc:
        acc = float(0.0)
        cnt = float(0.0)
        if inq:
            acc += solid_velocity[q[0], q[1], q[2]][comp]
            cnt += 1.0
        if inc:
            acc += solid_velocity[c[0], c[1], c[2]][comp]
            cnt += 1.0
        res = acc / cnt
    if (a == 0 and wall_lo == 1) or (a == n and wall_hi == 1):
        res = 0.0
    return res


@wp.func
def apply_face_force_cell(f_in: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float),
                          force: wp.array3d(dtype=float), comp: int, damping: float, dt: float,
                          solid: wp.array3d(dtype=float), solid_velocity: wp.array3d(dtype=wp.vec3),
                          wall_lo: int, wall_hi: int, c: wp.vec3i):
    n = force.shape[comp]
    d = K.axis_unit(comp)
    a = c[comp]
    q = c - d
    qa = wp.where(a > 0, q, c)
    ca = wp.where(a < n, c, q)
    fq = force[qa[0], qa[1], qa[2]]
    fc = force[ca[0], ca[1], ca[2]]
    acc = wp.where(a > 0, fq, 0.0) + wp.where(a < n, fc, 0.0)
    cnt = wp.where(a > 0, 1.0, 0.0) + wp.where(a < n, 1.0, 0.0)
    f_out[c[0], c[1], c[2]] = face_boundary_lf(damping * f_in[c[0], c[1], c[2]] + dt * acc / cnt, solid,
                                               solid_velocity, c, comp, wall_lo, wall_hi)


@wp.kernel
def apply_face_force_lf(f_in: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float),
                        force: wp.array3d(dtype=float), comp: int, damping: float, dt: float,
                        solid: wp.array3d(dtype=float), solid_velocity: wp.array3d(dtype=wp.vec3),
                        wall_lo: int, wall_hi: int):
    c = decode(wp.tid(), f_in.shape[1], f_in.shape[2])
    apply_face_force_cell(f_in, f_out, force, comp, damping, dt, solid, solid_velocity, wall_lo, wall_hi, c)


@wp.kernel
def apply_face_force_lf_sh(f_in: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float),
                           force: wp.array3d(dtype=float), comp: int, damping: float, dt: float,
                           solid: wp.array3d(dtype=float), solid_velocity: wp.array3d(dtype=wp.vec3),
                           wall_lo: int, wall_hi: int, sh: wp.vec2i):
    c = decode_sh(wp.tid(), f_in.shape[1], f_in.shape[2], sh)
    apply_face_force_cell(f_in, f_out, force, comp, damping, dt, solid, solid_velocity, wall_lo, wall_hi, c)


@wp.func
def pressure_correct_cell(f: wp.array3d(dtype=float), p: wp.array3d(dtype=float), solid: wp.array3d(dtype=float),
                          comp: int, coef: float, wall_lo: int, wall_hi: int, c: wp.vec3i):
    n = p.shape[comp]
    d = K.axis_unit(comp)
    a = c[comp]
    q = c - d
    qa = wp.where(a > 0, q, c)
    ca = wp.where(a < n, c, q)
    sq = solid[qa[0], qa[1], qa[2]]
    sc = solid[ca[0], ca[1], ca[2]]
    pq = p[qa[0], qa[1], qa[2]]
    pc = p[ca[0], ca[1], ca[2]]
    fv = f[c[0], c[1], c[2]]
    # ghost pressure 0 beyond an open face; no update at walls or faces touching a solid
    pr = wp.where(a < n, pc, 0.0)
    pl = wp.where(a > 0, pq, 0.0)
    fluid_q = a == 0 or sq <= 0.5
    fluid_c = a == n or sc <= 0.5
    wall = (a == 0 and wall_lo == 1) or (a == n and wall_hi == 1)
    if fluid_q and fluid_c and not wall:
        f[c[0], c[1], c[2]] = fv - coef * (pr - pl)


@wp.kernel
def pressure_correct_face_lf(f: wp.array3d(dtype=float), p: wp.array3d(dtype=float), solid: wp.array3d(dtype=float),
                             comp: int, coef: float, wall_lo: int, wall_hi: int):
    pressure_correct_cell(f, p, solid, comp, coef, wall_lo, wall_hi, decode(wp.tid(), f.shape[1], f.shape[2]))


@wp.kernel
def pressure_correct_face_lf_sh(f: wp.array3d(dtype=float), p: wp.array3d(dtype=float),
                                solid: wp.array3d(dtype=float), comp: int, coef: float, wall_lo: int, wall_hi: int,
                                sh: wp.vec2i):
    pressure_correct_cell(f, p, solid, comp, coef, wall_lo, wall_hi,
                          decode_sh(wp.tid(), f.shape[1], f.shape[2], sh))


def _shifts2(shape):
    _, sy, sz = shape
    return wp.vec2i(sz.bit_length() - 1 if sz & (sz - 1) == 0 else -1,
                    sy.bit_length() - 1 if sy & (sy - 1) == 0 else -1)


# ------------------------------------------------------------------------------------------------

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


def run(res, device, count, log):
    from sim.bench import match_scene
    from sim.simulation import Simulation

    from sim.bench import U_REF

    scene = match_scene(res, device)
    sim = Simulation(scene, device=device, capture=False)
    dt = min(scene.frame_dt, sim.grid.dx / U_REF)  # the benchmark's substep
    for _ in range(3):
        sim.substep(dt)
    wp.synchronize_device(device)
    f = sim.fluid
    adv = f._advector
    dtdx = dt / f.grid.dx
    ins = (f.temperature, f.fuel, f.density, f.flame)
    amb4 = (f.ambient_temperature, 0.0, 0.0, 0.0)
    lo, hi = adv.open_lo, adv.open_hi
    shape = f.grid.shape
    n = shape[0] * shape[1] * shape[2]
    z3 = lambda: wp.zeros(shape, dtype=float, device=device)  # noqa: E731
    hat = [z3() for _ in range(4)]
    out = [z3() for _ in range(4)]
    dep = wp.zeros(shape, dtype=wp.vec3, device=device)
    fwd = wp.zeros(shape, dtype=wp.vec3, device=device)
    u, v, w = f.u, f.v, f.w
    rec = {"res": res, "cells": n, "variants": {}}

    def fused(kt, km):
        def go():
            wp.launch(kt, n, [u, v, w, *ins, *hat, dep, fwd, f.solid, lo, hi, wp.vec4(*amb4), dtdx, 1], device=device)
            wp.launch(km, n, [*ins, *hat, *out, dep, fwd, f.solid, lo, hi, wp.vec4(*amb4), wp.vec4(1.0)],
                      device=device)
        return go

    def split():
        wp.launch(K.trace_kernel, n, [u, v, w, dep, fwd, wp.vec3(0.5), dtdx, 1], device=device)
        for q in range(4):
            wp.launch(advect1_sl, n, [ins[q], hat[q], dep, f.solid, lo, hi, float(amb4[q])], device=device)
        for q in range(4):
            wp.launch(advect1_mc2, n, [ins[q], hat[q], out[q], dep, fwd, f.solid, lo, hi, float(amb4[q])],
                      device=device)

    reference = None
    for name, fn in [("cells fused (solver)", fused(K.advect_cells_traced, K.advect_cells_mc2)),
                     *[(f"cells fused regs {r or 'uncapped'}",
                        fused(capped(K.advect_cells_traced, r), capped(K.advect_cells_mc2, r)))
                       for r in (0, 112, 144, 160)],
                     ("cells split", split)]:
        t = gpu_ms(fn, device, count)
        res_out = np.stack([o.numpy() for o in out])
        if reference is None:
            reference = res_out.copy()
        t["max_abs_diff"] = float(np.max(np.abs(res_out - reference)))
        rec["variants"][name] = t
        log(f"{res}^3 {name}: {t.get('total_ms', float('nan')):.4f} ms  (diff {t['max_abs_diff']:.3g})")

    fout = wp.zeros_like(u)
    for r in (None, 64):
        kern = capped(K.advect_face_traced, r)
        t = gpu_ms(lambda: wp.launch(kern, u.size, [u, v, w, u, fout, 0, dtdx], device=device), device, count)
        rec["variants"][f"face u regs {r}"] = t
        log(f"{res}^3 face u regs {r}: {t.get('total_ms', float('nan')):.4f} ms")

    # face kernels: per component, the solver's kernel, loads first, loads first + shift decode
    proj = f._projector
    rng = np.random.default_rng(3)
    for comp, face in enumerate((u, v, w)):
        fin = wp.array(face.numpy(), dtype=float, device=device)
        outs = {}
        for name, kern, extra in (("apply_face_force", K.apply_face_force, []),
                                  ("apply_face_force loads-first", apply_face_force_lf, []),
                                  ("apply_face_force loads-first shift", apply_face_force_lf_sh, [_shifts2(face.shape)])):
            fo = wp.zeros_like(face)
            args = [fin, fo, f._force[comp], comp, 0.99, dt, f.solid, f.solid_velocity,
                    proj.walls_lo[comp], proj.walls_hi[comp], *extra]
            t = gpu_ms(lambda args=args, kern=kern: wp.launch(kern, face.size, args, device=device), device, count)
            outs[name] = fo.numpy()
            t["max_abs_diff"] = float(np.max(np.abs(outs[name] - outs["apply_face_force"])))
            rec["variants"][f"{name} comp {comp}"] = t
            log(f"{res}^3 {name} comp {comp}: {t.get('total_ms', float('nan')):.4f} ms (diff {t['max_abs_diff']:.2g})")
        pr = wp.array(rng.standard_normal(shape).astype(np.float32), device=device)
        base = None
        for name, kern, extra in (("pressure_correct_face", K.pressure_correct_face, []),
                                  ("pressure_correct_face loads-first", pressure_correct_face_lf, []),
                                  ("pressure_correct_face loads-first shift", pressure_correct_face_lf_sh,
                                   [_shifts2(face.shape)])):
            fo = wp.array(face.numpy(), dtype=float, device=device)
            args = [fo, pr, f.solid, comp, 0.01, proj.walls_lo[comp], proj.walls_hi[comp], *extra]
            wp.launch(kern, face.size, args, device=device)
            once = fo.numpy()
            if base is None:
                base = once
            t = gpu_ms(lambda args=args, kern=kern: wp.launch(kern, face.size, args, device=device), device, count)
            t["max_abs_diff"] = float(np.max(np.abs(once - base)))
            rec["variants"][f"{name} comp {comp}"] = t
            log(f"{res}^3 {name} comp {comp}: {t.get('total_ms', float('nan')):.4f} ms (diff {t['max_abs_diff']:.2g})")

    ps = f.pressure_solver
    lev = ps.levels[0]
    x = wp.array(np.random.default_rng(1).standard_normal(n).astype(np.float32) * lev.mask.numpy(), device=device)
    xlo = wp.array(np.random.default_rng(2).standard_normal(n).astype(np.float32) * 1e-7 * lev.mask.numpy(),
                   device=device)
    r_out = wp.zeros(n, dtype=float, device=device)
    scal = wp.zeros(KP.SCALAR_COUNT, dtype=wp.float64, device=device)
    nx, ny, nz = shape
    blocks = ps._blocks
    reference = None
    for name, kern, nb in [("residual_norm", KP.residual_norm, blocks),
                           ("residual_norm uncapped", capped(KP.residual_norm, 0), blocks),
                           ("residual_norm regs 40", capped(KP.residual_norm, 40), blocks),
                           ("residual_norm blocks x4", KP.residual_norm, blocks * 4)]:
        def go(kern=kern, nb=nb):
            scal.zero_()
            wp.launch_tiled(kern, dim=[nb], inputs=[x, xlo, ps._b, lev.diag, r_out, nx, ny, nz, lev.shifts,
                                                    ps._inv_h2_64, scal, KP.S_RNORM, 1, n, nb],
                            block_dim=BLOCK_DIM, device=device)
        t = gpu_ms(go, device, count)
        got = (scal.numpy()[[KP.S_RNORM, KP.S_RACC]].copy(), r_out.numpy().copy())
        if reference is None:
            reference = got
        t["rel_diff_norms"] = float(np.max(np.abs(got[0] - reference[0]) / np.maximum(np.abs(reference[0]), 1e-300)))
        t["max_abs_diff_r"] = float(np.max(np.abs(got[1] - reference[1])))
        rec["variants"][name] = t
        log(f"{res}^3 {name}: {t.get('total_ms', float('nan')):.4f} ms (norm rel diff {t['rel_diff_norms']:.2g},"
            f" r diff {t['max_abs_diff_r']:.2g})")
    reference = None
    for name, kern, nb in [("matvec_dot", KP.matvec_dot, blocks),
                           ("matvec_dot regs 32", capped(KP.matvec_dot, 32), blocks),
                           ("matvec_dot blocks x4", KP.matvec_dot, blocks * 4)]:
        def go(kern=kern, nb=nb):
            scal.zero_()
            wp.launch_tiled(kern, dim=[nb], inputs=[x, lev.diag, nx, ny, nz, lev.shifts, 1.0 / ps.dx ** 2, scal, n, nb],
                            block_dim=BLOCK_DIM, device=device)
        t = gpu_ms(go, device, count)
        got = scal.numpy()[KP.S_DQ]
        if reference is None:
            reference = got
        t["rel_diff"] = float(abs(got - reference) / max(abs(reference), 1e-300))
        rec["variants"][name] = t
        log(f"{res}^3 {name}: {t.get('total_ms', float('nan')):.4f} ms (rel diff {t['rel_diff']:.2g})")
    rec["poisson"] = poisson(res, device, log)
    return rec


def poisson(res, device, log):
    """The benchmark's Poisson solve (sim/bench.py) with the small levels in one launch or not:
    ms per solve (graph replay on CUDA), iterations, and the kernel launches of one solve."""
    from fluid.pressure import BOUNDARY_FACES, PressureSolver
    from sim.bench import _time_ms, poisson_rhs

    out = {}
    b = wp.array(poisson_rhs(res), dtype=float, device=device)
    solid = wp.zeros((res,) * 3, dtype=float, device=device)
    x = wp.zeros((res,) * 3, dtype=float, device=device)
    for cells in (0, 64, 512, 4096):
        ps = PressureSolver((res,) * 3, 1.0, {f: "open" for f in BOUNDARY_FACES}, device=device,
                            tolerance=1e-5, max_iterations=400, small_level_cells=cells)

        def solve(ps=ps):
            x.zero_()
            ps.solve(b, solid, x)

        solve()
        run = solve
        if not wp.get_device(device).is_cpu:
            with wp.ScopedCapture(device=device) as cap:
                solve()
            run = lambda cap=cap: wp.capture_launch(cap.graph)  # noqa: E731
        ms = _time_ms(wp, device, run, 1, 7)
        st = ps.stats()
        g = gpu_ms(solve, device, 3)
        launches = sum(k["launches"] for k in g["kernels"].values()) if g else None
        vc = g["kernels"].get("vcycle_small", {}).get("median_ms") if g else None
        out[str(cells)] = {"ms": ms, "iterations": st["iterations"], "residual": st["residual"],
                           "small_level": ps.small_level, "launches_per_solve": launches, "vcycle_small_ms": vc}
        log(f"{res}^3 poisson small_level_cells {cells}: {ms:.3f} ms, {st['iterations']} it, residual "
            f"{st['residual']:.2g}, small level {ps.small_level}, launches {launches}, vcycle_small {vc}")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--res", default="128,256")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    wp.init()
    dev = wp.get_device(a.device)
    out = {"device": dev.name, "warp": wp.__version__, "runs": []}
    for r in [int(s) for s in a.res.split(",")]:
        out["runs"].append(run(r, a.device, a.count, lambda m: print(m, flush=True)))
        if a.json:
            with open(a.json, "w") as fh:
                json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
