"""firesim render / plot: pictures of a real (tiny) plume run and of synthetic runs with solid meshes.

The pictures are checked for content, not pixels: what a frame adds over the empty scene (background,
domain outline, time) is located in the image and must sit where the physics puts it.
"""
import json
import math
import os

import numpy as np
import pytest

from sim.cli import main as cli_main

W, H = 160, 120
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _imread(path):
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    if img.dtype != np.uint8:
        img = np.round(img * 255).astype(np.uint8)
    return img[..., :3]


def _content_mask(img, empty, tol=12):
    """Pixels a frame's content (gas, solids, scalar bar) changed against the empty scene."""
    return np.abs(img.astype(int) - empty.astype(int)).max(axis=-1) > tol


def _left(mask):
    """Drop the right 20 % of the picture, where the scalar bar sits."""
    return mask[:, : int(0.8 * mask.shape[1])]


# -- a real run ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plume_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("plume") / "run")
    rc = cli_main(["run", os.path.join(ROOT, "scenes", "plume.toml"), "--out", out, "--force",
                   "--set", "domain.resolution=16", "--set", "time.frames=3"])
    assert rc == 0
    return out


def test_render_plume_pngs_and_video(plume_run, tmp_path, capsys):
    from sim.render import load_run, render_frame, run_camera

    out = str(tmp_path / "render")
    assert cli_main(["render", plume_run, "--out", out, "--size", f"{W},{H}"]) == 0
    assert out in capsys.readouterr().out
    pngs = sorted(p for p in os.listdir(out) if p.endswith(".png"))
    assert pngs == ["plume_0001.png", "plume_0002.png", "plume_0003.png"]
    manifest = load_run(plume_run)
    last = manifest["frames"][-1]
    empty = render_frame(plume_run, manifest, {"index": 0, "time": last["time"], "files": {}}, (W, H),
                         camera=run_camera(plume_run, manifest, manifest["frames"], W / H))
    background = _content_mask(empty, np.zeros_like(empty) + empty[0, 0], tol=30)  # the outline and text
    for name in pngs:
        img = _imread(os.path.join(out, name))
        assert img.shape == (H, W, 3)
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10
    hot = _left(_content_mask(img, empty))
    # the hot plate heats the gas: the plume is visible
    assert hot.sum() > 30
    # ... and sits below the domain's centre in the picture: it starts at the floor plate, and the
    # picture's up is -gravity (+y in this scene)
    rows_outline = np.nonzero(background)[0]
    rows_hot = np.nonzero(hot)[0]
    assert rows_hot.mean() > 0.5 * (rows_outline.min() + rows_outline.max())
    mp4 = os.path.join(out, "plume.mp4")
    assert os.path.getsize(mp4) > 1000
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(mp4)
    meta = reader.__next__()
    assert tuple(meta["size"]) == (W, H)
    assert sum(1 for _ in reader) == 3


def test_render_every_and_no_video(plume_run, tmp_path):
    out = str(tmp_path / "r")
    assert cli_main(["render", plume_run, "--out", out, "--size", "64,48", "--every", "2", "--no-video"]) == 0
    assert sorted(os.listdir(out)) == ["plume_0001.png", "plume_0003.png"]  # the last frame always


# -- synthetic runs with solid meshes ------------------------------------------------------------
def _stick_mesh(axis, centre, length, t_cold, t_hot):
    """A cylinder along world ``axis``; temperature rises linearly from t_cold to t_hot along it."""
    import pyvista as pv

    d = np.zeros(3)
    d[axis] = 1.0
    mesh = pv.Cylinder(center=centre, direction=d, radius=0.003, height=length, resolution=16).triangulate()
    s = (np.asarray(mesh.points)[:, axis] - (centre[axis] - length / 2)) / length
    faces = np.asarray(mesh.faces).reshape(-1, 4)[:, 1:]
    return np.asarray(mesh.points), faces, t_cold + (t_hot - t_cold) * np.clip(s, 0, 1)


def _solid_stats(kind, k, n):
    m0 = 2e-4
    s = {"mass": m0 * (1 - 0.1 * k / n), "mass_initial": m0, "mass_lost_total": m0 * 0.1 * k / n,
         "fuel_released_total": 0.9 * m0 * 0.1 * k / n, "fuel_injected_total": 0.9 * m0 * 0.1 * k / n,
         "max_temperature": 300 + 100 * k, "burning": k > 0, "lattice": [[0, 0, 0], [0.01, 0, 0]],
         "lattice_kind": kind, "tip_rise": None, "tip_displacement": None, "bend_angle": None}
    if kind == "stick":
        s.update(tip_rise=0.002 * k / n, tip_displacement=0.002 * k / n, bend_angle=30.0 * k / n)
    else:
        s.update(out_of_plane=0.003 * k / n)
    return s


