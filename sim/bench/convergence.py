"""``python -m sim.bench.convergence``: does a coupled run converge as the time step or the cell
shrinks?

    python -m sim.bench.convergence scenes/match_bend.toml --seconds 3 --set domain.resolution=24 \\
        --substeps 16,32,64 --json conv.json
    python -m sim.bench.convergence scenes/match_bend.toml --seconds 1 --substeps 32 \\
        --resolutions 24,48

Each variant is the scene run for ``--seconds`` with a fixed number of substeps per frame
(``time.min_substeps = time.max_substeps = N``, so dt = 1 / (fps N) [s] exactly) at one fluid
resolution. Per variant it records, per frame, the peak gas temperature [K] over all gas cells
(``peak_T``) and away from the domain's open faces (``peak_T_interior``: cells at least
``EDGE_CELLS`` from every open face, where the outflow treatment cannot reach), the mean gas
velocity [m/s] (a mean flow growing across an open box shows here), and at the end every solid's
world lattice [m], mass [kg], tip rise [m] and bend angle [deg].

Between consecutive variants it reports the largest lattice-vertex difference as a fraction of the
solid's size (its lattice's rest diagonal), the difference of the time-averaged peak temperatures
(over the second half of the run) as a fraction, and, with three or more time steps, the observed
order of convergence p = log2(|e(N) - e(2N)| / |e(2N) - e(4N)|) of the lattice. A measurement
tool: it asserts nothing (tests/sim/test_convergence.py holds the bounds that are asserted).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

#: Cells beside an open domain face left out of ``peak_T_interior``.
EDGE_CELLS = 2


def interior_mask(grid, edge: int = EDGE_CELLS) -> np.ndarray:
    """True for the cells at least ``edge`` cells away from every open domain face."""
    mask = np.ones(grid.shape, dtype=bool)
    for axis, (lo, hi) in enumerate((("x_min", "x_max"), ("y_min", "y_max"), ("z_min", "z_max"))):
        sl = [slice(None)] * 3
        if grid.is_open(lo):
            sl[axis] = slice(0, edge)
            mask[tuple(sl)] = False
        if grid.is_open(hi):
            sl[axis] = slice(grid.shape[axis] - edge, None)
            mask[tuple(sl)] = False
    return mask


def run_variant(scene_path: str, overrides, seconds: float, substeps: int, resolution=None,
                device: str = "cpu") -> dict:
    """One run of the scene with ``substeps`` fixed substeps per frame; the record described in the
    module doc."""
    from sim import Simulation, load_scene

    ov = list(overrides) + [f"time.min_substeps={substeps}", f"time.max_substeps={substeps}"]
    if resolution is not None:
        ov.append(f"domain.resolution={resolution}")
    scene = load_scene(scene_path, ov)
    sim = Simulation(scene, device=device)
    frames = max(1, int(round(seconds * scene.time.fps)))
    interior = interior_mask(sim.grid)
    peak, peak_in, mean_u = [], [], []
    start = time.perf_counter()
    for _ in range(frames):
        sim.advance_frame()
        T = sim.fluid.temperature.numpy()
        gas = sim.fluid.solid.numpy() <= 0.5
        peak.append(float(T[gas].max()))
        peak_in.append(float(T[gas & interior].max()) if (gas & interior).any() else float("nan"))
        vel = sim.fields()["velocity"]
        mean_u.append(vel[gas].mean(axis=0).tolist())
    wall = time.perf_counter() - start
    solids = {}
    if sim.coupler is not None:
        st = sim.coupler.stats()["solids"]
        for name, rec in st.items():
            cs = sim.coupler.solids[name]
            rest = np.asarray(cs.rest_lattice_world)
            solids[name] = {"lattice": rec["lattice"], "size": float(np.linalg.norm(rest.max(0) - rest.min(0))),
                            "mass": rec["mass"], "tip_rise": rec.get("tip_rise"), "bend_angle": rec.get("bend_angle")}
    return {"substeps": substeps, "dt": 1.0 / (scene.time.fps * substeps), "resolution": scene.domain.resolution,
            "dx": sim.grid.dx, "frames": frames, "wall_s": wall, "peak_T": peak, "peak_T_interior": peak_in,
            "mean_velocity": mean_u, "solids": solids}


def _late_mean(values) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.nanmean(v[len(v) // 2:]))


def compare(a: dict, b: dict) -> dict:
    """Differences between two variants: lattice (max vertex distance / solid size, per solid),
    time-averaged peak temperatures (relative)."""
    out = {"lattice": {}}
    for name in a["solids"]:
        la = np.asarray(a["solids"][name]["lattice"])
        lb = np.asarray(b["solids"][name]["lattice"])
        out["lattice"][name] = float(np.linalg.norm(la - lb, axis=1).max() / a["solids"][name]["size"])
    for key in ("peak_T", "peak_T_interior"):
        ta, tb = _late_mean(a[key]), _late_mean(b[key])
        out[key] = abs(ta - tb) / max(ta, tb)
    return out


def order(e1: float, e2: float) -> float | None:
    """Observed order of convergence from two successive differences (None if undefined)."""
    if e1 > 0 and e2 > 0:
        return math.log2(e1 / e2)
    return None


def summarise(runs: list) -> dict:
    pairs = [compare(runs[i], runs[i + 1]) for i in range(len(runs) - 1)]
    orders = {}
    if len(pairs) >= 2 and pairs[0]["lattice"]:
        for name in pairs[0]["lattice"]:
            orders[name] = [order(pairs[i]["lattice"][name], pairs[i + 1]["lattice"][name])
                            for i in range(len(pairs) - 1)]
    return {"pairs": pairs, "lattice_order": orders}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.bench.convergence", description=__doc__.split("\n\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--seconds", type=float, default=3.0, help="simulated time [s]")
    ap.add_argument("--substeps", default="16,32,64", help="fixed substeps per frame, comma-separated")
    ap.add_argument("--resolutions", default=None, help="fluid resolutions, comma-separated (else the scene's)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", default=None, help="write the records here")
    args = ap.parse_args(argv)
    subs = [int(s) for s in args.substeps.split(",")]
    resolutions = [int(r) for r in args.resolutions.split(",")] if args.resolutions else [None]
    runs = []
    for res in resolutions:
        for n in subs:
            rec = run_variant(args.scene, args.overrides, args.seconds, n, res, args.device)
            runs.append(rec)
            sol = "; ".join(f"{k}: tip rise {v['tip_rise'] * 1e3 if v['tip_rise'] is not None else float('nan'):.3f} mm, "
                            f"bend {v['bend_angle'] if v['bend_angle'] is not None else float('nan'):.1f} deg, "
                            f"mass {v['mass'] * 1e6:.2f} mg" for k, v in rec["solids"].items())
            print(f"res {rec['resolution']:4d}  N {n:4d}  dt {rec['dt'] * 1e3:.3f} ms  "
                  f"peak T {_late_mean(rec['peak_T']):7.1f} K  interior {_late_mean(rec['peak_T_interior']):7.1f} K  "
                  f"|mean u| {np.linalg.norm(rec['mean_velocity'][-1]):.3f} m/s  {sol}  ({rec['wall_s']:.0f} s)",
                  flush=True)
    summary = summarise(runs)
    for i, p in enumerate(summary["pairs"]):
        lat = ", ".join(f"{k} {v * 100:.2f} %" for k, v in p["lattice"].items())
        print(f"{runs[i]['resolution']}/{runs[i]['substeps']} vs {runs[i + 1]['resolution']}/{runs[i + 1]['substeps']}: "
              f"lattice {lat}; peak T {p['peak_T'] * 100:.2f} %, interior {p['peak_T_interior'] * 100:.2f} %")
    if summary["lattice_order"]:
        print("observed order of the lattice:", summary["lattice_order"])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"runs": runs, "summary": summary, "argv": sys.argv[1:]}, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
