"""The burn travels along the match and the bend follows it, in coupled runs at low resolution on
the CPU (match_bend at 2.5 mm fluid cells, `make demo`'s settings: cells no wider than the 2 mm
stick). The slow tests compare tilts and fluid resolutions and run the shipped scenes
(docs/physics.md has the measurements at the shipped resolution)."""
import numpy as np
import pytest
import warp as wp

from sim.bench.spread import run_sheet, run_variant

SLOW_DEVICE = "cuda:0" if wp.is_cuda_available() else "cpu"
"""The slow tests' whole runs go to the GPU where there is one: the same kernels, minutes instead of
an hour (the fast tests stay on the CPU)."""

SCENE = "scenes/match_bend.toml"
FAST = ["domain.resolution=30", "time.max_dt=0.002"]  # make demo's 2.5 mm cells and 2 ms step


@pytest.fixture(scope="module")
def level30():
    """match_bend, 8 s at fluid resolution 30 (2.5 mm cells)."""
    return run_variant(SCENE, FAST, 8.0)


def test_front_leaves_the_head_and_travels_steadily(level30):
    """After the lighter (1 s), the pyrolysis front moves from the head toward the tail at 1-4 mm/s,
    and over every 2 s window from 2 s on it advances by at least 0.5 mm/s (no stall); the front
    statistic never retreats by more than a solid cell from one second to the next."""
    r = level30
    assert 1.0e-3 <= r["front_speed"] <= 4.0e-3, r["front_speed"]
    assert r["min_window_speed"] > 0.5e-3, r["min_window_speed"]
    t = np.asarray(r["time"])
    f = np.array([np.nan if v is None else v for v in r["burn_front"]])
    per_second = f[[int(np.argmin(np.abs(t - s))) for s in range(1, 9)]]
    assert np.all(np.isfinite(per_second))
    assert np.all(np.diff(per_second) > -0.4e-3), per_second
    assert per_second[-1] > 0.3 * r["length"]  # past a third of the stick in 8 s
    # char follows the front: the charred length grows with it
    c = np.asarray([v or 0.0 for v in r["charred_length"]])
    assert c[-1] > 0.6 * per_second[-1] and c[-1] > c[len(c) // 2] > 0.0


def test_bend_follows_the_burn(level30):
    """Every segment the front passed 2 s or more before the end has turned, several of them, none
    carries most of the bend, and the free end has turned against gravity."""
    r = level30
    assert r["burnt_segments"] >= 5
    assert r["burnt_unturned"] == 0
    assert r["max_bend_share"] < 0.3
    assert r["free_end_turn"] > 15.0
    assert r["tip_rise"][-1] > 0.0


def test_no_flame_spreads_without_the_fluid_burning():
    """With the fluid's combustion off (burn_rate 0) the solid's fuel never burns: there is no gas
    flame, so the sub-grid flame has no anchor and covers no surface; the front stays within a
    millimetre of where the lighter and the hot volatiles left it between 2 s and 5 s, while with
    combustion on it travels more than twice as far, and at least 2 mm."""
    from sim import Simulation, load_scene

    sim = Simulation(load_scene(SCENE, FAST + ["fluid.burn_rate=0"]))
    body = sim.bodies["match"]
    fronts = {}
    for f in range(150):
        rec = sim.advance_frame()
        if (f + 1) % 30 == 0:
            fronts[(f + 1) // 30] = rec["solids"]["match"]["burn_front"] or 0.0
        assert body.scratch.flame_cover.numpy().max() == 0.0
    assert sim.fluid.flame.numpy().max() == 0.0
    on = run_variant(SCENE, FAST, 5.0)
    t = np.asarray(on["time"])
    f_on = {s: on["burn_front"][int(np.argmin(np.abs(t - s)))] or 0.0 for s in (2, 5)}
    assert fronts[5] - fronts[2] < 1.0e-3, fronts
    assert f_on[5] - f_on[2] > max(2.0 * (fronts[5] - fronts[2]), 2.0e-3), (f_on, fronts)


def test_match_no_bend_stays_straight_with_the_same_burn():
    """match_no_bend (the deformation off) burns like match_bend, its lattice stays at rest."""
    r = run_variant("scenes/match_no_bend.toml", FAST, 3.0)
    assert max(v or 0.0 for v in r["burn_front"]) > 0.008
    assert max(r["segment_turn"]) == 0.0 and r["free_end_turn"] == 0.0
    assert all(b == 0.0 for b in r["bend_angle"])


@pytest.mark.slow
def test_match_curl_curls_over_its_burnt_length_and_keeps_its_anchor():
    """match_curl (lattice anchored at the tail), the shipped scene (resolution 40, whose grid is
    mirror-symmetric about the stick): the burnt part curls (its free end turns past 90 degrees in
    the plane of gravity; measured 134 at 19.4 s on the CPU, leaning 29 degrees out of that plane),
    every segment the front passed 3 s or more before the end has turned and none it has not
    reached, and the anchored tail stays where it is. At resolution 30 the grid is a quarter cell
    off the stick and the curl left the plane (36 degrees in it over 20 s on an H200, 94 in 3-D)."""
    r = run_variant("scenes/match_curl.toml", [], 20.0, device=SLOW_DEVICE)
    assert r["free_end_turn"] > 90.0
    assert r["unreached_turned"] == 0
    assert r["anchor_shift"] is not None and r["anchor_shift"] < 1.0e-6, r["anchor_shift"]
    t = np.asarray(r["time"])
    front = np.array([0.0 if v is None else v for v in r["burn_front"]])
    reach = np.maximum.accumulate(front)
    n = len(r["segment_turn"])
    centre_from_head = r["length"] - (np.arange(n) + 0.5) * r["length"] / n
    for i, d in enumerate(centre_from_head):
        if np.any(reach >= d) and t[-1] - t[np.argmax(reach >= d)] >= 3.0:
            assert r["segment_turn"][i] > 1.0, (i, r["segment_turn"])


@pytest.mark.slow
def test_tilted_matches_order():
    """Head 30 degrees down spreads faster than level, level faster than 30 degrees up, each by at
    least 20 % (gravity stays the scene's vector; the match is tilted)."""
    speeds = {tilt: run_variant(SCENE, FAST, 8.0, tilt=tilt, device=SLOW_DEVICE)["front_speed"]
              for tilt in (-30.0, 0.0, 30.0)}
    assert speeds[-30.0] > 1.2 * speeds[0.0] > 1.2 * 1.2 * speeds[30.0], speeds


@pytest.mark.slow
def test_front_speed_with_half_the_fluid_cell():
    """Halving the fluid cell (resolution 30 -> 60, 2.5 mm -> 1.25 mm) changes the front speed by
    less than 30 % (not at 3.75 mm cells, coarser than the stick). Measured 2.28 against 2.05 mm/s
    over 10 s (docs/physics.md, "Resolution"); releases up to a5c8c95, which splatted the fuel a
    cell ahead of the front and added the flame's flux to the convection, 2.11 against 1.12."""
    a = run_variant(SCENE, [], 10.0, resolution=30, device=SLOW_DEVICE)["front_speed"]
    b = run_variant(SCENE, [], 10.0, resolution=60, device=SLOW_DEVICE)["front_speed"]
    assert abs(a - b) < 0.3 * b, (a, b)


@pytest.mark.slow
def test_shipped_match_bend_burns_along_and_bends():
    """The shipped scene, 20 s at its resolution: the front travels at 1-4 mm/s without stalling
    past half the stick, the deformed part spans at least 40 % of it, the free end has turned at
    least 45 degrees against gravity, and every segment burnt for 2 s has turned. Measured with this
    release's scenes (on an H100): 1.65 mm/s (slowest 2 s: 1.0), 80 %, 111 degrees, the bend 0.5-1.6 s
    behind the front; with the flame underside share 0.7 of the release before, the segment the front
    passed 2.5 s before the end had not turned (docs/physics.md, "The upper side burns first")."""
    r = run_variant(SCENE, [], 20.0, device=SLOW_DEVICE)
    assert 1.0e-3 <= r["front_speed"] <= 4.0e-3 and r["min_window_speed"] > 0.5e-3
    assert max(v or 0.0 for v in r["burn_front"]) > 0.5 * r["length"]
    assert r["deformed_span"] >= 0.4 and r["free_end_turn"] >= 45.0
    assert r["burnt_unturned"] == 0 and r["max_bend_share"] < 0.3


@pytest.mark.slow
def test_paper_front_spreads_from_the_corner():
    """paper_crumple: the charred front spreads from the lit corner at 2-8 mm/s, and the sheet
    leaves its plane."""
    r = run_sheet("scenes/paper_crumple.toml", [], 6.0, device=SLOW_DEVICE)
    assert 2.0e-3 <= r["front_speed"] <= 8.0e-3, r["front_speed"]
    assert r["min_window_speed"] > 1.0e-3
    assert r["out_of_plane"][-1] > 0.005


def test_tilted_variants_keep_the_level_scenes_cells():
    """A tilted variant's taller domain keeps the level scene's fluid cell (the resolution counts
    cells along the longest edge, so it must rise with it), and the stick still fits inside."""
    from sim import load_scene
    from sim.bench.spread import _tilt_overrides

    level = load_scene(SCENE, FAST)
    for tilt in (-30.0, 30.0):
        tilted = load_scene(SCENE, FAST + _tilt_overrides(level, "match", tilt))
        assert tilted.domain.cell_size() == pytest.approx(level.domain.cell_size(), rel=1e-9)
        assert max(tilted.domain.size) > max(level.domain.size)
        lo = tilted.domain.origin[1]
        hi = lo + tilted.domain.size[1]
        head = 0.045 * np.sin(np.radians(tilt))
        assert lo < min(0.0, head) and hi > max(0.0, head)


def test_front_fit_stops_where_the_front_reaches_the_tail():
    """A front that runs at 5 mm/s from 1 s and stops at the 45 mm stick's end at 9.4 s, sampled to
    12 s: the fit ends where it first reaches 90 % of the length, so it gives 5 mm/s (a fit over the
    whole span, fitted over the stop too, gives less); without reaching it the fit takes all. The
    slowest 2 s window is that of the running span (5 mm/s), not the stop's 0."""
    from sim.bench.spread import END_SHARE, front_fit

    t = np.arange(1, 361) / 30.0
    f = np.minimum(0.005 * (t - 1.0), 0.042)
    f[t < 1.0 + 1e-9] = np.nan
    speed, win, t_end, _ = front_fit(t, f, 0.045, 2.0)
    assert speed == pytest.approx(0.005, rel=1e-6) and win == pytest.approx(0.005, rel=1e-3)
    assert t_end == pytest.approx(1.0 + END_SHARE * 0.045 / 0.005, abs=1.0 / 30.0)
    whole = np.polyfit(t[t >= 2.0], f[t >= 2.0], 1)[0]
    assert whole < 0.9 * 0.005
    speed, win, t_end, _ = front_fit(t, f, 0.09, 2.0)  # a longer stick: never near its end
    assert t_end is None and speed == pytest.approx(whole, rel=1e-9) and win == pytest.approx(0.0, abs=1e-9)


def test_chain_turn_unwraps_a_curl_past_half_a_turn():
    """A 20-segment stick held at its tail, its last 15 segments each turned 20 degrees more than the
    one before, upward (against gravity along -y): the free end has turned 300 degrees, which the
    angle between its rest and current directions alone would read as -60. Held at its head
    (free end 0, the mirror curl, head end lifted), the same. A straight chain: 0.

    Catches: a free-end turn read modulo 360 (match_curl's hook past the vertical then fails the
    slow test's 90 degrees), or the wrong sign."""
    from sim.bench.spread import chain_turn

    up = np.array([0.0, 1.0, 0.0])
    rest = np.tile([1.0, 0.0, 0.0], (20, 1))
    ang = np.radians(np.concatenate([np.zeros(5), 20.0 * np.arange(1, 16)]))
    cur = np.stack([np.cos(ang), np.sin(ang), np.zeros(20)], axis=1)
    assert chain_turn(cur, rest, 19, up) == pytest.approx(300.0, abs=1e-6)
    # held at the head: the segments (tail -> head) of the tail end's curl, its outward end lifted
    mirrored = np.stack([np.cos(ang[::-1]), -np.sin(ang[::-1]), np.zeros(20)], axis=1)
    assert chain_turn(mirrored, rest, 0, up) == pytest.approx(300.0, abs=1e-6)
    assert chain_turn(rest, rest, 19, up) == 0.0


def test_sideways_reads_how_far_the_free_end_leaves_the_plane_of_gravity():
    """A stick along +x under gravity along -y: its free end turned 40 degrees up in the x-y plane is
    0 degrees sideways; turned 30 degrees toward +z (then lifted) it is 30 degrees sideways, toward -z
    the same; straight across the plane, 90.

    Catches: a sideways measure read in the plane of gravity (a curl that leans out of it would pass
    the slow curl test), or one that depends on which side it leans to."""
    from sim.bench.spread import sideways

    up = np.array([0.0, 1.0, 0.0])
    rest = np.tile([1.0, 0.0, 0.0], (4, 1))
    a = np.radians(40.0)
    cur = rest.copy()
    cur[3] = [np.cos(a), np.sin(a), 0.0]
    assert sideways(cur, rest, 3, up) == pytest.approx(0.0, abs=1e-9)
    s = np.radians(30.0)
    for side in (1.0, -1.0):
        cur[3] = [np.cos(s) * np.cos(a), np.cos(s) * np.sin(a), side * np.sin(s)]
        assert sideways(cur, rest, 3, up) == pytest.approx(30.0, abs=1e-6)
    cur[3] = [0.0, 0.0, 2.0]  # not a unit vector: still 90
    assert sideways(cur, rest, 3, up) == pytest.approx(90.0, abs=1e-6)
