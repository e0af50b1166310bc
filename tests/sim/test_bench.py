"""``firesim bench``: the JSON it writes holds the documented figures, and the benchmark runs with
nothing that a bare GPU machine may lack (pyvista, OpenVDB, dask, matplotlib, rich, pydantic,
taichi) importable. Timings are measured, never asserted."""
import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

BLOCKED = ("pyvista", "vtk", "openvdb", "pyopenvdb", "dask", "distributed", "matplotlib", "rich", "pydantic",
           "taichi")

# runs a CLI command in a Python where the BLOCKED packages cannot be imported, as on the GPU machine
RUNNER = f"""
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in {BLOCKED!r}:
            raise ImportError("blocked for this test: " + name)
        return None
sys.meta_path.insert(0, Block())
from sim.cli import main
sys.exit(main(sys.argv[1:]))
"""

STAGE_KEYS = ("advection", "combustion_forces", "projection", "solid", "ffd_exchange")
RECORD_KEYS = ("grid", "cells", "dt_s", "total_ms", "cells_per_s", "stages_ms", "direct_total_ms",
               "ffd_exchange_share", "pressure_iterations", "pressure_residual", "kernels", "captured")


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, "-c", RUNNER, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=600)


def test_bench_json_has_the_documented_figures(tmp_path):
    out = tmp_path / "bench.json"
    p = _cli("bench", "--device", "cpu", "--res", "16", "--repeats", "2", "--json", str(out))
    assert p.returncode == 0, p.stderr
    data = json.loads(out.read_text())
    assert data["device"] == "cpu" and data["device_name"] and data["warp_version"]
    copy = data["copy"]
    assert copy["wp_copy_GBps"] > 0.0 and copy["flat_kernel_GBps"] > 0.0
    assert set(data["scenes"]) == {"match", "plume"}
    for name, per in data["scenes"].items():
        rec = per["16"]
        for k in RECORD_KEYS:
            assert k in rec, (name, k)
        assert rec["grid"] == [16, 16, 16] and rec["cells"] == 16 ** 3
        assert rec["total_ms"] > 0.0 and rec["direct_total_ms"] > 0.0 and rec["cells_per_s"] > 0.0
        assert set(rec["stages_ms"]) == set(STAGE_KEYS)
        assert all(v >= 0.0 for v in rec["stages_ms"].values())
        assert rec["stages_ms"]["advection"] > 0.0 and rec["stages_ms"]["projection"] > 0.0
        # the stage sum is the sum of the stages (timings themselves are never asserted: on a
        # loaded CPU the synchronised stages can take longer than the timed substeps)
        assert rec["stages_sum_ms"] == pytest.approx(sum(rec["stages_ms"].values()))
        assert rec["pressure_iterations"] >= 1
        assert 0.0 <= rec["pressure_residual"] <= rec["pressure_tolerance"] * 1.01
        for kern in ("advection", "smoother_sweep"):
            k = rec["kernels"][kern]
            assert k["GBps"] > 0.0 and k["bytes_per_cell"] == data["bytes_per_cell"][k["model"]]
            assert k["share_of_wp_copy"] == pytest.approx(k["GBps"] / copy["wp_copy_GBps"])
    # Warp times CUDA activity only: the per-kernel profile is null on the CPU, and says so
    assert rec["kernel_profile"] is None
    # the scenes advect their scalars with MacCormack (the default): the two-pass byte model
    assert rec["kernels"]["advection"]["model"] == "advection_maccormack"
    # only the coupled scene has a solid, and it burns
    assert data["scenes"]["plume"]["16"]["stages_ms"]["solid"] == 0.0
    assert data["scenes"]["match"]["16"]["stages_ms"]["solid"] > 0.0
    assert data["scenes"]["match"]["16"]["solid_mass_lost"] > 0.0
    pois = data["poisson"]["16"]
    assert pois["ms"] > 0.0 and pois["iterations"] >= 1
    assert pois["true_residual"] <= 1.01 * pois["tolerance"]  # converged, recomputed on the host


