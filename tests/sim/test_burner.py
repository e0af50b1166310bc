"""[burner.NAME] in a scene: mistakes named by key; a running burner injects exactly
heat_release_rate / heat_of_combustion per second inside its window, perpendicular to gravity
whichever way it points, the same from captured graphs as directly; and the flame height tool
(python -m sim.bench.plume) runs and compares with Heskestad's correlation."""
import json
import os

import numpy as np
import pytest

from sim import Simulation, load_scene
from sim.scene import BURNER_SHAPES, scene_from_dict
from sim.schema import SceneError

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BURNER = os.path.join(ROOT, "scenes", "burner.toml")


def scene(**burner):
    b = {"shape": "disc", "center": [0.0, 0.0, 0.0], "diameter": 0.02, "heat_release_rate": 500.0}
    b.update(burner)
    b = {k: v for k, v in b.items() if v is not None}
    return {"domain": {"size": [0.08, 0.08, 0.08], "origin": [-0.04, 0.0, -0.04], "resolution": 8,
                       "boundary": {f: "wall" for f in ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")}},
            "time": {"fps": 30, "min_substeps": 2, "max_substeps": 2}, "burner": {"main": b}}


@pytest.mark.parametrize("burner, key, words", [
    ({"heat_release_rate": -5.0}, "burner.main.heat_release_rate", "value -5.0 is out of range: allowed > 0.0 [W]"),
    ({"shape": "cone"}, "burner.main.shape", "'cone' is not one of 'disc', 'box'"),
    ({"diameter": None}, "burner.main.diameter", "a disc burner needs a diameter"),
    ({"size": [0.01, 0.01, 0.01]}, "burner.main.size", "is for box burners"),
    ({"shape": "box", "diameter": None}, "burner.main.size", "a box burner needs its size"),
    ({"center": [0.0, -0.001, 0.0]}, "burner.main.center", "reaches outside the domain"),
    ({"diameter": 0.1}, "burner.main.center", "reaches outside the domain"),
    ({"pilot_temperature": 500.0}, "burner.main.pilot_temperature", "must exceed fluid.ignition_temperature"),
    ({"start": 2.0, "end": 1.0}, "burner.main.end", "before start"),
    ({"thickness": -0.01}, "burner.main.thickness", "out of range"),
])
def test_bad_burner_input_names_the_key(burner, key, words):
    with pytest.raises(SceneError) as e:
        scene_from_dict(scene(**burner))
    assert f"{key}: " in str(e.value) and words in str(e.value), str(e.value)


def test_a_disc_needs_gravity_and_its_fuel_a_heat_of_combustion():
    data = scene()
    data["domain"]["gravity"] = [0.0, 0.0, 0.0]
    with pytest.raises(SceneError, match="burner.main.shape: .*gravity is zero"):
        scene_from_dict(data)
    data = scene()
    data["fluid"] = {"heat_of_combustion": 0.0}
    with pytest.raises(SceneError, match="burner.main.heat_release_rate: .*heat_of_combustion"):
        scene_from_dict(data)


def test_the_scene_shapes_are_the_fluids():
    from fluid.sources import BURNER_SHAPES as FLUID_SHAPES

    assert BURNER_SHAPES == FLUID_SHAPES


def test_the_burner_injects_q_over_dh_per_second_in_its_window():
    """Walls all round, no burning: the fuel in the domain is Q / dH times the time the burner was
    on, to round-off, while its pilot heats the gas and stirs it."""
    data = scene(start=0.03, end=0.09)  # on for the substeps that begin at 1/30, 1/20, 1/15, 1/12 s
    data["fluid"] = {"burn_rate": 0.0}
    sim = Simulation(scene_from_dict(data))
    q_over_dh = 500.0 / sim.scene.fluid.heat_of_combustion
    fuel = [sim.advance_frame()["fluid"]["fuel_total"] for _ in range(4)]
    assert fuel[0] == 0.0
    assert fuel[-1] == pytest.approx(q_over_dh * 4 / 60, rel=1e-5)
    assert fuel[-2] == pytest.approx(fuel[-1], rel=1e-5)  # nothing after the window
    assert sim.fields()["velocity"].max() > 0.0  # the pilot's heat moved the gas
    assert sim.burners["main"].pilot_heat.numpy()[0] > 0.0


def test_a_disc_under_gravity_along_x_lies_in_the_y_z_plane_on_the_x_max_wall():
    data = scene(center=[0.04, 0.04, 0.0], diameter=0.06)
    data["domain"]["gravity"] = [9.81, 0.0, 0.0]
    sim = Simulation(scene_from_dict(data))
    b = sim.burners["main"]
    w = b.weights.numpy()
    nx = sim.grid.shape[0]
    assert w.shape[0] == 1 and b.lo[0] == nx - 1  # one layer, against the wall that gravity points to
    assert w.shape[1] == w.shape[2] == 6  # 6 cells of 1 cm across, both ways
    assert np.allclose(w[0], w[0].T, atol=1e-6)  # round
    assert float(w.astype(np.float64).sum()) == pytest.approx(1.0, abs=1e-6)


def test_captured_burner_substeps_equal_direct_ones():
    """The burner's window opens and closes between replays of the captured substep (its gates
    are set on the host clock, outside the graph): the fields equal a direct run's."""
    data = scene(start=0.02, end=0.07, pilot=0.04)
    data["domain"]["boundary"]["y_max"] = "open"
    fields = []
    for capture in (False, True):
        sim = Simulation(scene_from_dict(data), capture=capture)
        for _ in range(4):
            sim.advance_frame()
        fields.append(sim.fields())
        assert sim.capture == capture
    for k in fields[0]:
        assert np.array_equal(fields[0][k], fields[1][k]), k
    assert fields[0]["fuel"].sum() > 0.0


def test_the_burner_scene_is_valid_and_its_stage_is_named_for_the_benchmark():
    from sim.bench.run import STAGE_OF

    s = load_scene(BURNER)
    assert s.burner["main"].shape == "disc" and s.domain.boundary.y_min == "wall"
    sim = Simulation(load_scene(BURNER, ["domain.resolution=12"]))
    names = [name for name in sim.iter_substep(0.01)]
    assert "burners" in names and all(n in STAGE_OF for n in names)


def test_the_flame_height_tool_dry_run(tmp_path):
    from sim.bench import plume

    out = tmp_path / "flame.json"
    assert plume.main(["--dry-run", "--hrr", "1000", "--json", str(out), "--plot", str(tmp_path / "f.png")]) == 0
    r = json.load(open(out))
    run = r["runs"][0]
    assert r["device"] == "cpu" and run["Q_W"] == 1000.0
    assert run["L_heskestad_m"] == pytest.approx(0.235 * 1.0 ** 0.4 - 1.02 * 0.03)
    assert 0.0 < run["L99_m"] < 0.48 and run["L95_m"] <= run["L99_m"]
    assert 0.5 < run["efficiency"] < 1.5  # the fuel burns (inside the domain), most of it
    assert os.path.getsize(tmp_path / "f.png") > 0


def test_flame_height_function_interpolates_like_fds():
    from sim.bench.plume import flame_height, heskestad

    assert flame_height([1.0, 1.0, 0.0], 0.1, 0.5) == pytest.approx(0.1)
    assert flame_height([1.0, 1.0, 0.0], 0.1, 0.99) == pytest.approx(0.1 + 0.98 * 0.1)
    assert heskestad(1000.0, 0.0) == pytest.approx(0.235)


def test_flame_height_against_heskestad_at_1_kw():
    """The burner scene at 1 kW on its coarse CPU grid (1.5 cm cells, D*/dx = 4): the mean flame
    height (99 % of the heat release) within 25 % of Heskestad's with the combustion calibrated
    for that grid (docs/validation.md: burn_rate 100 1/s, vorticity confinement 10 1/s)."""
    from sim.bench.plume import measure

    calibrated = ["fluid.burn_rate=100.0", "fluid.vorticity_confinement=10.0"]
    r = measure(BURNER, 1000.0, "cpu", calibrated, res=32, total=2.5, average=1.25, log=lambda m: None)
    assert r["efficiency"] == pytest.approx(1.0, abs=0.1)
    assert 0.75 < r["ratio"] < 1.25, r
