"""Bad scene input: a clear message on stderr naming file, line and key; exit code 2; no traceback."""
import os
import textwrap

import pytest

from sim.cli import main
from sim.scene import load_scene
from sim.schema import SceneError

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PLUME = os.path.join(ROOT, "scenes", "plume.toml")


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return str(p)


def run_cli(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_validate_accepts_the_plume(capsys):
    code, out, err = run_cli(["validate", PLUME], capsys)
    assert code == 0, err
    assert "valid" in out and "16x32x16" in out


def test_toml_syntax_error_names_line_and_column(tmp_path, capsys):
    p = write(tmp_path, """
        [domain]
        resolution = = 16
    """)
    code, out, err = run_cli(["validate", p], capsys)
    assert code == 2 and out == ""
    assert "TOML syntax error" in err and "(at line 3, column 14)" in err
    assert "Traceback" not in err


def test_unknown_key_names_path_line_and_suggestion(tmp_path, capsys):
    p = write(tmp_path, """
        [domain]
        resolution = 16
        gravty = [0, -9.81, 0]
    """)
    code, _, err = run_cli(["validate", p], capsys)
    assert code == 2
    assert f"{p}:4: domain.gravty: unknown key 'gravty'; did you mean 'domain.gravity'?" in err


def test_wrong_type_and_range_name_key_value_and_allowed(tmp_path, capsys):
    p = write(tmp_path, """
        [time]
        cfl = "fast"
    """)
    code, _, err = run_cli(["validate", p], capsys)
    assert code == 2 and f"{p}:3: time.cfl: expected a number, got the string 'fast'" in err
    p = write(tmp_path, """
        [time]
        cfl = -0.5
    """)
    code, _, err = run_cli(["validate", p], capsys)
    assert code == 2 and "time.cfl: value -0.5 is out of range: allowed > 0.0" in err


def test_resolution_below_minimum_is_refused(capsys):
    code, _, err = run_cli(["validate", PLUME, "--set", "domain.resolution=2"], capsys)
    assert code == 2 and "domain.resolution: value 2 is out of range: allowed >= 8" in err


def test_override_is_validated_like_the_file(capsys):
    code, out, _ = run_cli(["validate", PLUME, "--set", "domain.resolution=24", "--set", "time.cfl=0.8"], capsys)
    assert code == 0 and "12x24x12" in out
    code, _, err = run_cli(["validate", PLUME, "--set", "time.cfll=0.8"], capsys)
    assert code == 2 and "unknown key 'cfll'; did you mean 'time.cfl'?" in err
    code, _, err = run_cli(["validate", PLUME, "--set", "nonsense"], capsys)
    assert code == 2 and "expected key.path=value" in err


def test_overrides_apply():
    s = load_scene(PLUME, ["domain.resolution=24", "time.cfl=0.8", "domain.gravity=[0,0,-9.81]"])
    assert s.domain.resolution == 24 and s.time.cfl == 0.8 and s.domain.gravity == (0.0, 0.0, -9.81)


def test_missing_mesh_file_names_the_path(tmp_path, capsys):
    p = write(tmp_path, """
        [solids.bunny.shape]
        kind = "mesh"
        path = "meshes/bunny.obj"
    """)
    code, _, err = run_cli(["validate", p], capsys)
    assert code == 2
    assert "mesh file not found" in err and os.path.join(str(tmp_path), "meshes", "bunny.obj") in err
    assert "solids.bunny.shape.path" in err


def test_missing_scene_file(capsys):
    code, _, err = run_cli(["validate", "/nonexistent/scene.toml"], capsys)
    assert code == 2 and "scene file not found: /nonexistent/scene.toml" in err


def test_ignition_window_and_substep_bounds_checked(tmp_path):
    p = write(tmp_path, """
        [ignition.a]
        start = 2.0
        end = 1.0
    """)
    with pytest.raises(SceneError, match=r"ignition.a.end: end \(1.0\) is before start \(2.0\)"):
        load_scene(p)
    p = write(tmp_path, """
        [time]
        min_substeps = 5
        max_substeps = 2
    """)
    with pytest.raises(SceneError, match=r"time.max_substeps: max_substeps \(2\) is below min_substeps"):
        load_scene(p)


def test_unknown_solid_key_names_full_path(tmp_path):
    p = write(tmp_path, """
        [solids.match.material]
        densty = 450.0
    """)
    with pytest.raises(SceneError) as e:
        load_scene(p)
    assert "solids.match.material.densty" in str(e.value) and "did you mean 'solids.match.material.density'" in str(e.value)
    assert f"{p}:3:" in str(e.value)


def test_docs_scenes_md_is_current():
    assert main(["docs", "--check", os.path.join(ROOT, "docs", "scenes.md")]) == 0


def test_open_or_empty_mesh_is_refused_naming_the_path(tmp_path, capsys):
    import pyvista as pv

    cube = pv.Cube().triangulate()
    open_box = cube.remove_cells([0, 1])  # two triangles of one face gone: open boundary edges
    open_box.save(str(tmp_path / "open.stl"))
    (tmp_path / "empty.obj").write_text("")
    for name, words in (("open.stl", "not closed"), ("empty.obj", "empty")):
        p = write(tmp_path, f"""
            [solids.thing.shape]
            kind = "mesh"
            path = "{name}"
        """, name=f"{name}.toml")
        code, out, err = run_cli(["validate", p], capsys)
        assert code == 2 and out == "", err
        assert words in err and str(tmp_path / name) in err and "solids.thing.shape.path" in err
        assert "Traceback" not in err
        before = sorted(os.listdir(tmp_path))
        code, _, err = run_cli(["run", p, "--out", str(tmp_path / "never")], capsys)
        assert code == 2 and words in err and sorted(os.listdir(tmp_path)) == before


def test_cuda_device_without_a_gpu_is_a_clear_error(tmp_path, capsys):
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("a CUDA device exists here")
    out = tmp_path / "run"
    code, _, err = run_cli(["run", PLUME, "--device", "cuda", "--out", str(out)], capsys)
    assert code == 2 and "no CUDA device is available here (use --device cpu)" in err
    assert not out.exists()
    code, _, err = run_cli(["validate", PLUME, "--set", 'device="gpu"'], capsys)
    assert code == 2 and "device 'gpu' is not cpu, cuda or cuda:N" in err


FREE_MATCH = """
    [domain]
    size = [0.06, 0.06, 0.03]
    origin = [-0.0075, -0.03, -0.015]
    resolution = 16
    gravity = {gravity}
    [rigid]
    ground_height = {ground}
    [solids.m.shape]
    kind = "match"
    length = 0.045
    head_radius = 0.0
    [solids.m.pose]
    kind = "{kind}"
    position = [0.0, {y}, 0.0]
    {extra}
"""


def free_match(tmp_path, gravity="[0.0, -9.81, 0.0]", ground="-0.02", kind="free", y="0.0", extra=""):
    return write(tmp_path, FREE_MATCH.format(gravity=gravity, ground=ground, kind=kind, y=y, extra=extra))


def test_free_match_validates(tmp_path, capsys):
    code, out, err = run_cli(["validate", free_match(tmp_path)], capsys)
    assert code == 0, err


def test_ground_without_gravity_is_refused_naming_the_key(tmp_path, capsys):
    p = free_match(tmp_path, gravity="[0.0, 0.0, 0.0]")
    code, out, err = run_cli(["validate", p], capsys)
    assert code == 2 and out == ""
    assert "s.toml:8: rigid.ground_height" in err and "domain.gravity is zero" in err


def test_free_solid_below_the_ground_is_refused(tmp_path, capsys):
    # the 2 mm stick centred at y = -0.0205 reaches down to -0.0215, 1.5 mm below the ground at -0.02
    p = free_match(tmp_path, y="-0.0205")
    code, out, err = run_cli(["validate", p], capsys)
    assert code == 2 and out == ""
    assert "solids.m.pose.position" in err and "below the ground plane" in err and "0.0015 m" in err


def test_initial_velocity_is_only_for_free_poses(tmp_path, capsys):
    p = free_match(tmp_path, kind="fixed", extra="velocity = [0.0, 1.0, 0.0]")
    code, out, err = run_cli(["validate", p], capsys)
    assert code == 2 and out == ""
    assert "solids.m.pose" in err and "an initial velocity is for kind = free" in err
