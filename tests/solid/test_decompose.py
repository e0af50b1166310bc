"""Decomposition: a solid's material labelled by connected part, and the parts lighter than
``rigid.min_part_mass`` released to the gas with every book closed."""
import numpy as np
import pytest
import warp as wp

from sim.scene import scene_from_dict
from sim.simulation import Simulation
from solid import decompose as D


class _Grid:
    """The little of a body that ``find_parts`` reads."""

    def __init__(self, mass, device):
        self.device = device
        self.shape = mass.shape
        self.mass = wp.array(mass, dtype=wp.float64, device=device)


def test_parts_are_the_6_connected_pieces_with_their_masses(device):
    m = np.zeros((12, 6, 5))
    m[1:4, 1:3, 1:3] = 1.0              # a block of 12 cells
    m[6:11, 2, 2] = 2.0                 # a rod of 5 cells (mass 10) ...
    m[10, 3:5, 2] = 2.0                 # ... with an L bend (2 more cells): one part of mass 14
    m[8, 4, 4] = 0.5                    # touches the rod only diagonally: a part of its own
    parts = D.find_parts(_Grid(m, device))
    assert parts.count == 3
    assert list(parts.masses.values()) == pytest.approx([14.0, 12.0, 0.5])  # heaviest first
    labels = parts.labels.numpy()
    assert len({labels[i, 2, 2] for i in range(6, 11)} | {labels[10, 3, 2], labels[10, 4, 2]}) == 1
    assert labels[8, 4, 4] != labels[8, 2, 2] and labels[0, 0, 0] == -1


