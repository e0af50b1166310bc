"""``firesim plot DIR``: the run's key curves over time as one PNG (matplotlib, Agg backend).

Panels, each only where it applies:

- bend angle [deg] of each stick, and its tip rise [mm] (the free end's displacement along -gravity);
- out-of-plane displacement [mm] of each sheet;
- mass left of each solid [% of its initial mass];
- burn front of each stick [mm]: how far from its head end the tail-most pyrolysing cell is (frames
  where nothing pyrolyses are left out);
- charred surface area of each solid [mm^2] (surface area times char);
- peak gas temperature [K] (always);
- fuel released by each solid's pyrolysis against the fuel injected into the gas [mg], per solid and
  in total (the two agree when the exchange conserves mass).

A run without solids gets the temperature panel only, and says "no solids" in its title. DIR may
also be a sweep directory (``DIR/sweep.json`` lists ``variants``): then each variant's curves are
overlaid in one colour per variant with a legend by variant name, and where ``<variant>/render``
holds PNGs the last frames are laid side by side in a second PNG.

matplotlib is imported inside the functions: this module is imported on every CLI start.
"""
from __future__ import annotations

import json
import os

import numpy as np

from .render import load_run, run_name
from .schema import SceneError

SWEEP_MANIFEST = "sweep.json"


def add_parser(sub) -> None:
    p = sub.add_parser("plot", help="plot a run's (or a sweep's) curves over time to a PNG (matplotlib)")
    p.add_argument("dir", help="run directory (holds run.json) or sweep directory (holds sweep.json)")
    p.add_argument("--out", help="PNG to write (default: DIR/plots/NAME_curves.png)")


def main(args) -> int:
    result = plot_dir(args.dir, args.out)
    print(f"plot: {os.path.abspath(result['png'])} ({result['panels']} panel{'s' if result['panels'] != 1 else ''})")
    if result.get("frames_png"):
        print(f"last frames: {os.path.abspath(result['frames_png'])}")
    return 0


# -- curves from a manifest ----------------------------------------------------------------------
def _series(frames, get):
    """(t [s], values) of the frames where ``get(frame)`` is a number."""
    t, v = [], []
    for f in frames:
        try:
            x = get(f)
        except (KeyError, TypeError):
            x = None
        if x is not None:
            t.append(float(f["time"]))
            v.append(float(x))
    return np.asarray(t), np.asarray(v)


def solid_kinds(manifest: dict) -> dict:
    """Solid name -> lattice kind ("stick", "sheet", "box" or None) from the frames' statistics."""
    kinds = {}
    for f in manifest["frames"]:
        for name, s in (f.get("solids") or {}).items():
            if kinds.get(name) is None:
                kinds[name] = s.get("lattice_kind")
    return kinds


