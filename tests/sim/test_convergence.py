"""The coupled run converges as the time step shrinks: the burning match at low resolution, run with
12, 24 and 48 fixed substeps a frame (dt = 2.8, 1.4, 0.7 ms), must end with lattices that differ by
less than 1 % of the match's size and peak gas temperatures within 5 %, and the second halving
must change the lattice less than the first (the differences shrink: the run converges).

Before the open-boundary and dilution fixes (release 4bd4bc4) the same study at 3 s differed by
2.2 % and 1.4 % of the size, interior peak temperatures by 4 % and 8 % (docs/convergence.md)."""
import os

import numpy as np
import pytest

from sim.bench.convergence import compare, run_variant

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MATCH = os.path.join(ROOT, "scenes", "match_bend.toml")
# the quick match of tests/sim/test_scenes.py, bending strongly so that 1.2 s shows a bend
QUICK = ["domain.resolution=16", "domain.origin=[-0.0075,-0.015,-0.0125]", "domain.size=[0.06,0.045,0.025]",
         "solids.match.cell_size=0.0005", "ffd.alpha=4e-3"]
SECONDS = 1.2


@pytest.fixture(scope="module")
def runs():
    return [run_variant(MATCH, QUICK, SECONDS, n) for n in (12, 24, 48)]


def test_halving_dt_changes_the_bend_and_the_flame_little(runs):
    for r in runs:  # not vacuous: the tip has risen and the flame burns
        assert r["solids"]["match"]["tip_rise"] > 2e-4
        assert np.mean(r["peak_T_interior"][len(r["peak_T_interior"]) // 2:]) > 1200.0
    first, second = compare(runs[0], runs[1]), compare(runs[1], runs[2])
    for c in (first, second):
        assert c["lattice"]["match"] < 0.01
        assert c["peak_T"] < 0.05 and c["peak_T_interior"] < 0.05
    assert second["lattice"]["match"] < first["lattice"]["match"]


PLUME = os.path.join(ROOT, "scenes", "plume.toml")


def test_max_dt_sets_the_step_and_max_substeps_bounds_it():
    """``time.max_dt`` [s]: each frame has at least ceil(frame time / max_dt) substeps, so halving
    it halves the step; ``time.max_substeps`` still bounds the count, and a frame whose count it
    bound says so in its record (``substeps_limited``)."""
    from sim import Simulation, load_scene

    base = ["domain.resolution=12", "time.fps=30", "time.cfl=10"]  # the CFL count: 1 substep
    t = load_scene(PLUME, base + ["time.max_dt=0.004", "time.max_substeps=100"]).time
    assert t.wanted_substeps(1 / 30, 0.0, 0.01) == 9  # ceil(33.3 ms / 4 ms)
    assert load_scene(PLUME, base + ["time.max_dt=0.002", "time.max_substeps=100"]).time.substeps(1 / 30, 0.0, 0.01) == 17
    assert t.wanted_substeps(1 / 30, 100.0, 0.01) == 34  # the CFL count governs: ceil(33.3 cells / cfl 10)
    sim = Simulation(load_scene(PLUME, base + ["time.max_dt=0.004", "time.max_substeps=100"]))
    rec = sim.advance_frame()
    assert rec["substeps"] == 9 and rec["substeps_limited"] is False
    sim = Simulation(load_scene(PLUME, base + ["time.max_dt=0.004", "time.max_substeps=4"]))
    rec = sim.advance_frame()
    assert rec["substeps"] == 4 and rec["substeps_limited"] is True