def make_synthetic_run(root, gravity, stick_axis, frames=2, name="synth", sheet=False, gas_blob=None):
    """A run directory as sim/runner.py writes it: run.json and VTP/PLY meshes of a hot stick, and
    with ``gas_blob`` = world centre [m] a VDB per frame with a 1500 K ball of gas there."""
    from sim.output.meshes import write_mesh

    os.makedirs(root, exist_ok=True)
    shape, dx, origin = [8, 8, 8], 0.01, [0.0, 0.0, 0.0]
    centre = [0.04, 0.04, 0.04]
    recs = []
    kinds = {"match": "stick", "paper": "sheet"} if sheet else {"match": "stick"}
    for k in range(1, frames + 1):
        meshes = {}
        verts, faces, temp = _stick_mesh(stick_axis, centre, 0.06, 300.0, 1500.0)
        entry = {}
        for fmt in ("ply", "vtp"):
            rel = os.path.join("meshes", "match", f"match_{k:04d}.{fmt}")
            write_mesh(os.path.join(root, rel), verts, faces, temp)
            entry[fmt] = rel
        meshes["match"] = entry
        solids = {s: _solid_stats(kind, k, frames) for s, kind in kinds.items()}
        vdb = None
        if gas_blob is not None:
            from sim.output.vdb import write_frame

            c = (np.indices(shape).transpose(1, 2, 3, 0) + 0.5) * dx + np.asarray(origin)
            r2 = ((c - np.asarray(gas_blob)) ** 2).sum(-1)
            T = 293.15 + 1200.0 * np.exp(-r2 / (2 * 0.012 ** 2))
            vdb = f"vdb/{name}_{k:04d}.vdb"
            write_frame(os.path.join(root, vdb), origin, dx, {"temperature": T, "density": np.zeros(shape),
                                                               "flame": (T > 1000).astype(float)})
        recs.append({"index": k, "time": k / 30.0, "substeps": 1, "wall_s": 0.01,
                     "files": {"vdb": vdb, "meshes": meshes},
                     "fluid": {"max_temperature": 300.0 + 200 * k, "max_divergence": 0.0, "pressure_iterations": 1,
                               "pressure_residual": 0.0, "fuel_total": 0.0, "smoke_total": 0.0,
                               "fuel_injected_total": sum(s["fuel_injected_total"] for s in solids.values())},
                     "solids": solids})
    manifest = {"firesim_manifest": 1,
                "scene": {"name": name, "domain": {"gravity": list(gravity), "ambient_temperature": 293.15},
                          "time": {"fps": 30.0}},
                "grid": {"shape": shape, "dx": dx, "origin": origin}, "device": "cpu", "versions": {},
                "status": "complete", "frames": recs}
    with open(os.path.join(root, "run.json"), "w") as fh:
        json.dump(manifest, fh)
    return root


@pytest.mark.parametrize("gravity,axis,tall", [((0, 0, -9.81), 2, True), ((0, -9.81, 0), 1, True),
                                                ((0, 0, -9.81), 0, False), ((-9.81, 0, 0), 0, True)])
def test_render_mesh_up_is_minus_gravity(tmp_path, gravity, axis, tall):
    """A stick along -gravity stands upright in the picture, one across it lies flat; its hot end is
    drawn brighter than its cold end (one fixed temperature colour range)."""
    from sim.render import load_run, render_frame, run_camera

    run = make_synthetic_run(str(tmp_path / "run"), gravity, axis, frames=1)
    m = load_run(run)
    fr = m["frames"][0]
    cam = run_camera(run, m, m["frames"], W / H)
    img = render_frame(run, m, fr, (W, H), str(tmp_path / "f.png"), camera=cam)
    assert _imread(str(tmp_path / "f.png")).shape == (H, W, 3)
    empty = render_frame(run, m, {"index": 0, "time": fr["time"], "files": {}}, (W, H), camera=cam)
    mask = _left(_content_mask(img, empty))
    rows, cols = np.nonzero(mask)
    assert mask.sum() > 40
    height, width = np.ptp(rows) + 1, np.ptp(cols) + 1
    if tall:
        assert height > 2 * width
        # temperature rises along +axis; +axis is up (rows decrease) when gravity is -axis
        lum = img[..., :3].astype(float).sum(-1)[:, : mask.shape[1]]
        top = lum[mask & (np.arange(H)[:, None] < rows.min() + height / 3)].mean()
        bottom = lum[mask & (np.arange(H)[:, None] > rows.max() - height / 3)].mean()
        assert top > bottom + 60
    else:
        assert width > 2 * height


