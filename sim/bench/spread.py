"""``python -m sim.bench.spread``: how fast does the burn travel along a stick, and does the bend
follow it?

    python -m sim.bench.spread scenes/match_bend.toml --seconds 20
    python -m sim.bench.spread scenes/match_bend.toml --seconds 10 --set domain.resolution=16 --tilts=-30,0,30
    python -m sim.bench.spread scenes/match_bend.toml --seconds 10 --resolutions 16,32 --json spread.json
    python -m sim.bench.spread scenes/paper_crumple.toml --seconds 6

Each variant is the scene run for ``--seconds`` at one fluid resolution and one tilt of its first
stick: the held pose turned by the tilt [deg] about the horizontal axis across the stick, so that a
negative tilt points the head down and a positive one up (gravity stays the scene's vector; the
domain is made ``TILT_HEIGHT`` times taller and centred on the stick's tilted span so the flame
fits, at the level scene's cell size: its resolution is raised with its longest edge). Per frame it
records the stick's ``burn_front`` [m] (run.json's statistic: the distance from the head end of the
farthest pyrolysing cell), ``charred_length`` [m], mass [kg], bend angle [deg] and tip rise [m]; at
the end the lattice's segment axes.

Reported per variant:

* ``front_speed`` [m/s]: the least-squares slope of burn_front over [``--fit-from``, end], ending
  where the front first reaches ``END_SHARE`` of the stick's length (it cannot advance past the
  tail, so a fast variant would be fitted over its stop); ``reached_end`` the time of that [s], or
  None;
* ``min_window_speed`` [m/s]: the least advance of the front over any ``WINDOW`` s of that span,
  over ``WINDOW`` (a stall shows as ~0);
* ``free_end_turn`` [deg]: how far the free end's segment has turned from its rest direction in the
  plane of it and gravity (positive: against gravity, its far end lifted; past 90 it curls back),
  unwrapped: summed joint by joint from the other end (``chain_turn``), so a curl past 180 degrees
  reads 200 or 300, not -160 or -60;
* ``free_end_sideways`` [deg]: how far the free end's segment points out of that plane (the plane of
  its rest direction and gravity; 0: the bend stays in the plane of gravity, as the paper's does; a
  grid that is not mirror-symmetric about the stick leans the flame and the curl to one side);
* ``deformed_span``: the share of the stick's length whose segments have turned by more than
  ``TURNED_DEG`` from their rest direction;
* ``burnt_unturned``: segments whose centre the front passed at least ``AGE`` s before the end that
  have not turned by ``TURNED_DEG`` (0: every segment that burnt has bent);
* ``unreached_turned``: segments whose centre the front never passed that have turned by more
  than ``TURNED_DEG`` (0: the wood the burn has not reached stays straight);
* ``anchor_shift`` [m]: how far the centre of the lattice's anchored end section (``ffd.anchor``)
  has moved from its rest position (None for a lattice without an anchor);
* ``max_bend_share``: the largest bend between two neighbouring segments over the sum of all of
  them (1: a single joint carries the whole bend).

A scene whose solid is a sheet is measured by ``run_sheet`` instead: the charred front's radius
from the igniter, in the sheet's plane.

A measurement tool: it asserts nothing (tests/sim/test_burn_spread.py holds the asserted bounds).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

WINDOW = 2.0  # s
AGE = 2.0  # s
TURNED_DEG = 1.0  # deg
TILT_HEIGHT = 1.5  # the tilted variants' domain height over the scene's
END_SHARE = 0.9  # a stick's front is fitted until it has reached this share of the length


def _tilt_overrides(scene, name: str, tilt_deg: float) -> list:
    """Overrides that turn solid ``name``'s pose by ``tilt_deg`` about the horizontal axis across the
    stick (negative: head down) and fit the domain around the tilted stick."""
    if tilt_deg == 0.0:
        return []
    cfg = scene.solids[name]
    g = np.asarray(scene.domain.gravity, dtype=float)
    up = -g / np.linalg.norm(g)
    from solid.pose import Pose

    R, t = Pose.from_spec(cfg.pose).at(0.0)
    axis_dir = R @ np.array([1.0, 0.0, 0.0])  # local +x: tail -> head
    across = np.cross(axis_dir, up)
    across /= np.linalg.norm(across)
    # rotating by +tilt about `across` lifts the head when across = axis x up
    if abs(float(cfg.pose.rotation[3])) > 0.0:
        raise ValueError(f"sim.bench.spread: solid {name!r} already has a rotated pose; tilt a horizontal one")
    length = float(cfg.shape.length)
    size = np.asarray(scene.domain.size, dtype=float)
    origin = np.asarray(scene.domain.origin, dtype=float)
    up_axis = int(np.argmax(np.abs(up)))
    new_size = size.copy()
    new_size[up_axis] = size[up_axis] * TILT_HEIGHT
    # keep the stick's span inside: centre the taller domain on the tilted stick's midpoint's height,
    # shifted up by the scene's own margin above the stick so the flame keeps its room
    head_rise = math.sin(math.radians(tilt_deg)) * length
    base = np.asarray(t, dtype=float)
    lo_stick = min(0.0, head_rise) + base[up_axis]
    hi_stick = max(0.0, head_rise) + base[up_axis]
    below = base[up_axis] - origin[up_axis]  # the scene's room below its horizontal stick
    new_origin = origin.copy()
    new_origin[up_axis] = lo_stick - below
    if new_origin[up_axis] + new_size[up_axis] < hi_stick + 0.5 * size[up_axis]:
        new_size[up_axis] = hi_stick + 0.5 * size[up_axis] - new_origin[up_axis]
    ax = ",".join(f"{v:.9g}" for v in across)
    # the same cells as the level scene: the resolution counts cells along the longest edge, which
    # the taller domain changes (a coarser grid spreads a flame faster, so the tilts would not compare)
    resolution = max(8, int(round(float(new_size.max()) / scene.domain.cell_size())))
    new_size = new_size * (resolution * scene.domain.cell_size() / float(new_size.max()))
    out = [f"solids.{name}.pose.rotation=[{ax},{tilt_deg:.9g}]", f"domain.resolution={resolution}",
           "domain.size=[" + ",".join(f"{v:.9g}" for v in new_size) + "]",
           "domain.origin=[" + ",".join(f"{v:.9g}" for v in new_origin) + "]"]
    # the igniters turn with the stick about its held point (Rodrigues' rotation)
    th = math.radians(tilt_deg)
    k = across
    for ig_name, ig in scene.ignition.items():
        v = np.asarray(ig.center, dtype=float) - base
        v = v * math.cos(th) + np.cross(k, v) * math.sin(th) + k * (k @ v) * (1.0 - math.cos(th))
        c = base + v
        out.append(f"ignition.{ig_name}.center=[" + ",".join(f"{x:.9g}" for x in c) + "]")
    return out


def _segments(cs, lattice_world):
    """(current, rest) unit axes of the stick lattice's segments, tail to head."""
    from coupling.coupler import stick_centres

    cur, rest = stick_centres(cs, lattice_world)
    a = np.diff(cur, axis=0)
    b = np.diff(rest, axis=0)
    return a / np.linalg.norm(a, axis=1, keepdims=True), b / np.linalg.norm(b, axis=1, keepdims=True)


