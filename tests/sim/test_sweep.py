"""``firesim sweep`` on Dask distributed: a 2x2 wedge of a burning match on a LocalCluster, validation
before anything runs, a failing variant, a worker killed mid-run, and re-running a sweep."""
import json
import os
import shutil
import signal
import threading
import time

import pytest
import warp as wp

pytest.importorskip("distributed")

from sim.cli import main  # noqa: E402
from sim.runner import Runner  # noqa: E402
from sim.sweep import plan, split_values  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PLUME = os.path.join(ROOT, "scenes", "plume.toml")
PLUME_TINY = ["--set", "domain.resolution=12", "--set", "time.max_substeps=2", "--set", "output.vdb=false"]

# A 4 cm match stick held at its tail, its free end in a hot box of gas, on a 12-cell grid. The
# wood decomposes from 350 K here so that it loses mass within the 15 frames (0.5 s) of the test.
MATCH = """
[domain]
size = [0.06, 0.06, 0.03]
resolution = 12
gravity = [0.0, -9.81, 0.0]

[time]
fps = 30
frames = 15
max_substeps = 2

[ffd]
segments = 6
anchor = "tail"
temperature_threshold = 300.0

[solids.match]
shape.kind = "match"
shape.length = 0.04
shape.head_radius = 0.0
cell_size = 0.001
pose.kind = "held"
pose.position = [0.01, 0.02, 0.015]
material.heat_transfer_coefficient = 200.0
material.pyrolysis_temperature = 350.0
material.ignition_temperature = 380.0

[ignition.flame]
center = [0.045, 0.015, 0.015]
size = [0.01, 0.01, 0.01]
temperature = 1000.0
start = 0.0
end = 10.0

[output]
vdb = false
mesh_format = []
"""


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    """Worker kernel caches in a fresh directory (seeded from the main cache), and the main cache
    warmed in this process so the workers find every module compiled."""
    root = tmp_path_factory.mktemp("sweep")
    scene = root / "match.toml"
    scene.write_text(MATCH)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FIRESIM_WORKER_CACHE", str(root / "worker-caches"))
        from sim.scene import load_scene
        from sim.simulation import Simulation

        Simulation(load_scene(str(scene))).advance_frame()
        main_modules = {p for p in os.listdir(wp.config.kernel_cache_dir) if p.startswith("wp_")}
        yield {"root": root, "scene": str(scene), "caches": root / "worker-caches", "main_modules": main_modules}


@pytest.fixture(scope="module")
def cluster(env):
    """A two-worker cluster of our own (for --scheduler): the tests can see and kill its workers."""
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, memory_limit=0)
    client = Client(c)
    yield c, client
    client.close()
    c.close()


def sweep_json(out):
    with open(os.path.join(out, "sweep.json")) as fh:
        return json.load(fh)


def run_json(path):
    with open(os.path.join(path, "run.json")) as fh:
        return json.load(fh)


@pytest.fixture(scope="module")
def wedge(env):
    out = env["root"] / "wedge"
    rc = main(["sweep", env["scene"], "--param", "ffd.alpha=1e-4,1e-2", "--param",
               "ignition.flame.temperature=1000,1300", "--out", str(out), "--workers", "2"])
    return rc, out


