"""firesim blender: a real (tiny) match run built into a Blender 4.5 scene with the bpy module and
rendered with Cycles on the CPU, checked in the pictures and in the scene.

Blender runs in subprocesses (``firesim blender``, ``scripts/blender_setup.py`` and a probe that
opens the saved .blend), so the test process never imports bpy; the Blender tests are skipped only
where bpy cannot be imported (``pip install -e .[blender]``, which ``make setup`` does).
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from sim.scene import load_scene

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENE = os.path.join(ROOT, "scenes", "match_bend.toml")
W, H, SAMPLES = 160, 100, 8
TIMEOUT = 300  # s, a Blender subprocess on a busy 2-core machine


def _bpy_importable():
    try:
        r = subprocess.run([sys.executable, "-c", "import bpy"], capture_output=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as e:
        return False, str(e)
    lines = r.stderr.decode("utf-8", "replace").strip().splitlines()
    return r.returncode == 0, lines[-1] if lines else f"exit code {r.returncode}"


HAVE_BPY, WHY = _bpy_importable()
needs_bpy = pytest.mark.skipif(not HAVE_BPY, reason=f"bpy is not importable ({WHY}): pip install -e .[blender]")


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("WARP_CACHE_PATH", os.path.expanduser("~/.cache/firesim/warp"))
    return env


def _python(*args):
    r = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=TIMEOUT, cwd=ROOT,
                       env=_env())
    return r


def _imread(path):
    import matplotlib.image as mpimg

    img = mpimg.imread(path)[..., :3].astype(float)
    return img / 255.0 if img.max() > 1.0 else img


def _luminance(img):
    return img @ np.array([0.2126, 0.7152, 0.0722])


# -- the run -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def match_run(tmp_path_factory):
    """The match scene at 16 cells across, 4 frames, files every 2nd frame (2 and 4)."""
    from sim.runner import Runner

    out = str(tmp_path_factory.mktemp("blender") / "run")
    scene = load_scene(SCENE, ["domain.resolution=16", "time.frames=4", "output.every=2", "device=\"cpu\""])
    Runner(scene, out).run()
    with open(os.path.join(out, "run.json")) as fh:
        manifest = json.load(fh)
    assert [f["index"] for f in manifest["frames"] if f["files"].get("vdb")] == [2, 4]
    return out, manifest


PROBE = r'''
import json, sys
import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector
blend, out_png, lighter = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
bpy.ops.wm.open_mainfile(filepath=blend)
sc = bpy.context.scene
gas = bpy.data.objects["firesim_gas"]
facts = {"frame_range": [sc.frame_start, sc.frame_end], "fps": sc.render.fps / sc.render.fps_base,
         "engine": sc.render.engine, "device": sc.cycles.device, "samples": sc.cycles.samples,
         "size": [sc.render.resolution_x, sc.render.resolution_y],
         "velocity": [gas.data.velocity_grid, gas.data.velocity_unit, gas.data.velocity_scale],
         "frame_file": {}, "visible": {}, "materials": {}}
for f in range(sc.frame_start, sc.frame_end + 1):
    sc.frame_set(f)
    ev = gas.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    facts["frame_file"][f] = ev.grids.frame_filepath
    facts["visible"][f] = sorted(o.name for o in bpy.data.objects if o.type == "MESH" and not o.hide_render)
sc.frame_set(sc.frame_start + 1, subframe=0.5)  # between frames, as motion blur samples: still the held file
facts["frame_file"]["sub"] = gas.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.grids.frame_filepath
for m in bpy.data.materials:
    nodes = m.node_tree.nodes
    outs = [n for n in nodes if n.type == "OUTPUT_MATERIAL"]
    facts["materials"][m.name] = {
        "users": [o.name for o in bpy.data.objects if o.data is not None and hasattr(o.data, "materials")
                  and m.name in [x.name for x in o.data.materials if x]],
        "output_links": {i.name: [l.from_node.bl_idname for l in i.links] for o in outs for i in o.inputs if i.is_linked},
        "attributes": sorted(n.attribute_name for n in nodes if n.bl_idname == "ShaderNodeAttribute")}
cam = sc.camera
facts["camera_forward"] = list((cam.matrix_world.to_3x3() @ Vector((0, 0, -1))).normalized())
# the frame shown: the solid's vertices on the picture, then the picture without the solid
f = sc.frame_end
sc.frame_set(f)
pix = []
for o in bpy.data.objects:
    if o.type == "MESH" and not o.hide_render:
        for v in o.data.vertices:
            p = world_to_camera_view(sc, cam, o.matrix_world @ v.co)
            pix.append([p.x * sc.render.resolution_x, (1 - p.y) * sc.render.resolution_y, p.z])
        o.animation_data_clear()  # its keyframed visibility would show it again at render time
        o.hide_render = True
facts["solid_pixels"] = pix
root = bpy.data.objects["firesim_root"]
head = world_to_camera_view(sc, cam, root.matrix_world @ Vector(lighter))
facts["lighter_pixel"] = [head.x * sc.render.resolution_x, (1 - head.y) * sc.render.resolution_y]
sc.render.filepath = out_png
bpy.ops.render.render(write_still=True)
print("PROBE" + json.dumps(facts))
'''


@pytest.fixture(scope="module")
def blender_run(match_run, tmp_path_factory):
    """``firesim blender`` renders frames 2 and 4 and saves the .blend; the probe opens it and
    renders frame 4 without the solid. Returns (run dir, the CLI's stdout, the probe's facts, the
    PNG without the solid)."""
    out, manifest = match_run
    blend = os.path.join(out, "blender", "match_bend.blend")
    r = _python("-m", "sim.cli", "blender", out, "--render", "2,4", "--size", f"{W},{H}", "--samples",
                str(SAMPLES), "--blend", blend)
    assert r.returncode == 0, r.stderr
    probe = str(tmp_path_factory.mktemp("probe") / "probe.py")
    with open(probe, "w") as fh:
        fh.write(PROBE)
    no_solid = os.path.join(os.path.dirname(probe), "no_solid.png")
    lighter = manifest["scene"]["ignition"]["lighter"]["center"]  # [m], the match head it lights
    p = _python(probe, blend, no_solid, json.dumps(lighter))
    assert p.returncode == 0, p.stderr[-3000:]
    line = next(x for x in p.stdout.splitlines() if x.startswith("PROBE"))
    return out, r.stdout, json.loads(line[len("PROBE"):]), no_solid


@needs_bpy
def test_cli_renders_the_frames_and_saves_the_blend(blender_run):
    out, stdout, facts, _ = blender_run
    for f in (2, 4):
        png = os.path.join(out, "blender", f"match_bend_{f:04d}.png")
        assert png in stdout
        assert _imread(png).shape == (H, W, 3)
    assert os.path.isfile(os.path.join(out, "blender", "match_bend.blend"))
    assert "Fra:" not in stdout  # Blender's own progress lines are kept off the terminal
    assert facts["frame_range"] == [2, 4] and facts["fps"] == pytest.approx(30.0)
    assert facts["engine"] == "CYCLES" and facts["device"] == "CPU"
    assert facts["samples"] == SAMPLES and facts["size"] == [W, H]


@needs_bpy
def test_the_vdb_sequence_animates_with_files_every_second_frame(blender_run):
    _, _, facts, _ = blender_run
    files = {k: os.path.basename(v) for k, v in facts["frame_file"].items()}
    # each frame loads the last file written at or before it: 2, 2, 4, and so does frame 3.5
    assert files == {"2": "match_bend_0002.vdb", "3": "match_bend_0002.vdb", "4": "match_bend_0004.vdb",
                     "sub": "match_bend_0002.vdb"}
    visible = {int(k): v for k, v in facts["visible"].items()}
    assert visible == {2: ["firesim_match_0002"], 3: ["firesim_match_0002"], 4: ["firesim_match_0004"]}


@needs_bpy
def test_velocity_is_per_second_and_materials_are_connected(blender_run):
    _, _, facts, _ = blender_run
    assert facts["velocity"] == ["velocity", "SECOND", 1.0]
    solid = facts["materials"]["firesim_solid"]
    assert solid["output_links"] == {"Surface": ["ShaderNodeBsdfPrincipled"]}
    assert set(solid["users"]) == {"firesim_match_0002", "firesim_match_0004"}
    assert solid["attributes"] == ["char", "temperature"]
    fire = facts["materials"]["firesim_fire"]
    assert fire["output_links"] == {"Volume": ["ShaderNodeVolumePrincipled"]} and fire["users"] == ["firesim_gas"]
    assert fire["attributes"] == ["flame", "temperature"]
    assert abs(facts["camera_forward"][2]) < 0.3  # a side view: across gravity, which is Blender's -Z


@needs_bpy
def test_the_solid_shows_against_the_background(blender_run):
    out, _, facts, no_solid = blender_run
    with_solid = _imread(os.path.join(out, "blender", "match_bend_0004.png"))
    without = _imread(no_solid)
    px = np.array(facts["solid_pixels"])
    assert np.all(px[:, 2] > 0)  # in front of the camera
    inside = (px[:, 0] >= 0) & (px[:, 0] < W) & (px[:, 1] >= 0) & (px[:, 1] < H)
    assert inside.mean() > 0.99  # the camera frames the whole solid
    mask = np.zeros((H, W), bool)
    mask[px[inside, 1].astype(int), px[inside, 0].astype(int)] = True
    diff = np.abs(with_solid - without).max(axis=-1)
    assert mask.sum() > 50
    assert np.median(diff[mask]) > 0.1  # the wood differs from what is behind it
    far = np.ones((H, W), bool)
    far[: H // 5], far[:, : W // 10], far[:, -W // 10:] = False, False, False
    assert np.median(diff[~mask]) < 0.02  # and nothing else changes much
    wood = with_solid[mask]
    assert np.median(wood[:, 0]) > np.median(wood[:, 2])  # tan: more red than blue


@needs_bpy
def test_the_flame_is_bright_and_warm(blender_run):
    _, _, facts, no_solid = blender_run
    img = _imread(no_solid)
    lum = _luminance(img)
    border = np.concatenate([lum[0], lum[-1], lum[:, 0], lum[:, -1]])
    background = np.median(border)
    flame = lum > background + 0.25
    assert flame.sum() >= 30, (background, lum.max())
    assert lum.max() > 0.6
    rgb = img[flame]
    assert rgb[:, 0].mean() > rgb[:, 2].mean() + 0.15  # warm: red well above blue
    ys, xs = np.nonzero(flame)
    hx, hy = facts["lighter_pixel"]
    assert abs(xs.mean() - hx) < 0.15 * W  # over the match head, where the lighter lights it
    assert ys.mean() < hy + 3  # and rising from it (image rows grow downward)


@needs_bpy
def test_two_frames_of_the_sequence_differ(blender_run):
    out, _, _, _ = blender_run
    a = _imread(os.path.join(out, "blender", "match_bend_0002.png"))
    b = _imread(os.path.join(out, "blender", "match_bend_0004.png"))
    diff = np.abs(a - b).max(axis=-1)
    assert (diff > 0.05).sum() >= 20


@needs_bpy
def test_blender_application_script_builds_the_same_scene(match_run, tmp_path):
    out, _ = match_run
    blend = str(tmp_path / "app.blend")
    r = _python(os.path.join(ROOT, "scripts", "blender_setup.py"), "--", out, "--blend", blend, "--samples", "4")
    assert r.returncode == 0, r.stderr[-3000:]
    assert os.path.isfile(blend) and "match_bend: frames 2..4" in r.stdout
    bad = _python(os.path.join(ROOT, "scripts", "blender_setup.py"), "--", str(tmp_path / "nothing"))
    assert bad.returncode == 2 and "no such run directory" in bad.stderr


# -- without Blender -----------------------------------------------------------------------------
def test_without_bpy_one_line_and_exit_2(match_run, monkeypatch, capsys):
    from sim.cli import main

    out, _ = match_run
    monkeypatch.setitem(sys.modules, "bpy", None)  # import bpy raises ImportError
    assert main(["blender", out, "--render", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install -e .[blender]" in err[0]


def test_plan_frames_offsets_and_camera(match_run):
    from sim.blender import plan

    out, manifest = match_run
    assert plan.shown_index([2, 4, 6], 1) is None and plan.shown_index([2, 4, 6], 5) == 4
    assert plan.sequence_offsets([6, 12, 13], 6, 13) == {6: 0, 7: -1, 8: -2, 9: -3, 10: -4, 11: -5, 12: 0, 13: 0}
    assert plan.parse_frames("2-4,2", 2, 4) == [2, 3, 4] and plan.parse_frames("all", 2, 4) == [2, 3, 4]
    for bad in ("1", "3-2", "x", "2-9"):
        with pytest.raises(ValueError):
            plan.parse_frames(bad, 2, 4)
    vdb, meshes = plan.frame_files(out, manifest)
    lo, hi = plan.solids_box(meshes)
    assert hi[0] - lo[0] == pytest.approx(0.045, rel=0.05)  # the 45 mm match along x
    cam = plan.camera(manifest, (lo, hi), W / H)
    assert cam["axis"] == 2  # across gravity (-y) and facing the stick's broad side: along z
    assert abs(np.dot(cam["forward"], [0, 1, 0])) < 0.3
    s = plan.strengths(manifest, vdb, cam["axis"])
    assert s["source"] == "2 VDB files" and s["emission"] > 0 and s["smoke"] > 0
    assert s["t_ref"] == pytest.approx(max(f["fluid"]["max_temperature"] for f in manifest["frames"]))


def test_render_folder_is_the_runs_and_force_knows_it(match_run, tmp_path):
    from sim.blender import render_dir
    from sim.blender.plan import RunDirError
    from sim.runner import owned

    out, manifest = match_run
    assert render_dir(out) == os.path.join(os.path.realpath(out), "blender")
    test = owned(manifest)
    assert test("blender/match_bend_0002.png") and test("blender/match_bend.blend")
    assert not test("blender/mine.png")
    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "run.json").write_text(json.dumps(manifest))
    os.symlink(str(tmp_path), str(fake / "blender"))
    with pytest.raises(RunDirError):
        render_dir(str(fake))