def _bend_axis(b: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The unit normal b x up of the plane of a segment's rest direction ``b`` and ``up`` (the axis a
    bend against gravity turns about); b x e_x for a segment along up."""
    n = np.cross(b, up)
    return n / np.linalg.norm(n) if np.linalg.norm(n) > 0 else np.cross(b, [1.0, 0.0, 0.0])


def chain_turn(cur: np.ndarray, rest: np.ndarray, free: int, up: np.ndarray) -> float:
    """The free end's turn [deg] from its rest direction about b x up (b its rest direction, outward;
    positive: lifted against gravity), unwrapped: the first segment's turn from its rest direction
    plus the signed turn of every joint out to segment ``free`` (0 or the last), so that a chain
    curling through more than 180 degrees is not read modulo 360. ``cur`` and ``rest`` are the
    segments' unit directions (tail to head), ``up`` a unit vector against gravity."""
    n_seg = len(cur)
    order = list(range(n_seg)) if free == n_seg - 1 else list(range(n_seg - 1, -1, -1))
    sgn = 1.0 if free == n_seg - 1 else -1.0  # the outward direction along the axis
    dirs = [sgn * np.asarray(cur[i], dtype=float) for i in order]
    b = sgn * np.asarray(rest[free], dtype=float)
    n = _bend_axis(b, up)

    def signed(p, q):  # the signed angle from p to q about n [rad]
        return math.atan2(float(np.cross(p, q) @ n), float(p @ q))

    total = signed(sgn * np.asarray(rest[order[0]], dtype=float), dirs[0])
    for p, q in zip(dirs, dirs[1:]):
        total += signed(p, q)
    return math.degrees(total)