def test_render_gas_above_solid(tmp_path):
    """A hot gas ball placed above the stick (along -gravity) is drawn above it: the VDB's index ->
    world placement and the solid's world coordinates agree in the picture."""
    from sim.render import load_run, render_frame, run_camera

    run = make_synthetic_run(str(tmp_path / "run"), (0, -9.81, 0), 0, frames=1, gas_blob=(0.04, 0.065, 0.04))
    m = load_run(run)
    fr = m["frames"][0]
    cam = run_camera(run, m, m["frames"], W / H)
    both = render_frame(run, m, fr, (W, H), camera=cam)
    solid_only = render_frame(run, m, dict(fr, files=dict(fr["files"], vdb=None)), (W, H), camera=cam)
    empty = render_frame(run, m, {"index": 0, "time": fr["time"], "files": {}}, (W, H), camera=cam)
    solid = _left(_content_mask(solid_only, empty))
    gas = _left(_content_mask(both, solid_only)) & ~solid
    assert gas.sum() > 30 and solid.sum() > 30
    assert np.nonzero(gas)[0].mean() < np.nonzero(solid)[0].mean() - 5  # rows grow downward


def test_render_cli_errors(tmp_path, capsys):
    missing = str(tmp_path / "nope")
    assert cli_main(["render", missing]) == 2
    assert missing in capsys.readouterr().err
    bare = tmp_path / "bare"
    bare.mkdir()
    assert cli_main(["render", str(bare)]) == 2
    err = capsys.readouterr().err
    assert str(bare) in err and "run.json" in err
    assert cli_main(["plot", str(bare)]) == 2
    assert str(bare) in capsys.readouterr().err
    run = make_synthetic_run(str(tmp_path / "noframes"), (0, -9.81, 0), 1, frames=1)
    with open(os.path.join(run, "run.json")) as fh:
        m = json.load(fh)
    m["frames"] = []
    with open(os.path.join(run, "run.json"), "w") as fh:
        json.dump(m, fh)
    assert cli_main(["render", run]) == 2
    assert "no frames" in capsys.readouterr().err
    assert cli_main(["plot", missing]) == 2
    assert missing in capsys.readouterr().err


# -- plot ----------------------------------------------------------------------------------------
def test_plot_panels(plume_run, tmp_path):
    from sim.plot import build_figure, curves, plot_dir
    from sim.render import load_run

    # fluid only: just the peak gas temperature, and the title says there are no solids
    fig = build_figure([(None, load_run(plume_run))], "plume")
    assert len(fig.axes) == 1 and "no solids" in fig._suptitle.get_text()
    # a stick and a sheet: bend, tip rise, out of plane, mass, temperature, fuel
    run = make_synthetic_run(str(tmp_path / "both"), (0, -9.81, 0), 0, frames=3, sheet=True)
    m = load_run(run)
    c = curves(m)
    assert list(c) == ["bend", "tip", "out_of_plane", "mass", "temperature", "fuel"]
    assert [lbl for lbl, *_ in c["fuel"]] == ["match released", "match injected", "paper released",
                                            "paper injected", "total released", "total injected"]
    _, t, v, *_ = c["mass"][0]
    assert np.all(np.diff(v) < 0) and v[0] < 100.0  # the synthetic stick loses mass every frame
    out = str(tmp_path / "p.png")
    assert cli_main(["plot", run, "--out", out]) == 0
    img = _imread(out)
    assert img.shape[0] > 200 and len(np.unique(img.reshape(-1, 3), axis=0)) > 10
    res = plot_dir(run, out)
    assert res["panels"] == 6


def test_plot_sweep(tmp_path):
    from sim.plot import plot_dir
    from sim.render import render_run

    sweep = tmp_path / "sweep"
    variants = []
    for i, name in enumerate(["alpha_low", "alpha_high"]):
        make_synthetic_run(str(sweep / name), (0, -9.81, 0), 0, frames=2, name=name)
        variants.append({"name": name, "params": {"ffd.alpha": 1e-4 * (i + 1)}, "status": "complete", "dir": name})
    render_run(str(sweep / "alpha_low"), size=(64, 48), video=False)
    variants.append({"name": "crashed", "params": {}, "status": "failed", "dir": "crashed"})
    (sweep / "sweep.json").write_text(json.dumps({"variants": variants}))
    res = plot_dir(str(sweep))
    assert res["panels"] == 5  # bend, tip, mass, temperature, fuel
    from sim.plot import build_figure
    from sim.render import load_run

    fig = build_figure([(n, load_run(str(sweep / n))) for n in ("alpha_low", "alpha_high")])
    for ax in fig.axes:  # every panel tells the variants apart by name
        assert {t.get_text() for t in ax.get_legend().get_texts()} == {"alpha_low", "alpha_high"}
    assert res["skipped"] == ["crashed"]
    assert os.path.getsize(res["png"]) > 0
    assert res["frames_png"] and _imread(res["frames_png"]).shape[1] > 100  # alpha_low's last frame