def test_2x2_wedge_on_a_local_cluster_bends_more_with_larger_alpha(wedge, env):
    rc, out = wedge
    assert rc == 0
    s = sweep_json(out)
    assert s["params"] == {"ffd.alpha": [1e-4, 1e-2], "ignition.flame.temperature": [1000, 1300]}
    names = {"alpha-1e-4_temperature-1000", "alpha-1e-4_temperature-1300",
             "alpha-1e-2_temperature-1000", "alpha-1e-2_temperature-1300"}
    assert {v["name"] for v in s["variants"]} == names
    assert {p.name for p in out.iterdir() if p.is_dir()} == names
    res = {}
    for v in s["variants"]:
        assert v["status"] == "complete" and v["error"] is None and v["wall_s"] > 0
        m = run_json(out / v["dir"])
        assert m["status"] == "complete" and [f["index"] for f in m["frames"]] == list(range(1, 16))
        assert m["scene"]["solids"]["match"]["ffd"]["alpha"] == v["params"]["ffd.alpha"]  # [ffd] merged in
        assert m["scene"]["ignition"]["flame"]["temperature"] == v["params"]["ignition.flame.temperature"]
        last = m["frames"][-1]["solids"]["match"]
        r = v["results"]
        assert r["solids"]["match"]["bend_angle"] == last["bend_angle"]
        assert r["solids"]["match"]["tip_rise"] == last["tip_rise"]
        assert r["solids"]["match"]["mass_burned"] == pytest.approx(last["mass_initial"] - last["mass"])
        assert r["peak_gas_temperature"] == max(f["fluid"]["max_temperature"] for f in m["frames"])
        res[(v["params"]["ffd.alpha"], v["params"]["ignition.flame.temperature"])] = r
        # the worker's own kernel cache, seeded with every module the main cache held
        cache = env["caches"] / f"worker-{v['worker']}" / wp.config.version
        assert env["main_modules"] <= set(os.listdir(cache))
    for T in (1000, 1300):
        lo, hi = res[(1e-4, T)]["solids"]["match"], res[(1e-2, T)]["solids"]["match"]
        # a larger alpha bends more (the small alpha's bend, a hundredth of a degree, can read 0: the
        # angle between two float32 axes that close rounds to 0) ...
        assert hi["bend_angle"] > 5 * lo["bend_angle"] and hi["bend_angle"] > 0.1
        assert hi["tip_rise"] > 5 * lo["tip_rise"] > 0  # ... and the free end rises against gravity
    for a in (1e-4, 1e-2):
        cool, hot = res[(a, 1000)], res[(a, 1300)]
        assert hot["peak_gas_temperature"] > cool["peak_gas_temperature"] + 200  # a hotter igniter
        assert hot["solids"]["match"]["mass_burned"] > cool["solids"]["match"]["mass_burned"] > 0  # burns more