def sideways(cur: np.ndarray, rest: np.ndarray, free: int, up: np.ndarray) -> float:
    """How far [deg] the free end's segment ``cur[free]`` points out of the plane of its rest direction
    ``rest[free]`` and ``up`` (a unit vector against gravity): 0 for a bend in the plane of gravity,
    90 for a segment turned straight across it."""
    n = _bend_axis(np.asarray(rest[free], dtype=float), up)
    c = np.asarray(cur[free], dtype=float)
    return math.degrees(math.asin(min(1.0, abs(float(c @ n)) / float(np.linalg.norm(c)))))


def _angle(u, v) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(u * v, axis=-1), -1.0, 1.0)))


def _fit(t: np.ndarray, reach: np.ndarray, fit_from: float):
    """(slope [m/s] of reach over [fit_from, end] by least squares, least advance over WINDOW s of
    that span over WINDOW [m/s]); None where the span is too short."""
    sel = (t >= fit_from) & np.isfinite(reach)
    speed = float(np.polyfit(t[sel], reach[sel], 1)[0]) if sel.sum() >= 3 else None
    win = None
    if sel.sum() >= 3 and t[-1] - fit_from >= WINDOW:
        tt, rr = t[sel], reach[sel]
        adv = [float(np.interp(a + WINDOW, tt, rr) - np.interp(a, tt, rr)) / WINDOW
               for a in tt if a + WINDOW <= tt[-1] + 1e-9]
        win = min(adv) if adv else None
    return speed, win


def front_fit(t: np.ndarray, front: np.ndarray, length: float, fit_from: float):
    """(front_speed [m/s], min_window_speed [m/s], reached_end [s] or None, reach [m] per frame) of a
    stick's burn_front series ``front`` [m] (NaN where nothing pyrolyses) at times ``t`` [s]: the
    least-squares slope over [fit_from, the first frame the front has reached END_SHARE of
    ``length``] and the slowest WINDOW of the front's reach so far over the same span."""
    # the front's reach so far (a statistic of the current pyrolysis; a gap in it is not a retreat)
    reach = np.fmax.accumulate(np.nan_to_num(front, nan=0.0))
    ended = reach >= END_SHARE * length
    t_end = float(t[np.argmax(ended)]) if ended.any() else None
    live = t <= (t_end if t_end is not None else np.inf)  # up to the first frame at the end
    ok = np.isfinite(front) & live
    return _fit(t[ok], front[ok], fit_from)[0], _fit(t[live], reach[live], fit_from)[1], t_end, reach