# -- char and the burn ---------------------------------------------------------------------------
def _char_stick_run(root):
    """A synthetic run (gravity -y) whose one frame holds an upright stick at ambient temperature,
    its upper half charred (char 1) and its lower half virgin wood (char 0)."""
    import pyvista as pv

    from sim.output.meshes import write_mesh

    run = make_synthetic_run(root, (0, -9.81, 0), 1, frames=1)
    mesh = pv.Line((0.04, 0.01, 0.04), (0.04, 0.07, 0.04), resolution=60).tube(radius=0.003, n_sides=16,
                                                                               capping=True).triangulate()
    pts = np.asarray(mesh.points)
    faces = np.asarray(mesh.faces).reshape(-1, 4)[:, 1:]
    char = (pts[:, 1] > 0.04).astype(float)
    with open(os.path.join(run, "run.json")) as fh:
        files = json.load(fh)["frames"][0]["files"]["meshes"]["match"]
    for rel in files.values():
        write_mesh(os.path.join(run, rel), pts, faces, np.full(len(pts), 293.15), char)
    return run


@pytest.mark.parametrize("fmt", ["vtp", "ply"])
def test_render_char_black_and_virgin_wood_light_brown(tmp_path, fmt):
    """At ambient temperature, virgin wood is drawn light brown (not black, as a colour map starting
    at ambient would), and charred wood black; both from the VTP and from firesim's PLY files."""
    from sim.render import load_run, render_frame, run_camera

    run = _char_stick_run(str(tmp_path / "run"))
    m = load_run(run)
    fr = m["frames"][0]
    if fmt == "ply":
        fr["files"]["meshes"]["match"].pop("vtp")
    cam = run_camera(run, m, m["frames"], W / H)
    img = render_frame(run, m, fr, (W, H), camera=cam)
    empty = render_frame(run, m, {"index": 0, "time": fr["time"], "files": {}}, (W, H), camera=cam)
    mask = _left(_content_mask(img, empty))
    rows, _ = np.nonzero(mask)
    assert mask.sum() > 40
    height = np.ptp(rows) + 1
    px = img[:, : mask.shape[1]].astype(float)
    top = px[mask & (np.arange(H)[:, None] < rows.min() + height / 3)].mean(axis=0)  # charred
    bottom = px[mask & (np.arange(H)[:, None] > rows.max() - height / 3)].mean(axis=0)  # virgin
    assert top.sum() < 120  # black
    assert bottom.sum() > 250 and bottom[0] > bottom[1] > bottom[2] and bottom[0] - bottom[2] > 40  # brown


def test_solid_colors_ramp():
    """Wood is tan and stays tan until it glows; char blends it to black; above EMBER_START any
    surface, charred or not, glows dark red to orange to yellow with temperature (embers)."""
    from sim.render import CHAR_COLOR, EMBER_FULL, EMBER_START, GLOW_RAMP, WOOD_COLOR, solid_colors

    c = solid_colors([293.15, 600.0, 900.0, 1300.0, 1800.0, 2500.0])
    assert np.allclose(c[0], WOOD_COLOR) and np.allclose(c[1], WOOD_COLOR)  # below EMBER_START: wood
    assert np.allclose(c[4], GLOW_RAMP[-1][1]) and np.allclose(c[5], c[4])
    assert np.all(np.diff(c.sum(axis=1)[2:5]) > 0)  # hotter is brighter from the glow on
    assert c[2][0] > c[2][1] > c[2][2] and c[2][0] - c[2][2] > 0.4  # orange-red
    ch = solid_colors([293.15, 293.15, 650.0, EMBER_FULL, 1300.0], [1.0, 0.5, 1.0, 1.0, 1.0])
    assert np.allclose(ch[0], CHAR_COLOR) and np.allclose(ch[2], CHAR_COLOR)  # cold char is black
    assert np.allclose(ch[1], 0.5 * (np.asarray(WOOD_COLOR) + np.asarray(CHAR_COLOR)))
    # hot char glows: an ember at 1300 K is bright orange-yellow, as hot wood is
    assert np.allclose(ch[4], c[3]) and ch[4][0] > 0.9 and ch[4][1] > 0.5 and ch[4][2] < 0.4
    assert ch[3].sum() > 1.5 and EMBER_START < EMBER_FULL