def curves(manifest: dict) -> dict:
    """Panel key -> list of (label, t [s], values, style, group) for one run; keys only for panels
    that apply.

    Keys: "bend" [deg], "tip" [mm], "out_of_plane" [mm], "mass" [% of initial], "burn_front" [mm],
    "charred_area" [mm^2], "temperature" [K], "fuel" [mg] (null statistics are skipped). ``style`` is "-" (measured in the solid / gas) or "--" (fuel injected into the gas);
    ``group`` is the solid's name, "total" or "gas" (one colour per group in a panel).
    """
    fr = manifest["frames"]
    kinds = solid_kinds(manifest)
    out = {k: [] for k in ("bend", "tip", "out_of_plane", "mass", "burn_front", "charred_area", "temperature",
                           "fuel")}
    for name, kind in kinds.items():
        s = lambda f, key, n=name: f["solids"][n][key]  # noqa: E731
        if kind == "stick":
            t, v = _series(fr, lambda f: s(f, "bend_angle"))
            if len(t):
                out["bend"].append((name, t, v, "-", name))
            t, v = _series(fr, lambda f: s(f, "tip_rise"))
            if len(t):
                out["tip"].append((name, t, v * 1e3, "-", name))
        if kind == "sheet":
            t, v = _series(fr, lambda f: s(f, "out_of_plane"))
            if len(t):
                out["out_of_plane"].append((name, t, v * 1e3, "-", name))
        t, v = _series(fr, lambda f: s(f, "mass") / s(f, "mass_initial") if s(f, "mass_initial") else None)
        if len(t):
            out["mass"].append((name, t, 100.0 * v, "-", name))
        t, v = _series(fr, lambda f: s(f, "burn_front"))
        if len(t):
            out["burn_front"].append((name, t, v * 1e3, "-", name))
        t, v = _series(fr, lambda f: s(f, "charred_area"))
        if len(t):
            out["charred_area"].append((name, t, v * 1e6, "-", name))
        t, v = _series(fr, lambda f: s(f, "fuel_released_total"))
        if len(t):
            out["fuel"].append((f"{name} released", t, v * 1e6, "-", name))
        t, v = _series(fr, lambda f: s(f, "fuel_injected_total"))
        if len(t):
            out["fuel"].append((f"{name} injected", t, v * 1e6, "--", name))
    if len(kinds) > 1:
        t, v = _series(fr, lambda f: sum(x["fuel_released_total"] for x in f["solids"].values()))
        if len(t):
            out["fuel"].append(("total released", t, v * 1e6, "-", "total"))
    if kinds:
        t, v = _series(fr, lambda f: f["fluid"]["fuel_injected_total"])
        if len(t):
            label = "total injected" if len(kinds) > 1 else "injected into gas (total)"
            out["fuel"].append((label, t, v * 1e6, ":" if len(kinds) == 1 else "--", "total"))
    t, v = _series(fr, lambda f: f["fluid"]["max_temperature"])
    out["temperature"].append(("peak gas", t, v, "-", "gas"))
    return {k: v for k, v in out.items() if v}


PANELS = {  # key -> (title, y label), in drawing order
    "bend": ("stick bend angle", "bend angle [deg]"),
    "tip": ("stick tip rise (along -gravity)", "tip rise [mm]"),
    "out_of_plane": ("sheet out-of-plane displacement", "out of plane [mm]"),
    "mass": ("mass left", "mass [% of initial]"),
    "burn_front": ("burn front (from the head end)", "burn front [mm]"),
    "charred_area": ("charred surface area", "charred area [mm^2]"),
    "temperature": ("peak gas temperature", "temperature [K]"),
    "fuel": ("fuel released (solid) vs injected (gas)", "fuel [mg]"),
}