def run_variant(scene_path: str, overrides, seconds: float, resolution=None, tilt: float = 0.0,
                fit_from: float = 2.0, device: str = "cpu") -> dict:
    """One run; the record described in the module doc."""
    from sim import Simulation, load_scene

    ov = list(overrides)
    if resolution is not None:
        ov.append(f"domain.resolution={resolution}")
    scene = load_scene(scene_path, ov)
    sticks = [n for n, c in scene.solids.items() if c.shape.kind in ("match", "cylinder")]
    if not sticks:
        raise ValueError(f"{scene_path}: sim.bench.spread needs a stick (a match or cylinder solid)")
    name = sticks[0]
    if tilt:
        scene = load_scene(scene_path, ov + _tilt_overrides(scene, name, tilt))
    sim = Simulation(scene, device=device)
    frames = max(1, int(round(seconds * scene.time.fps)))
    ts, front, charred, mass, bend, rise = [], [], [], [], [], []
    start = time.perf_counter()
    for _ in range(frames):
        rec = sim.advance_frame()
        s = rec["solids"][name]
        ts.append(float(rec["time"]))
        front.append(s.get("burn_front"))
        charred.append(s.get("charred_length"))
        mass.append(s["mass"])
        bend.append(s.get("bend_angle"))
        rise.append(s.get("tip_rise"))
    wall = time.perf_counter() - start
    cs = sim.coupler.solids[name]
    lat = cs.lattice_world()
    cur, rest = _segments(cs, lat)
    g = np.asarray(scene.domain.gravity, dtype=float)
    up = -g / np.linalg.norm(g)
    turn = _angle(cur, rest)  # each segment's turn from its rest direction [deg]
    free = 0 if cs.ffd.anchor == "head" else len(cur) - 1
    free_end_turn = chain_turn(cur, rest, free, up)
    free_end_sideways = sideways(cur, rest, free, up)
    # how far the lattice's anchored end section has moved from where it rests [m] (None unanchored)
    from coupling.coupler import stick_centres

    c_now, c_rest = stick_centres(cs, lat)
    end = {"tail": 0, "head": -1}.get(cs.ffd.anchor)
    anchor_shift = None if end is None else float(np.linalg.norm(c_now[end] - c_rest[end]))
    joints = _angle(cur[1:], cur[:-1])
    total = float(joints.sum())
    length = float(scene.solids[name].shape.length)
    n = len(cur)
    t = np.asarray(ts)
    f = np.array([np.nan if v is None else v for v in front], dtype=float)
    speed, win, t_end, reach = front_fit(t, f, length, fit_from)
    # a segment's centre, measured from the head end; the time the front first passed it
    centre_from_head = length - (np.arange(n) + 0.5) * length / n
    passed = [t[np.argmax(reach >= d)] if np.any(reach >= d) else None for d in centre_from_head]
    old = [i for i, tp in enumerate(passed) if tp is not None and t[-1] - tp >= AGE]
    return {"resolution": scene.domain.resolution, "dx": sim.grid.dx, "tilt_deg": tilt, "frames": frames,
            "wall_s": wall, "solid": name, "length": length, "time": ts, "burn_front": front,
            "charred_length": charred, "mass": mass, "bend_angle": bend, "tip_rise": rise,
            "front_speed": speed, "min_window_speed": win, "reached_end": t_end, "free_end_turn": free_end_turn,
            "free_end_sideways": free_end_sideways,
            "anchor_shift": anchor_shift,
            "unreached_turned": int(sum(1 for i, tp in enumerate(passed) if tp is None and turn[i] > TURNED_DEG)),
            "segment_turn": turn.tolist(), "deformed_span": float(np.mean(turn > TURNED_DEG)),
            "burnt_unturned": int(sum(1 for i in old if turn[i] <= TURNED_DEG)), "burnt_segments": len(old),
            "max_bend_share": float(joints.max() / total) if total > 0 else None}