def test_plot_burn_front_and_charred_area(tmp_path, capsys):
    from sim.plot import build_figure, curves, plot_dir
    from sim.render import load_run

    run = make_synthetic_run(str(tmp_path / "burn"), (0, -9.81, 0), 0, frames=4, sheet=True)
    path = os.path.join(run, "run.json")
    with open(path) as fh:
        m = json.load(fh)
    fronts = [None, 0.001, 0.002, 0.004]  # [m]; nothing pyrolyses in frame 1
    for f, front in zip(m["frames"], fronts):
        k = f["index"]
        f["solids"]["match"].update(burn_front=front, charred_area=2e-6 * k, charred_length=0.001 * k)
        f["solids"]["paper"].update(burn_front=None, charred_area=5e-6 * (k - 1), charred_length=None)
    with open(path, "w") as fh:
        json.dump(m, fh)
    m = load_run(run)
    c = curves(m)
    assert list(c) == ["bend", "tip", "out_of_plane", "mass", "burn_front", "charred_area", "temperature", "fuel"]
    assert [lbl for lbl, *_ in c["burn_front"]] == ["match"]  # sticks only; the sheet's nulls are skipped
    _, t, v, *_ = c["burn_front"][0]
    assert np.allclose(t, [2 / 30, 3 / 30, 4 / 30]) and np.allclose(v, [1.0, 2.0, 4.0])  # [mm], null skipped
    assert [lbl for lbl, *_ in c["charred_area"]] == ["match", "paper"]
    assert np.allclose(c["charred_area"][0][2], [2.0, 4.0, 6.0, 8.0])  # [mm^2]
    assert np.allclose(c["charred_area"][1][2], [0.0, 5.0, 10.0, 15.0])
    fig = build_figure([(None, m)], "burn")
    titles = [ax.get_title() for ax in fig.axes]
    assert "burn front (from the head end)" in titles and "charred surface area" in titles
    ax = fig.axes[titles.index("charred surface area")]
    assert {t.get_text() for t in ax.get_legend().get_texts()} == {"match", "paper"}
    assert cli_main(["plot", run, "--out", str(tmp_path / "p.png")]) == 0
    assert "(8 panels)" in capsys.readouterr().out
    assert plot_dir(run, str(tmp_path / "q.png"))["panels"] == 8
    # a run from before the burn statistics (no such keys) plots as before
    old = make_synthetic_run(str(tmp_path / "old"), (0, -9.81, 0), 0, frames=2)
    assert "burn_front" not in curves(load_run(old)) and "charred_area" not in curves(load_run(old))


# -- framing, the gas, comparisons ---------------------------------------------------------------
def _tube(points, radius=0.003):
    """A closed triangulated tube [m] along a polyline: (vertices, faces)."""
    import pyvista as pv

    mesh = pv.MultipleLines(points=np.asarray(points, dtype=float)).tube(radius=radius, n_sides=12,
                                                                            capping=True).triangulate()
    return np.asarray(mesh.points), np.asarray(mesh.faces).reshape(-1, 4)[:, 1:]


def _bent_stick_run(root, name="bent", bend_deg=90.0, gravity=(0.0, 0.0, -9.81), axis=(1.0, 1.0, 0.0)):
    """A synthetic two-frame run: a 5 cm stick held at one end along the horizontal ``axis``, straight
    in frame 1, its free end bent up (against gravity) by ``bend_deg`` in frame 2 along an arc in the
    vertical plane through the axis, hot (1200 K) where it bent. Returns (run, bend-plane normal)."""
    from sim.output.meshes import write_mesh

    run = make_synthetic_run(root, gravity, 0, frames=2, name=name)
    d = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    up = -np.asarray(gravity, dtype=float) / np.linalg.norm(gravity)
    held, length = np.array([0.015, 0.015, 0.03]), 0.05
    s = np.linspace(0.0, length, 41)
    with open(os.path.join(run, "run.json")) as fh:
        frames = json.load(fh)["frames"]
    for k, fr in enumerate(frames):
        if k == 0 or bend_deg == 0:
            pts = held + s[:, None] * d
        else:
            rad = length / math.radians(bend_deg)
            pts = held + rad * np.sin(s / rad)[:, None] * d + rad * (1 - np.cos(s / rad))[:, None] * up
        verts, faces = _tube(pts)
        hot = 293.15 + 900.0 * k * np.clip(((verts - held) @ d) / length, 0, 1)
        for rel in fr["files"]["meshes"]["match"].values():
            write_mesh(os.path.join(run, rel), verts, faces, hot)
    return run, np.cross(d, up)