def test_an_invalid_value_fails_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "bad"
    assert main(["sweep", PLUME, "--param", "time.cfl=1,-1", "--param", "domain.resolution=12,16",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "variant cfl--1_resolution-12" in err and "time.cfl" in err and "--param time.cfl=-1" in err
    assert not out.exists()
    assert main(["sweep", PLUME, "--param", "time.cfll=1,2", "--out", str(out)]) == 2
    assert "did you mean 'time.cfl'" in capsys.readouterr().err
    assert main(["sweep", PLUME, "--param", "time.cfl", "--out", str(out)]) == 2
    assert main(["sweep", PLUME, "--param", "time.cfl=1,1", "--out", str(out)]) == 2
    assert "given twice" in capsys.readouterr().err
    assert not out.exists()


def test_values_with_commas_and_unsafe_characters_make_safe_unique_names(tmp_path):
    assert split_values('[0,0,-9.81], [0,-9.81,0],"a,b"') == ["[0,0,-9.81]", "[0,-9.81,0]", '"a,b"']
    sw = plan(PLUME, ["domain.gravity=[0,-9.81,0],[0,0,-9.81]", "fluid.velocity_advection=maccormack,semi_lagrangian"],
              out_dir=str(tmp_path / "s"))
    names = [v.name for v in sw.variants]
    assert len(set(names)) == 4 and names[0] == "gravity-0_-9.81_0_velocity_advection-maccormack"
    assert all(n.replace("_", "").replace("-", "").replace(".", "").isalnum() for n in names)
    assert [v.scene.domain.gravity for v in sw.variants][::2] == [(0, -9.81, 0), (0, 0, -9.81)]
    assert not (tmp_path / "s").exists()  # planning writes nothing


def test_a_failing_variant_is_reported_and_the_others_complete(tmp_path, cluster):
    c, _ = cluster
    out = tmp_path / "fail"
    rc = main(["sweep", PLUME, "--param", "fluid.buoyancy_thermal=1,1e29", *PLUME_TINY, "--set", "time.frames=3",
               "--out", str(out), "--scheduler", c.scheduler_address])
    assert rc == 1
    v = {x["name"]: x for x in sweep_json(out)["variants"]}
    assert v["buoyancy_thermal-1"]["status"] == "complete" and v["buoyancy_thermal-1"]["error"] is None
    assert run_json(out / "buoyancy_thermal-1")["status"] == "complete"
    bad = v["buoyancy_thermal-1e29"]
    assert bad["status"] == "failed"
    assert "nan" in bad["error"].lower() or "inf" in bad["error"].lower()  # the blow-up, in its own words


def test_a_worker_killed_mid_run_has_its_variant_resumed_elsewhere(tmp_path, cluster):
    c, client = cluster
    out = tmp_path / "kill"
    frames = 60
    killed = {}

    def killer():
        deadline = time.time() + 120
        while time.time() < deadline and not killed:
            for d in out.glob("*/run.json"):
                try:
                    m = json.loads(d.read_text())
                except ValueError:
                    continue
                if m["status"] == "running" and len(m["frames"]) >= 3:
                    name = d.parent.name
                    pids = client.run(os.getpid)
                    for addr, keys in client.processing().items():
                        if any(name in str(k) for k in keys):
                            killed.update(name=name, frames=len(m["frames"]), pid=pids[addr])
                            os.kill(pids[addr], signal.SIGKILL)
                            return
            time.sleep(0.05)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    rc = main(["sweep", PLUME, "--param", "ignition.hotplate.temperature=700,900", *PLUME_TINY,
               "--set", f"time.frames={frames}", "--out", str(out), "--scheduler", c.scheduler_address])
    t.join(5)
    assert killed and killed["frames"] < frames  # a worker died in the middle of a run
    assert killed["pid"] not in client.run(os.getpid).values()
    assert rc == 0
    for v in sweep_json(out)["variants"]:
        assert v["status"] == "complete"
        m = run_json(out / v["dir"])
        assert m["status"] == "complete" and [f["index"] for f in m["frames"]] == list(range(1, frames + 1))
        assert [f["time"] for f in m["frames"]] == pytest.approx([i / 30 for i in range(1, frames + 1)])


def test_running_again_skips_complete_variants_and_resumes_an_incomplete_one(wedge, env, tmp_path, cluster):
    c, _ = cluster
    out = tmp_path / "again"
    shutil.copytree(wedge[1], out)  # copy2: the mtimes come along
    params = ["ffd.alpha=1e-4,1e-2", "ignition.flame.temperature=1000,1300"]
    before = {v["name"]: v for v in sweep_json(out)["variants"]}
    sw = plan(env["scene"], params, out_dir=str(out))
    partial = next(v for v in sw.variants if v.name == "alpha-1e-2_temperature-1300")
    shutil.rmtree(partial.dir)
    Runner(partial.scene, partial.dir, frames=5).run()  # an interrupted run: 5 of its 15 frames
    first5 = run_json(partial.dir)["frames"]
    mtimes = {v.name: os.path.getmtime(os.path.join(v.dir, "run.json")) for v in sw.variants}
    args = ["sweep", env["scene"]] + [a for p in params for a in ("--param", p)]
    assert main(args + ["--out", str(out), "--scheduler", c.scheduler_address]) == 0
    after = {v["name"]: v for v in sweep_json(out)["variants"]}
    for v in sw.variants:
        assert after[v.name]["status"] == "complete"
        if v is partial:
            assert after[v.name]["skipped"] is False
            m = run_json(v.dir)
            assert [f["index"] for f in m["frames"]] == list(range(1, 16))
            assert m["frames"][:5] == first5  # resumed, not started over
            r0, r1 = before[v.name]["results"]["solids"]["match"], after[v.name]["results"]["solids"]["match"]
            assert r1["bend_angle"] == pytest.approx(r0["bend_angle"], rel=1e-5)  # as if never stopped
            assert r1["mass_burned"] == pytest.approx(r0["mass_burned"], rel=1e-5)
        else:
            assert after[v.name]["skipped"] is True
            assert os.path.getmtime(os.path.join(v.dir, "run.json")) == mtimes[v.name]
            assert after[v.name]["results"] == before[v.name]["results"]


def test_one_gpu_per_worker_for_a_scene_on_cuda(monkeypatch):
    from sim import sweep

    monkeypatch.setattr(wp, "get_cuda_device_count", lambda: 4)
    monkeypatch.delenv("FIRESIM_DEVICE", raising=False)
    for name, device in ((0, "cuda:0"), (3, "cuda:3"), (5, "cuda:1"), ("host-2", "cuda:2"), ("tcp://h:4001", "cuda:0")):
        monkeypatch.setattr(sweep, "_worker_identity", lambda n=name: (str(n), sweep._slot_of(n)))
        assert sweep.worker_device("cuda") == device
        assert sweep.worker_device("cpu") == "cpu" and sweep.worker_device("cuda:1") == "cuda:1"
    monkeypatch.setenv("FIRESIM_DEVICE", "cuda:2")
    assert sweep.worker_device("cuda") == "cuda:2" and sweep.worker_device("cpu") == "cpu"
