"""The rigid-body solver moves a free solid with the mass its burn has left: the same gas force on
a solid of half the mass accelerates it twice as much, and a contact exchanges momentum by the
masses the solids have now (XPBD's own inverse masses are refreshed from the solid every substep)."""
import numpy as np
import pytest

from sim.scene import scene_from_dict
from sim.simulation import Simulation

UPDRAFT = 3.0  # m/s


def _match_in_updraft(mass_scale):
    d = {"domain": {"size": [0.06, 0.06, 0.03], "origin": [-0.0075, -0.03, -0.015], "resolution": 16,
                    "gravity": [0.0, -9.81, 0.0]},
         "time": {"fps": 100, "frames": 2, "max_dt": 0.002, "max_substeps": 8},
         "ffd": {"kind": "stick", "segments": 4},
         "rigid": {"walls": False},
         "solids": {"m": {"cell_size": 0.0005,
                          "shape": {"kind": "match", "length": 0.045, "width": 0.002, "head_radius": 0.0},
                          "pose": {"kind": "free"}}}}
    sim = Simulation(scene_from_dict(d))
    b = sim.bodies["m"].state
    for a in (b.mass, b.mass_initial):
        a.assign(a.numpy() * mass_scale)
    return sim


def _rise_rate(sim, frames=2):
    """Mean vertical acceleration [m/s^2] over ``frames`` frames in a uniform updraft (the field
    is set before each frame: uniform is divergence-free and the gas is at ambient, so it holds)."""
    v0 = 0.0
    for _ in range(frames):
        v = sim.fluid.v.numpy()
        v[:] = UPDRAFT
        sim.fluid.v.assign(v)
        rec = sim.advance_frame()
    return (rec["solids"]["m"]["rigid"]["velocity"][1] - v0) / sim.time


def test_half_the_mass_twice_the_gas_acceleration():
    full = _rise_rate(_match_in_updraft(1.0))
    half = _rise_rate(_match_in_updraft(0.5))
    g = 9.81
    # a = F / m - g with the same drag F on both
    assert (half + g) == pytest.approx(2.0 * (full + g), rel=0.05)
    assert full + g > 1.0  # the drag is there at all (0.5 rho C_d v^2 on both faces: ~7 m/s^2 here)


def test_a_collision_conserves_the_momentum_of_the_masses_the_solids_have_now():
    # two sticks on one line in still, weightless air; B has burnt to half its mass since the rigid
    # world was built (its mass array halved after construction). A hits B at 0.5 m/s: the contact
    # must exchange momentum by the masses they have now, not those they started with
    d = {"domain": {"size": [0.12, 0.03, 0.03], "origin": [-0.0075, -0.015, -0.015], "resolution": 16,
                    "gravity": [0.0, 0.0, 0.0]},
         "time": {"fps": 100, "frames": 8, "max_dt": 0.002, "max_substeps": 8},
         "ffd": {"kind": "stick", "segments": 4},
         "rigid": {"walls": False, "gas_force": False, "restitution": 0.5},
         "solids": {n: {"cell_size": 0.0005,
                        "shape": {"kind": "match", "length": 0.045, "width": 0.002, "head_radius": 0.0},
                        "pose": {"kind": "free", "position": [x, 0.0, 0.0], "velocity": [v, 0.0, 0.0]}}
                    for n, x, v in (("a", 0.0, 0.5), ("b", 0.05, 0.0))}}
    sim = Simulation(scene_from_dict(d))
    st = sim.bodies["b"].state
    for arr in (st.mass, st.mass_initial):
        arr.assign(arr.numpy() * 0.5)
    for _ in range(8):
        rec = sim.advance_frame()["solids"]
    ma, mb = rec["a"]["mass"], rec["b"]["mass"]
    assert mb == pytest.approx(0.5 * ma, rel=1e-6)
    va, vb = rec["a"]["rigid"]["velocity"][0], rec["b"]["rigid"]["velocity"][0]
    assert vb > va + 0.1  # they have collided and part
    assert ma * va + mb * vb == pytest.approx(ma * 0.5, rel=0.02)