def build_figure(runs, title: str = ""):
    """A matplotlib Figure with one panel per applicable curve set.

    Args:
        runs: list of (variant label or None, manifest). With one run, each curve is labelled by
            solid; with several, colour is the variant (legend by variant name) and the line style
            tells solids and released/injected apart.
        title: the figure title.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    per_run = [(label, curves(m)) for label, m in runs]
    keys = [k for k in PANELS if any(k in c for _, c in per_run)]
    has_solids = any(solid_kinds(m) for _, m in runs)
    n = len(keys)
    cols = 1 if n == 1 else 2 if n <= 4 else 3
    rows = -(-n // cols)
    fig = Figure(figsize=(4.6 * cols, 3.3 * rows + 0.5), dpi=100, layout="constrained")
    if not has_solids:
        title = f"{title} (no solids)" if title else "no solids"
    if title:
        fig.suptitle(title)
    colours = matplotlib.colormaps["tab10"].colors
    styles = ["-", "--", ":", "-."]
    for i, key in enumerate(keys):
        ax = fig.add_subplot(rows, cols, i + 1)
        ax.set_title(PANELS[key][0], fontsize=10)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(PANELS[key][1])
        ax.grid(True, alpha=0.3)
        for r, (label, c) in enumerate(per_run):
            groups = list(dict.fromkeys(g for *_, g in c.get(key, [])))
            for j, (name, t, v, style, group) in enumerate(c.get(key, [])):
                marker = "." if len(t) < 30 else None
                if len(runs) == 1:
                    ax.plot(t, v, style, marker=marker, color=colours[groups.index(group) % len(colours)], label=name)
                else:
                    ls = style if key == "fuel" else styles[groups.index(group) % len(styles)]
                    ax.plot(t, v, ls, marker=marker, color=colours[r % len(colours)], label=label if j == 0 else None)
        if ax.get_legend_handles_labels()[0] and (len(runs) > 1 or key != "temperature"):
            ax.legend(fontsize=7)
    return fig


# -- runs and sweeps -----------------------------------------------------------------------------
def load_sweep(sweep_dir: str) -> list:
    """(name, run directory, status) of each variant listed in ``sweep.json``."""
    path = os.path.join(sweep_dir, SWEEP_MANIFEST)
    try:
        with open(path) as fh:
            data = json.load(fh)
    except (OSError, json.JSONDecodeError) as e:
        raise SceneError(f"cannot be read as JSON: {e}", source=path) from None
    out = []
    for v in data.get("variants", []):
        name = str(v.get("name"))
        d = v.get("dir") or name
        out.append((name, d if os.path.isabs(d) else os.path.join(sweep_dir, d), v.get("status")))
    return out


def _last_render_png(run_dir: str):
    d = os.path.join(run_dir, "render")
    if not os.path.isdir(d):
        return None
    pngs = sorted(p for p in os.listdir(d) if p.endswith(".png") and "_vs_" not in p)  # not --compare pairs
    return os.path.join(d, pngs[-1]) if pngs else None


def frames_figure(items):
    """A Figure laying images side by side: items are (title, PNG path)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.image as mpimg
    from matplotlib.figure import Figure

    n = len(items)
    cols = min(n, 4)
    rows = -(-n // cols)
    fig = Figure(figsize=(3.2 * cols, 2.6 * rows), dpi=120, layout="constrained")
    for i, (title, path) in enumerate(items):
        ax = fig.add_subplot(rows, cols, i + 1)
        ax.imshow(mpimg.imread(path))
        ax.set_title(title, fontsize=9)
        ax.set_axis_off()
    return fig


def plot_dir(path: str, out: str | None = None) -> dict:
    """Plot a run or a sweep directory.

    Returns:
        {"png": path, "panels": panel count, "frames_png": path or None, "skipped": [variant names]}.
    """
    if not os.path.isdir(path):
        raise SceneError("no such run directory", source=path)
    frames_png = None
    skipped = []
    if os.path.isfile(os.path.join(path, SWEEP_MANIFEST)) and not os.path.isfile(os.path.join(path, "run.json")):
        runs, stills = [], []
        for name, d, status in load_sweep(path):
            try:
                m = load_run(d)
            except SceneError:
                skipped.append(name)
                continue
            if not m["frames"]:
                skipped.append(name)
                continue
            runs.append((name, m))
            png = _last_render_png(d)
            if png:
                stills.append((name, png))
        if not runs:
            raise SceneError("no variant has a run with frames yet", source=os.path.join(path, SWEEP_MANIFEST))
        base = os.path.basename(os.path.abspath(path))
        title = f"sweep {base}: {len(runs)} variant{'s' if len(runs) != 1 else ''}"
        if skipped:
            title += f" ({len(skipped)} without frames: {', '.join(skipped)})"
        fig = build_figure(runs, title)
        png = out or os.path.join(path, "plots", f"{base}_curves.png")
        if stills:
            frames_png = os.path.splitext(png)[0] + "_frames.png"
            _save(frames_figure(stills), frames_png)
    else:
        m = load_run(path)
        if not m["frames"]:
            raise SceneError("lists no frames yet: nothing to plot", source=os.path.join(path, "run.json"))
        name = run_name(m, path)
        fig = build_figure([(None, m)], f"{name} ({m.get('status', '?')}, {len(m['frames'])} frames)")
        png = out or os.path.join(path, "plots", f"{name}_curves.png")
    _save(fig, png)
    return {"png": png, "panels": len(fig.axes), "frames_png": frames_png, "skipped": skipped}


def _save(fig, path: str) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)) or ".", exist_ok=True)
    fig.savefig(path)