def _bounds_union(run, manifest):
    from sim.render import solid_meshes

    b = np.array([m.bounds for f in manifest["frames"] for m in solid_meshes(run, f).values()]).reshape(-1, 3, 2)
    return b[:, :, 0].min(axis=0), b[:, :, 1].max(axis=0)


@pytest.mark.parametrize("gravity,axis", [((0, -9.81, 0), 0), ((0, 0, -9.81), 1), ((-9.81, 0, 0), 2)])
def test_camera_on_the_solids_across_gravity(tmp_path, gravity, axis):
    """The camera looks at the solids (its focal point inside their bounds over the frames), across
    gravity (view direction normal to it), and the solids fill a good part of the picture."""
    from sim.render import load_run, run_camera

    run = make_synthetic_run(str(tmp_path / "run"), gravity, axis, frames=2)
    m = load_run(run)
    view = run_camera(run, m, m["frames"], W / H)
    lo, hi = _bounds_union(run, m)
    assert np.all(np.asarray(view.focal_point) >= lo) and np.all(np.asarray(view.focal_point) <= hi)
    g = np.asarray(gravity, dtype=float) / np.linalg.norm(gravity)
    assert abs(float(view.direction @ g)) < 1e-6
    assert np.allclose(np.asarray(view.view_up), -g, atol=1e-6)  # up in the picture is -gravity
    assert view.framing == "solids" and np.all(view.hi - view.lo < 0.08)  # not the 8 cm domain


def test_camera_across_the_bend_plane(tmp_path):
    """A stick lying along a diagonal that bends up is seen along its bend plane's normal (not
    along a world axis), across gravity, with its free end on the picture's right."""
    from sim.render import bend_plane, load_run, render_frame, run_camera, solid_meshes

    run, normal = _bent_stick_run(str(tmp_path / "run"))
    m = load_run(run)
    p0, p1 = (solid_meshes(run, f)["match"].points for f in m["frames"])
    axis, n, offset = bend_plane(p0, p1)
    assert n is not None and abs(float(n @ normal)) > 1 - 1e-6 and offset > 0.01
    assert float(axis @ np.array([1.0, 1.0, 0.0])) > 0  # toward the free end
    view = run_camera(run, m, m["frames"], W / H)
    assert view.kind == "stick"
    assert abs(float(view.direction @ normal)) > 1 - 1e-6
    assert abs(float(view.direction @ np.array([0.0, 0.0, 1.0]))) < 1e-6
    # frame 1 from the side: a horizontal bar; frame 2: the bent part rises at the right
    for k, fr in enumerate(m["frames"]):
        img = render_frame(run, m, fr, (W, H), camera=view, gas="off")
        empty = render_frame(run, m, {"index": 0, "time": fr["time"], "files": {}}, (W, H), camera=view, gas="off")
        rows, cols = np.nonzero(_left(_content_mask(img, empty)))
        if k == 0:
            assert np.ptp(cols) > 3 * np.ptp(rows)
        else:
            top = rows < rows.min() + 0.2 * np.ptp(rows)
            assert cols[top].mean() > cols.mean() + 0.15 * np.ptp(cols)
    # a straight stick alone is seen across the same plane (the plane it would bend in, with gravity)
    straight, _ = _bent_stick_run(str(tmp_path / "straight"), bend_deg=0.0)
    ms = load_run(straight)
    assert abs(float(run_camera(straight, ms, ms["frames"], W / H).direction @ normal)) > 1 - 1e-6


def test_camera_sheet_three_quarter_from_above(tmp_path):
    """A flat sheet (no stick) is seen in a 3/4 view from above: raised SHEET_ELEVATION_DEG, turned
    45 degrees off the world axes."""
    import pyvista as pv

    from sim.output.meshes import write_mesh
    from sim.render import SHEET_ELEVATION_DEG, load_run, run_camera

    run = make_synthetic_run(str(tmp_path / "run"), (0, -9.81, 0), 0, frames=1)
    with open(os.path.join(run, "run.json")) as fh:
        m = json.load(fh)
    m["frames"][0]["solids"] = {}  # no lattice kind: the shape tells
    with open(os.path.join(run, "run.json"), "w") as fh:
        json.dump(m, fh)
    sheet = pv.Plane(center=(0.04, 0.02, 0.04), direction=(0, 1, 0), i_size=0.05, j_size=0.05).triangulate()
    for rel in m["frames"][0]["files"]["meshes"]["match"].values():
        write_mesh(os.path.join(run, rel), np.asarray(sheet.points), np.asarray(sheet.faces).reshape(-1, 4)[:, 1:],
                   np.full(sheet.n_points, 293.15))
    m = load_run(run)
    view = run_camera(run, m, m["frames"], W / H)
    d = view.direction
    assert view.kind == "sheet"
    assert abs(float(-d[1]) - math.sin(math.radians(SHEET_ELEVATION_DEG))) < 1e-6  # looking down
    assert abs(abs(d[0]) - abs(d[2])) < 1e-6  # from a corner


