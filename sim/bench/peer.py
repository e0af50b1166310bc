"""The benchmark's peer, Taichi's MGPCG, in a Python process of its own (``firesim bench --peer``).

    python -m sim.bench.peer R TOL [--arch cuda|cpu] [--repeats N]

Solves the Poisson problem of ``sim.bench.run`` (unit spacing, x = 0 outside the R^3 box, rhs
5 prod_k cos(5 pi i_k / R)) with ``taichi.examples.algorithm.mgpcg_advanced.MGPCG`` to the relative
residual TOL and prints one line ``BENCH_PEER_JSON {...}`` on stdout (Taichi prints its own banner
there too) with:

* ``ms``: median wall time [ms] of ``repeats`` solves after one warm-up (compiling) solve, each
  from ``solver.init`` (not timed) and synchronised with ``ti.sync``;
* ``iterations``: CG iterations of the last solve (its calls of ``compute_Ap``);
* ``true_residual``: ||b - A x|| / ||b|| of the returned x, on the host in float64, with
  ``sim.bench.poisson.poisson_residual`` (the formula applied to our solver);
* ``mg_levels``, ``taichi_version``, ``arch``, ``warp_in_process`` (always false: this module never
  imports warp).

It never imports warp: Taichi and Warp each bring their own CUDA runtime state, and in one process
on the H100 Taichi's first V-cycle failed with CUDA_ERROR_ILLEGAL_ADDRESS (cuModuleLoadDataEx).
Exit status 0 on success, 2 when taichi (or the example class) cannot be imported.
"""
import argparse
import json
import math
import statistics
import sys
import time

from .poisson import MARKER  # noqa: E402
"""Prefix of the result line on stdout."""

PEER_NAME = "taichi.examples.algorithm.mgpcg_advanced.MGPCG"


def run_taichi(n: int, tolerance: float, arch: str, repeats: int) -> dict:
    """Taichi's MGPCG example class on the Poisson problem to the relative residual ``tolerance``
    (its test is on the squared norm of its recursively updated residual: rel_tol = tolerance^2)."""
    import taichi as ti
    from taichi.examples.algorithm.mgpcg_advanced import MGPCG

    from .poisson import poisson_residual, poisson_rhs

    ti.init(arch=ti.cuda if arch == "cuda" else ti.cpu, default_fp=ti.f32, log_level=ti.ERROR)
    levels = max(2, min(6, int(math.log2(2 * n // 4)) + 1))
    solver = MGPCG(dim=3, N=n, n_mg_levels=levels, real=ti.f32)
    b = poisson_rhs(n)
    r = ti.field(ti.f32, shape=(n, n, n))
    r.from_numpy(b)
    out = ti.field(ti.f32, shape=(n, n, n))
    count = [0]
    compute_ap = solver.compute_Ap

    def counted():
        count[0] += 1
        compute_ap()

    solver.compute_Ap = counted

    def solve():
        solver.init(r, 1.0)
        ti.sync()
        count[0] = 0
        t0 = time.perf_counter()
        solver.solve(max_iters=400, abs_tol=0.0, rel_tol=tolerance ** 2)
        ti.sync()
        return (time.perf_counter() - t0) * 1e3

    solve()  # warm-up: compilation
    ms = statistics.median([solve() for _ in range(repeats)])
    solver.get_result(out)
    v = ti.__version__
    return {"name": PEER_NAME, "ms": ms, "iterations": count[0],
            "true_residual": poisson_residual(out.to_numpy(), b), "tolerance": tolerance, "mg_levels": levels,
            "taichi_version": v if isinstance(v, str) else ".".join(map(str, v)), "arch": arch,
            "repeats": repeats, "warp_in_process": "warp" in sys.modules}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.bench.peer", description=__doc__.split("\n")[0])
    ap.add_argument("res", type=int, help="grid size R (R^3 cells)")
    ap.add_argument("tolerance", type=float, help="relative residual to reach")
    ap.add_argument("--arch", choices=("cuda", "cpu"), default="cuda")
    ap.add_argument("--repeats", type=int, default=5, help="timed solves after the warm-up one")
    args = ap.parse_args(argv)
    if args.res < 8 or not 0.0 < args.tolerance < 1.0 or args.repeats < 1:
        ap.error("need R >= 8, 0 < TOL < 1 and --repeats >= 1")
    try:
        import taichi  # noqa: F401
        from taichi.examples.algorithm.mgpcg_advanced import MGPCG  # noqa: F401
    except Exception as exc:  # a missing or broken install
        print(f"sim.bench.peer: taichi is not importable ({type(exc).__name__}: {exc})", file=sys.stderr)
        return 2
    rec = run_taichi(args.res, args.tolerance, args.arch, args.repeats)
    print(MARKER + json.dumps(rec), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