def run_sheet(scene_path: str, overrides, seconds: float, resolution=None, fit_from: float = 2.0,
              device: str = "cpu") -> dict:
    """A sheet's burn: per frame the front's radius [m], the largest distance in the sheet's plane
    from the first igniter's centre (taken into the sheet's local frame) of any cell that has charred
    (char >= 0.5) so far, and the out-of-plane spread [m]; ``front_speed`` [m/s] is the slope of the
    radius over [``fit_from``, end] and ``min_window_speed`` the least advance over ``WINDOW`` s."""
    from sim import Simulation, load_scene

    ov = list(overrides) + ([f"domain.resolution={resolution}"] if resolution is not None else [])
    scene = load_scene(scene_path, ov)
    sheets = [n for n, c in scene.solids.items() if c.shape.kind == "sheet"]
    if not sheets or not scene.ignition:
        raise ValueError(f"{scene_path}: sim.bench.spread's sheet mode needs a sheet and an igniter")
    name = sheets[0]
    sim = Simulation(scene, device=device)
    body = sim.bodies[name]
    from solid.pose import Pose

    R, t0 = Pose.from_spec(scene.solids[name].pose).at(0.0)
    ig = np.asarray(next(iter(scene.ignition.values())).center, dtype=float)
    local = R.T @ (ig - np.asarray(t0, dtype=float))
    c = body.cell_centers()
    dist = np.hypot(c[..., 0] - local[0], c[..., 1] - local[1])
    ever = np.zeros(body.shape, dtype=bool)
    frames = max(1, int(round(seconds * scene.time.fps)))
    ts, radius, oop, oop_mean, mass = [], [], [], [], []
    start = time.perf_counter()
    for _ in range(frames):
        rec = sim.advance_frame()
        ever |= body.char.numpy() >= 0.5
        ts.append(float(rec["time"]))
        radius.append(float(dist[ever].max()) if ever.any() else 0.0)
        oop.append(rec["solids"][name].get("out_of_plane"))
        oop_mean.append(rec["solids"][name].get("out_of_plane_mean"))
        mass.append(rec["solids"][name]["mass"])
    wall = time.perf_counter() - start
    speed, win = _fit(np.asarray(ts), np.asarray(radius), fit_from)
    return {"resolution": scene.domain.resolution, "dx": sim.grid.dx, "frames": frames, "wall_s": wall,
            "solid": name, "time": ts, "front_radius": radius, "out_of_plane": oop, "out_of_plane_mean": oop_mean,
            "mass": mass, "front_speed": speed, "min_window_speed": win}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.bench.spread", description=__doc__.split("\n\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated time [s]")
    ap.add_argument("--resolutions", default=None, help="fluid resolutions, comma-separated (else the scene's)")
    ap.add_argument("--tilts", default="0", help="tilts of the stick [deg], comma-separated (negative: head down)")
    ap.add_argument("--fit-from", type=float, default=2.0, help="start of the front-speed fit [s]")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", default=None, help="write the records here")
    args = ap.parse_args(argv)
    resolutions = [int(r) for r in args.resolutions.split(",")] if args.resolutions else [None]
    tilts = [float(v) for v in args.tilts.split(",")]
    runs = []
    from sim import load_scene

    def mm_s(v):
        return f"{v * 1e3:.2f}" if v is not None else "-"

    sheet = any(c.shape.kind == "sheet" for c in load_scene(args.scene, args.overrides).solids.values())
    for res in resolutions:
        for tilt in [None] if sheet else tilts:
            if sheet:
                r = run_sheet(args.scene, args.overrides, args.seconds, res, args.fit_from, args.device)
                what = (f"sheet front speed {mm_s(r['front_speed'])} mm/s (least over {WINDOW:.0f} s: "
                        f"{mm_s(r['min_window_speed'])})  radius {r['front_radius'][-1] * 1e3:.1f} mm  out of plane "
                        f"{(r['out_of_plane'][-1] or 0) * 1e3:.1f} mm "
                        f"(mean {(r['out_of_plane_mean'][-1] or 0) * 1e3:.1f})")
            else:
                r = run_variant(args.scene, args.overrides, args.seconds, res, tilt, args.fit_from, args.device)
                share = r["max_bend_share"] if r["max_bend_share"] is not None else float("nan")
                what = (f"tilt {tilt:+5.1f} deg  front speed {mm_s(r['front_speed'])} mm/s (least over "
                        f"{WINDOW:.0f} s: {mm_s(r['min_window_speed'])})  front "
                        f"{(r['burn_front'][-1] or 0) * 1e3:.1f} mm  free end turned {r['free_end_turn']:.1f} deg "
                        f"({r['free_end_sideways']:.1f} sideways)  "
                        f"deformed {r['deformed_span'] * 100:.0f} %  burnt unturned "
                        f"{r['burnt_unturned']}/{r['burnt_segments']}  max joint share {share:.2f}")
            runs.append(r)
            print(f"res {r['resolution']:4d}  {what}  mass {r['mass'][-1] * 1e6:.1f} mg  ({r['wall_s']:.0f} s)",
                  flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"runs": runs, "argv": sys.argv[1:]}, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