def _fire_pixels(img):
    px = img.astype(int)
    return (px[..., 0] > px[..., 2] + 40) & (px[..., 0] >= px[..., 1])


def test_gas_off_shows_the_solid_alone(tmp_path, capsys):
    """A hot gas ball above the stick: with --gas off no fire-coloured pixel lies away from the
    solid; with the gas on (default) there are, and the solid still shows through the flame."""
    from scipy.ndimage import binary_dilation

    from sim.render import load_run, render_frame, run_camera

    run = make_synthetic_run(str(tmp_path / "run"), (0, -9.81, 0), 0, frames=1, gas_blob=(0.04, 0.05, 0.04))
    m = load_run(run)
    fr = m["frames"][0]
    view = run_camera(run, m, m["frames"], W / H)
    assert view.hi[1] > 0.055  # the view box holds the hot gas above the stick
    out = str(tmp_path / "off")
    assert cli_main(["render", run, "--out", out, "--size", f"{W},{H}", "--gas", "off", "--no-video"]) == 0
    off = _imread(os.path.join(out, "synth_0001.png"))
    on = render_frame(run, m, fr, (W, H), camera=view)
    fire_only = render_frame(run, m, fr, (W, H), camera=view, gas="fire")
    empty = render_frame(run, m, {"index": 0, "time": fr["time"], "files": {}}, (W, H), camera=view)
    solid = _content_mask(off, empty)
    assert _left(solid).sum() > 40
    away = ~binary_dilation(solid, iterations=2)
    assert not _left(_fire_pixels(off) & away).any()
    assert _left(_fire_pixels(on) & away).sum() > 30
    assert _left(_fire_pixels(fire_only) & away).sum() > 30
    # less opaque: where gas and solid overlap the solid still changes the picture
    both_no_solid = render_frame(run, m, dict(fr, files=dict(fr["files"], meshes={})), (W, H), camera=view)
    overlap = _left(solid & _fire_pixels(both_no_solid))
    assert overlap.sum() > 5
    assert np.abs(on.astype(int) - both_no_solid.astype(int)).max(axis=-1)[:, : overlap.shape[1]][overlap].mean() > 15


def test_grids_with_zero_or_ambient_background(tmp_path):
    """The temperature grid reads the same whether the VDB's background is 0 K or ambient and
    whether the untouched air is stored or left inactive: inactive voxels are ambient air."""
    from sim.output.vdb import import_openvdb
    from sim.render import frame_grids

    vdb = import_openvdb()
    run = make_synthetic_run(str(tmp_path / "run"), (0, -9.81, 0), 0, frames=1)
    with open(os.path.join(run, "run.json")) as fh:
        m = json.load(fh)
    T = np.full((8, 8, 8), 293.15, dtype=np.float32)
    T[3:5, 4:6, 3:5] = 1200.0
    results = []
    for k, background in enumerate((0.0, 293.15)):
        g = vdb.FloatGrid(background)
        hot = np.zeros((2, 2, 2), dtype=np.float32) + 1200.0
        g.copyFromArray(hot, ijk=(3, 4, 3))  # only the hot voxels are active
        g.name = "temperature"
        path = os.path.join(run, f"bg{k}.vdb")
        vdb.write(path, grids=[g])
        results.append(frame_grids(run, m, {"files": {"vdb": f"bg{k}.vdb"}})["temperature"])
    for r in results:
        assert np.allclose(r, T)