def test_a_long_snake_converges_to_one_part(device):
    # a serpentine path through the whole grid: the worst case of min-label propagation
    m = np.zeros((9, 9, 1))
    m[0::2, :, 0] = 1.0
    for r in range(0, 8, 2):
        m[r + 1, 8 if (r // 2) % 2 == 0 else 0, 0] = 1.0
    parts = D.find_parts(_Grid(m, device))
    assert parts.count == 1 and list(parts.masses.values()) == pytest.approx([m.sum()])


def _stick(min_part_mass):
    d = {"domain": {"size": [0.06, 0.03, 0.03], "origin": [-0.0075, -0.015, -0.015], "resolution": 16},
         "time": {"fps": 30, "frames": 2, "max_substeps": 2}, "ffd": {"kind": "stick", "segments": 4},
         "rigid": {"min_part_mass": min_part_mass},
         "solids": {"m": {"cell_size": 0.0005,
                          "shape": {"kind": "match", "length": 0.045, "width": 0.002, "head_radius": 0.0}}}}
    return Simulation(scene_from_dict(d))


def _cut(sim, x_lo=0.0395, x_hi=0.0405):
    """Burn a 1 mm slab through the stick by hand (its mass booked as lost): a 4.5 mm end comes off."""
    b = sim.bodies["m"]
    m, phi = b.mass.numpy(), b.phi.numpy()
    lost = b.state.mass_lost_cell_total.numpy()
    x = b.origin[0] + (np.arange(b.shape[0]) + 0.5) * b.dx
    slab = (x > x_lo) & (x < x_hi)
    lost[slab] += m[slab]
    m[slab] = 0.0
    phi[slab] = np.maximum(phi[slab], b.dx)
    b.state.mass.assign(m)
    b.state.phi.assign(phi)
    b.state.mass_lost_cell_total.assign(lost)
    return float(m[x > x_hi].sum())


def test_a_light_piece_that_comes_off_is_released_with_the_books_closed():
    sim = _stick(1.0e-5)  # the piece is 8.1 mg
    rec = sim.advance_frame()["solids"]["m"]
    assert rec["parts"] == 1
    piece = _cut(sim)
    assert piece == pytest.approx(8.1e-6, rel=1e-6)
    dv = sim.grid.dx ** 3
    smoke0 = sim.fluid.density.numpy().sum(dtype=np.float64) * dv
    rec = sim.advance_frame()["solids"]["m"]
    smoke = sim.fluid.density.numpy().sum(dtype=np.float64) * dv - smoke0
    assert rec["mass"] + rec["mass_lost_total"] == pytest.approx(rec["mass_initial"], rel=1e-12)
    # the per-cell records the coupling injects are float32, the totals float64
    assert rec["fuel_injected_total"] == pytest.approx(rec["fuel_released_total"], rel=1e-6)
    assert rec["parts"] == 2  # counted before the light piece left
    assert list(sim.bodies) == ["m"]  # it did not become a body
    # released: fuel_yield (0.7) of the burnable share (1 - char_fraction = 0.8) as fuel gas, the rest smoke
    assert rec["residue_released_total"] == pytest.approx(piece * (1 - 0.7 * 0.8), rel=1e-5)
    assert smoke == pytest.approx(rec["residue_released_total"], rel=1e-4)  # the smoke holds the residue
    assert rec["fuel_released_total"] >= 0.7 * 0.8 * piece * (1 - 1e-5)
    b = sim.bodies["m"]
    x = b.origin[0] + (np.arange(b.shape[0]) + 0.5) * b.dx
    assert b.mass.numpy()[x > 0.0405].sum() == 0.0 and b.mass.numpy()[x < 0.0395].sum() > 0.0
    assert (b.phi.numpy()[x > 0.041] > 0.0).all()  # the piece has left the level set too
    assert sim.advance_frame()["solids"]["m"]["parts"] == 1


def _held_stick():
    d = {"domain": {"size": [0.06, 0.03, 0.03], "origin": [-0.0075, -0.015, -0.015], "resolution": 16,
                    "gravity": [0.0, -9.81, 0.0]},
         "time": {"fps": 30, "frames": 2, "max_substeps": 4}, "ffd": {"kind": "stick", "segments": 4},
         "rigid": {"min_part_mass": 1.0e-7},
         "solids": {"m": {"cell_size": 0.0005,
                          "shape": {"kind": "match", "length": 0.045, "width": 0.002, "head_radius": 0.0},
                          "pose": {"kind": "held"}}}}
    return Simulation(scene_from_dict(d))


def test_a_heavy_piece_becomes_a_free_body_that_falls_and_keeps_its_books():
    sim = _held_stick()
    sim.advance_frame()
    piece = _cut(sim)
    rec = sim.advance_frame()["solids"]
    assert set(rec) == {"m", "m_1"} and set(sim.bodies) == {"m", "m_1"}
    assert rec["m"]["rigid"] is None  # the held stick stays held
    assert rec["m_1"]["mass"] == pytest.approx(piece, rel=1e-9)
    assert rec["m_1"]["rigid"]["rigid_mass"] == pytest.approx(piece, rel=1e-6)
    total0 = None
    for _ in range(4):
        rec = sim.advance_frame()["solids"]
        for s in rec.values():  # each body's books close on its own
            assert s["mass"] + s["mass_lost_total"] == pytest.approx(s["mass_initial"], rel=1e-12)
            assert s["fuel_injected_total"] == pytest.approx(s["fuel_released_total"], rel=1e-6, abs=1e-15)
        total = sum(s["mass_initial"] for s in rec.values())
        total0 = total0 or total
        assert total == pytest.approx(total0, rel=1e-12)
    # the piece (2 mm thick) fell 15 mm onto the domain's floor and rests there; the stick did not move
    g = rec["m_1"]["rigid"]
    assert "wall_y_min" in g["touching"]
    assert g["center_of_mass"][1] == pytest.approx(-0.015 + 0.001, abs=0.0005)
    assert g["center_of_mass"][0] == pytest.approx(0.04275, abs=0.001)
    assert abs(g["velocity"][1]) < 0.01
    b = sim.bodies["m"]
    x = b.origin[0] + (np.arange(b.shape[0]) + 0.5) * b.dx
    assert b.mass.numpy()[x > 0.0405].sum() == 0.0
    assert rec["m"]["mass"] + piece < rec["m"]["mass_initial"] + piece  # the stick gave its end up


def test_a_run_with_a_piece_resumes_bit_for_bit(tmp_path):
    from sim import checkpoint

    a = _held_stick()
    a.advance_frame()
    _cut(a)
    a.advance_frame()  # m_1 splits off here
    path = str(tmp_path / "c.npz")
    checkpoint.save(path, a.states(), {"structure": __import__("json").dumps(a.structure())})
    b = _held_stick()
    b.rebuild(__import__("json").loads(str(checkpoint.extras(checkpoint.read(path))["structure"])))
    checkpoint.load(path, b.states())
    b.restored()
    b.frame, b.time = a.frame, a.time
    for _ in range(3):
        ra, rb = a.advance_frame(), b.advance_frame()
    for name in ("m", "m_1"):
        assert ra["solids"][name]["mass"] == rb["solids"][name]["mass"]
    qa, qb = a.coupler.rigid.state.body_q.numpy(), b.coupler.rigid.state.body_q.numpy()
    assert np.array_equal(qa, qb) and qa[0, 1] < -0.005  # the piece has fallen, identically
    assert np.array_equal(a.fluid.temperature.numpy(), b.fluid.temperature.numpy())
    assert np.array_equal(a.bodies["m_1"].temperature.numpy(), b.bodies["m_1"].temperature.numpy())


def test_the_held_end_stays_held_when_the_rest_comes_off():
    # cut 4.5 mm from the held tail: the short tail part is the lighter, yet it is what the hand holds;
    # the long head part falls
    sim = _held_stick()
    sim.advance_frame()
    _cut(sim, x_lo=0.0045, x_hi=0.0055)
    rec = sim.advance_frame()["solids"]
    assert set(rec) == {"m", "m_1"}
    b = sim.bodies["m"]
    x = b.origin[0] + (np.arange(b.shape[0]) + 0.5) * b.dx
    assert b.mass.numpy()[x < 0.0045].sum() > 0.0 and b.mass.numpy()[x > 0.0055].sum() == 0.0
    assert rec["m_1"]["mass"] > 5 * rec["m"]["mass"]
    rec = sim.advance_frame()["solids"]
    assert rec["m_1"]["rigid"]["velocity"][1] < -0.1 and rec["m"]["rigid"] is None  # it falls
    assert rec["m_1"]["rigid"]["center_of_mass"][1] < -0.005