def test_bench_peer_without_taichi_exits_2_with_install_hint():
    p = _cli("bench", "--device", "cpu", "--res", "16", "--peer", "taichi")
    assert p.returncode == 2
    assert "pip install taichi" in p.stderr


def test_poisson_residual_of_the_exact_discrete_solution_is_zero():
    """The host residual used to check both solvers: a discrete eigenvector of A = -Laplacian
    (unit spacing, zero outside) has A x = lambda x exactly."""
    import numpy as np

    from sim.bench.run import poisson_residual

    n = 12
    i = np.arange(1, n + 1)
    s = np.sin(np.pi * i / (n + 1))
    x = s[:, None, None] * s[None, :, None] * s[None, None, :]
    lam = 3 * (2 - 2 * np.cos(np.pi / (n + 1)))
    assert poisson_residual(x, lam * x) < 1e-12
    assert poisson_residual(x, 1.01 * lam * x) == pytest.approx(0.01 / 1.01, rel=1e-9)


def test_peer_runs_in_its_own_process_and_its_json_is_collected(tmp_path):
    """The peer protocol of ``firesim bench --peer``: a separate Python process prints banner lines
    and one ``BENCH_PEER_JSON {...}`` line; ``run_peer`` picks that record out, ``attach_peer`` adds
    the ratio ours/peer; a failing peer gives an error record (with its log) instead of a crash.
    The fake peer also reports whether warp was imported into its process (it must not be)."""
    from sim.bench.run import attach_peer, peer_command, run_peer
    from sim.bench.poisson import MARKER

    fake = tmp_path / "fake_peer.py"
    fake.write_text(
        "import json, sys\n"
        "print('[Taichi] version 0.0.0 banner on stdout')\n"
        "n, tol = int(sys.argv[1]), float(sys.argv[2])\n"
        f"print({MARKER!r} + json.dumps({{'ms': 4.0, 'iterations': n // 4, 'true_residual': tol / 2,"
        " 'warp_in_process': 'warp' in sys.modules}))\n"
    )
    cmd = peer_command(32, True, 1e-5, 3)
    assert cmd[:3] == [sys.executable, "-m", "sim.bench.peer"] and cmd[3:5] == ["32", "1e-05"]
    assert cmd[5:] == ["--arch", "cuda", "--repeats", "3"]
    peer = run_peer([sys.executable, str(fake), "32", "1e-05"])
    assert peer == {"ms": 4.0, "iterations": 8, "true_residual": 5e-6, "warp_in_process": False}
    rec = attach_peer({"ms": 2.0}, peer)
    assert rec["ratio_ours_over_peer"] == pytest.approx(0.5) and rec["peer"] is peer

    bad = tmp_path / "bad_peer.py"
    bad.write_text("import sys\nprint('half a result')\nsys.exit(3)\n")
    failed = run_peer([sys.executable, str(bad)])
    assert failed["returncode"] == 3 and "status 3" in failed["error"] and "half a result" in failed["log_tail"]
    rec = attach_peer({"ms": 2.0}, failed)
    assert "ratio_ours_over_peer" not in rec


def test_bench_peer_module_without_taichi_exits_2():
    """``python -m sim.bench.peer`` itself, where taichi cannot be imported: status 2, and warp is
    never imported by that module (it runs beside Warp's process, not in it)."""
    code = (
        "import importlib.abc, sys\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name.split('.')[0] == 'taichi':\n"
        "            raise ImportError('blocked for this test')\n"
        "sys.meta_path.insert(0, Block())\n"
        "from sim.bench import peer as bench_peer\n"
        "rc = bench_peer.main(['16', '1e-5', '--arch', 'cpu'])\n"
        "assert 'warp' not in sys.modules, 'bench_peer imported warp'\n"
        "sys.exit(rc)\n"
    )
    env = dict(os.environ, PYTHONPATH=ROOT)
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "taichi is not importable" in p.stderr