def test_compare_side_by_side(tmp_path, capsys):
    """--compare: pairs twice as wide, one camera, halves that differ when the runs differ, frames
    paired by time, an MP4; a bad --compare directory is a one-line error naming it (exit 2)."""
    from sim.render import pair_frames

    a, _ = _bent_stick_run(str(tmp_path / "a"), name="bend")
    b, _ = _bent_stick_run(str(tmp_path / "b"), name="no_bend", bend_deg=0.0)
    out = str(tmp_path / "cmp")
    assert cli_main(["render", a, "--compare", b, "--out", out, "--size", f"{W},{H}"]) == 0
    assert out in capsys.readouterr().out
    assert sorted(os.listdir(out)) == ["bend_vs_no_bend.mp4", "bend_vs_no_bend_0001.png", "bend_vs_no_bend_0002.png"]
    first, last = (_imread(os.path.join(out, f"bend_vs_no_bend_000{k}.png")) for k in (1, 2))
    assert last.shape == (H, 2 * W, 3)
    diff = lambda img: np.abs(img[:, :W].astype(int) - img[:, W:].astype(int)).max(axis=-1)  # noqa: E731
    assert (diff(last)[25:, 2 : int(0.8 * W)] > 30).sum() > 40  # bent against straight
    # frame 1 is straight in both runs: the same picture but for the labels at the top
    assert (diff(first)[25:, 2 : int(0.8 * W)] > 30).sum() < 5  # (columns 0, 1: the separator)
    # pairing by time: B's frames at other times are not paired
    fa = [{"index": 1, "time": 0.1}, {"index": 2, "time": 0.2}, {"index": 3, "time": 0.3}]
    fb = [{"index": 7, "time": 0.19}, {"index": 8, "time": 0.29}, {"index": 9, "time": 0.39}]
    assert [(x["index"], y["index"]) for x, y in pair_frames(fa, fb)] == [(2, 7), (3, 8)]
    missing = str(tmp_path / "missing_run")
    assert cli_main(["render", a, "--compare", missing, "--out", out]) == 2
    err = capsys.readouterr().err
    assert missing in err and len(err.strip().splitlines()) == 1


def test_fire_is_the_flame_in_a_burning_run_and_the_hot_air_otherwise():
    """A run that burns fuel draws its fire from ambient + 700 K (the plume above a flame, cooling from
    ~ 1000 K, does not glow); a run of hot air alone draws it from ambient + 250 K. Between the two
    thresholds gas is drawn only in the hot-air run."""
    from sim.render import FIRE_CLEAR_RISE, FLAME_CLEAR_RISE, fire_clear_rise, fire_opacity

    hot_air = {"frames": [{"fluid": {"fuel_total": 0.0, "fuel_injected_total": None}}]}
    burning = {"frames": [{"fluid": {"fuel_total": 0.0}}, {"fluid": {"fuel_total": 2e-9, "fuel_injected_total": 0.0}}]}
    lit = {"frames": [{"fluid": {"fuel_total": 0.0, "fuel_injected_total": 1e-7}}]}
    assert fire_clear_rise(hot_air) == FIRE_CLEAR_RISE == 250.0
    assert fire_clear_rise(burning) == fire_clear_rise(lit) == FLAME_CLEAR_RISE == 700.0
    plume = 293.15 + 600.0  # 900 K: the plume above a match, a few cm up
    assert fire_opacity(plume, 293.15, fire_clear_rise(hot_air)) > 0.1
    assert fire_opacity(plume, 293.15, fire_clear_rise(burning)) == 0.0
    assert fire_opacity(1700.0, 293.15, FLAME_CLEAR_RISE) > 0.4


def test_view_box_frames_the_gas_the_render_draws(monkeypatch):
    """The camera's hot-gas box holds what is drawn: in a burning run a flame (1700 K, 2 cells) under a
    plume column at 900 K (a rise of 607 K, clear there) gives the flame's cells alone; in a hot-air
    run the same grid gives flame and plume (drawn from a rise of 250 K). A frame with neither has no box.

    Catches: a view box taken at the old fixed 300 K rise (it frames an undrawn plume 4 cm tall)."""
    import sim.render as R

    shape = (8, 12, 8)
    T = np.full(shape, 293.15, dtype=np.float32)
    T[3:5, 1:3, 3:5] = 1700.0  # the flame
    T[3:5, 3:11, 3:5] = 900.0  # its plume
    grids = {"temperature": T, "flame": np.zeros(shape, dtype=np.float32)}
    monkeypatch.setattr(R, "frame_grids", lambda run_dir, manifest, frame, names=(): grids)
    grid = {"shape": list(shape), "dx": 0.005, "origin": [0.0, 0.0, 0.0]}
    common = {"grid": grid, "scene": {"domain": {"ambient_temperature": 293.15}}}
    burning = dict(common, frames=[{"fluid": {"fuel_total": 1e-9}}])
    hot_air = dict(common, frames=[{"fluid": {"fuel_total": 0.0}}])
    assert R.ambient_temperature(burning) == pytest.approx(293.15)
    lo, hi = R.hot_gas_box("run", burning, {})
    np.testing.assert_allclose(lo, [0.015, 0.005, 0.015])
    np.testing.assert_allclose(hi, [0.025, 0.015, 0.025])
    lo, hi = R.hot_gas_box("run", hot_air, {})
    np.testing.assert_allclose(lo, [0.015, 0.005, 0.015])
    np.testing.assert_allclose(hi, [0.025, 0.055, 0.025])
    grids["temperature"] = np.full(shape, 293.15, dtype=np.float32)
    assert R.hot_gas_box("run", burning, {}) is None
