"""Free solids as rigid bodies (``solid.rigid``, ``coupling.rigid``, ``Coupler._rigid_step``), end to
end through ``Simulation`` on Warp's CPU device: gravity and the integrator's accuracy, the initial
velocities, contacts with the ground, the walls and another solid (resting without sinking or
jitter, friction, restitution), the mass properties that follow the solid, the gas's drag (its
size against the analytic terminal-velocity law, its torque) and pressure (on a resolved body: the
added mass of the air it pushes), and a checkpointed run resuming bit for bit.

Scenes are tiny (fluid resolution 8-16, a few to 30 frames). The expected values come from the
physics, not from earlier runs; each test states where its number comes from."""
import copy
import json
import math

import numpy as np
import pytest

from sim import checkpoint
from sim.scene import scene_from_dict
from sim.simulation import Simulation

G = 9.81
RHO_AIR = 1.2  # FluidParams.air_density's default, which the drag uses


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def make_scene(solids: dict, **over):
    """A scene of free ``solids`` in a 4 cm cube of air (8 cells of 5 mm), gravity -y, 100 frames/s
    of 5 substeps (max_dt 2 ms), the gas's force off and no ground unless ``over`` (nested tables,
    merged key by key) says otherwise."""
    d = {"domain": {"size": [0.04, 0.04, 0.04], "origin": [-0.02, -0.02, -0.02], "resolution": 8,
                    "gravity": [0.0, -G, 0.0]},
         "time": {"fps": 100, "frames": 10, "max_dt": 0.002, "max_substeps": 8},
         "rigid": {"gas_force": False},
         "solids": solids}
    return scene_from_dict(_merge(d, over))


def box(size=(0.004, 0.004, 0.004), position=(0.0, 0.0, 0.0), cell=0.001, density=450.0, **pose):
    """A free box (centred on its local origin) with a 1x1x1 lattice: one collision box."""
    return {"cell_size": cell, "shape": {"kind": "box", "size": list(size)}, "material": {"density": density},
            "ffd": {"kind": "box", "box_dims": [1, 1, 1]},
            "pose": {"kind": "free", "position": list(position), **pose}}


def match(position=(0.0, 0.0, 0.0), head_radius=0.0, head_density=None, segments=5, **pose):
    """A free 45 mm match of 2 mm square section along local x (tail at x = 0), 0.5 mm cells."""
    out = {"cell_size": 0.0005,
           "shape": {"kind": "match", "length": 0.045, "width": 0.002, "head_radius": head_radius,
                     "head_length": 0.004},
           "ffd": {"kind": "stick", "segments": segments},
           "pose": {"kind": "free", "position": list(position), **pose}}
    if head_density is not None:
        out["head_material"] = {"density": head_density}
    return out


SHEET_GRAMMAGE = 0.08  # kg/m^2: 80 g/m^2 office paper


def sheet(position, **pose):
    """A free 2 cm x 2 cm sheet of 80 g/m^2 paper, horizontal (local z along world up, +y). By the
    repository's thickness rule (scenes/paper_crumple.toml) it is modelled 1 mm thick at 80 kg/m^3,
    the grammage of 0.1 mm paper at 800 kg/m^3 (0.1 mm would need 0.1 mm cells, 200 x 200 of them)."""
    return {"cell_size": 0.0005,
            "shape": {"kind": "sheet", "size_x": 0.02, "size_y": 0.02, "thickness": 0.001, "min_cells_across": 2},
            "material": {"density": SHEET_GRAMMAGE / 0.001}, "ffd": {"kind": "sheet", "sheet_dims": [2, 2]},
            "pose": {"kind": "free", "position": list(position), "rotation": [1.0, 0.0, 0.0, -90.0], **pose}}


def run(scene, frames=None, setup=None):
    """(simulation, frame records) after ``frames`` frames; ``setup(sim)`` runs before the first."""
    sim = Simulation(scene)
    if setup is not None:
        setup(sim)
    return sim, [sim.advance_frame() for _ in range(frames or scene.time.frames)]


def series(records, name, key):
    """``key`` of solid ``name``'s rigid record over the frames, as an array."""
    return np.array([r["solids"][name]["rigid"][key] for r in records], dtype=float)


def times(records):
    return np.array([r["time"] for r in records])


def z_angle(rotation_wxyz) -> float:
    """Signed rotation angle [rad] about world z of a (w, x, y, z) quaternion about z."""
    w, _, _, z = rotation_wxyz
    return 2.0 * math.atan2(z, w)


# --------------------------------------------------------------------------------------------------
# gravity, the integrator and the initial velocities (no contact, no gas force)
# --------------------------------------------------------------------------------------------------

def test_free_fall_matches_g_t2_over_2_and_an_initial_velocity_carries_on():
    """A box released with a horizontal velocity (0.1, 0, -0.05) m/s in a 20 cm-tall domain, no
    ground, no gas force: over 0.1 s it falls g t^2 / 2 = 49 mm and drifts v0 t.

    Accuracy: Newton's XPBD integrates gravity semi-implicitly (v += g h, then x += v h). After n
    steps of h, v = g n h exactly and x = g h^2 n (n + 1) / 2 = (g t^2 / 2)(1 + h / t): an O(h)
    error of relative size h / t. Here h = frame (10 ms) / 5 substeps (max_dt 2 ms) / 4 rigid
    substeps = 0.5 ms, so at t = 0.1 s the error is 0.5 %, inside the 1 % asserted."""
    v0 = np.array([0.1, 0.0, -0.05])
    y0 = 0.04
    scene = make_scene({"b": box(position=(0.0, y0, 0.0), velocity=v0.tolist())},
                       domain={"size": [0.06, 0.2, 0.06], "origin": [-0.03, -0.15, -0.03]},
                       rigid={"substeps": 4})
    _, recs = run(scene, frames=10)
    assert all(r["substeps"] == 5 for r in recs)  # the premise of the error estimate: h = 0.5 ms
    t = times(recs)
    com = series(recs, "b", "center_of_mass")
    vel = series(recs, "b", "velocity")
    assert np.all(series(recs, "b", "contacts") == 0)  # it touched nothing in flight
    drop = y0 - com[-1, 1]
    assert drop == pytest.approx(0.5 * G * t[-1] ** 2, rel=0.01)
    assert drop > 0.5 * G * t[-1] ** 2  # the semi-implicit scheme's known bias: (1 + h/t)
    assert vel[:, 1] == pytest.approx(-G * t, rel=1e-4)
    # the horizontal motion is force free: v0 t exactly, the velocity unchanged
    assert com[-1, [0, 2]] == pytest.approx(v0[[0, 2]] * t[-1], abs=1e-6)
    assert vel[:, [0, 2]] == pytest.approx(np.tile(v0[[0, 2]], (len(t), 1)), abs=1e-6)
    assert np.abs(series(recs, "b", "angular_velocity")).max() < 1e-6


def test_an_initial_angular_velocity_spins_the_body_about_its_centre_of_mass():
    """A match (its centre of mass 22.5 mm from its local origin, the tail) with angular velocity
    10 rad/s about world z and no linear velocity, zero gravity: over 0.1 s it turns w t = 1 rad
    about z while its centre of mass stays put (the pose's velocity is the centre of mass's), and
    the device pose the fluid and the drag read moves the origin (the tail) at w x (t - c)."""
    w = 10.0
    scene = make_scene({"m": match(position=(-0.0225, 0.0, 0.0), angular_velocity=[0.0, 0.0, w])},
                       domain={"size": [0.06, 0.06, 0.03], "origin": [-0.03, -0.03, -0.015], "gravity": [0, 0, 0]})
    sim, recs = run(scene, frames=10)
    t = times(recs)
    com = series(recs, "m", "center_of_mass")
    assert np.abs(com - [0.0, 0.0, 0.0]).max() < 2e-6
    assert np.abs(series(recs, "m", "velocity")).max() < 1e-4
    assert series(recs, "m", "angular_velocity")[:, 2] == pytest.approx(np.full(len(t), w), rel=1e-3)
    assert z_angle(recs[-1]["solids"]["m"]["rigid"]["rotation"]) == pytest.approx(w * t[-1], rel=0.01)
    # the tail (local origin) circles the centre of mass at 22.5 mm
    rg = recs[-1]["solids"]["m"]["rigid"]
    tail = np.array(rg["position"])
    assert np.linalg.norm(tail - com[-1]) == pytest.approx(0.0225, rel=1e-3)
    # the device pose (solid.rigid.sync_pose): rotation, origin, the origin's velocity w x (t - c)
    cs = sim.coupler.solids["m"]
    pose_R, pose_v = cs.pose_R.numpy()[0], cs.pose_v.numpy()
    a = w * t[-1]
    assert pose_R @ [1.0, 0.0, 0.0] == pytest.approx([math.cos(a), math.sin(a), 0.0], abs=0.01)
    assert pose_v[0] == pytest.approx(tail, abs=1e-7)
    assert pose_v[1] == pytest.approx(np.cross([0.0, 0.0, w], tail - com[-1]), abs=1e-3)
    assert pose_v[2] == pytest.approx([0.0, 0.0, w], abs=1e-2)


# --------------------------------------------------------------------------------------------------
# contacts: ground, gravity along x, walls, friction, restitution, another solid
# --------------------------------------------------------------------------------------------------

GROUND = -0.02


@pytest.fixture(scope="module")
def dropped_match():
    """drop.py's scene: a 45 mm match without a head dropped from y = 0 onto the ground at
    y = -0.02 (lands after ~ 60 ms), 20 frames of 10 ms."""
    scene = make_scene({"m": match(position=(0.0, 0.0, 0.0), segments=10)},
                       domain={"size": [0.06, 0.06, 0.03], "origin": [-0.0075, -0.03, -0.015], "resolution": 16},
                       rigid={"ground_height": GROUND})
    return run(scene, frames=20)


def test_a_dropped_match_comes_to_rest_on_the_ground_without_sinking_or_jitter(dropped_match):
    _, recs = dropped_match
    half = 0.001  # half the 2 mm section: the lattice's collision boxes are the stick's bounds
    y = series(recs, "m", "center_of_mass")[:, 1]
    # it fell: the first frames are in free fall
    assert recs[0]["solids"]["m"]["rigid"]["touching"] == []
    assert y[0] < 0.0
    # never below the ground + half thickness (by far less than one 3.75 mm fluid cell), at impact too
    assert y.min() >= GROUND + half - 1e-4
    # at rest where it should be, the ground under it
    settled = slice(10, 20)
    assert y[settled] == pytest.approx(np.full(10, GROUND + half), abs=2e-5)
    # no jitter: still over the last ten frames (100 ms)
    assert np.ptp(y[settled]) < 1e-6
    assert np.abs(series(recs, "m", "velocity")[settled]).max() < 1e-4
    assert np.abs(series(recs, "m", "angular_velocity")[settled]).max() < 1e-2
    # lying flat: the stick's axis stays horizontal
    com = series(recs, "m", "center_of_mass")
    pos = series(recs, "m", "position")
    assert abs(com[-1, 1] - pos[-1, 1]) < 1e-5
    last = recs[-1]["solids"]["m"]["rigid"]
    assert last["touching"] == ["ground"] and last["contacts"] > 0


def test_gravity_along_x_makes_the_ground_the_plane_across_x():
    """Gravity +x: up is -x, so ground_height = -0.01 is the plane x . up = -0.01, i.e. x = +0.01.
    The 4 mm box falls along +x only and rests with its centre 2 mm before that plane."""
    y0, z0 = 0.003, 0.002
    scene = make_scene({"b": box(position=(0.0, y0, z0))}, domain={"gravity": [G, 0.0, 0.0]},
                       rigid={"ground_height": -0.01})
    _, recs = run(scene, frames=12)
    com = series(recs, "b", "center_of_mass")
    vel = series(recs, "b", "velocity")
    assert vel[0, 0] == pytest.approx(G * 0.01, rel=1e-3) and com[0, 0] > 0.0
    assert np.abs(com[:, 1] - y0).max() < 1e-6 and np.abs(com[:, 2] - z0).max() < 1e-6
    assert com[-1, 0] == pytest.approx(0.01 - 0.002, abs=2e-5)
    assert recs[-1]["solids"]["b"]["rigid"]["touching"] == ["ground"]
    assert np.abs(vel[-3:]).max() < 1e-4


@pytest.mark.parametrize("walls", [True, False])
def test_the_domain_walls_stop_a_thrown_body_unless_switched_off(walls):
    """Zero gravity, a 4 mm box thrown at 0.5 m/s toward x_max = 0.02 from x = 0.01: with walls it
    stops at the wall (its centre at most half its edge from it) touching "wall_x_max"; without, it
    flies on through the plane."""
    v0, hi, half = 0.5, 0.02, 0.002
    scene = make_scene({"b": box(position=(0.01, 0.0, 0.0), velocity=[v0, 0.0, 0.0])},
                       domain={"gravity": [0.0, 0.0, 0.0]}, rigid={"walls": walls, "restitution": 0.0})
    _, recs = run(scene, frames=5)
    x = series(recs, "b", "center_of_mass")[:, 0]
    touching = [r["solids"]["b"]["rigid"]["touching"] for r in recs]
    if walls:
        assert x.max() <= hi - half + 1e-4
        assert ["wall_x_max"] in touching
        assert series(recs, "b", "velocity")[-1, 0] < 0.2 * v0  # the wall took its momentum
    else:
        assert x[-1] == pytest.approx(0.01 + v0 * 0.05, abs=1e-6) and x[-1] > hi
        assert all(t == [] for t in touching)


@pytest.fixture(scope="module")
def sliding():
    """A 4 x 2 x 4 mm box lying on the ground (y = -0.01) launched along x at 0.2 m/s, no gas
    force, friction 0.5, 0.25 and 0: mu -> (x of its centre, x velocity) over 100 ms."""
    out = {}
    for mu in (0.5, 0.25, 0.0):
        scene = make_scene({"b": box(size=(0.004, 0.002, 0.004), position=(-0.012, -0.009, 0.0),
                                     velocity=[0.2, 0.0, 0.0])},
                           rigid={"ground_height": -0.01, "friction": mu})
        _, recs = run(scene, frames=10)
        out[mu] = (series(recs, "b", "center_of_mass")[:, 0], series(recs, "b", "velocity")[:, 0])
    return out


def test_friction_stops_a_sliding_body_in_v2_over_2_mu_g(sliding):
    """Coulomb friction decelerates at mu g: it stops after v0 / (mu g) (41 ms at mu = 0.5) having
    slid v0^2 / (2 mu g) = 4.1 mm (8.2 mm at mu = 0.25); without friction it slides on at v0."""
    v0, x0 = 0.2, -0.012
    for mu in (0.5, 0.25):
        x, vx = sliding[mu]
        assert vx[-1] == pytest.approx(0.0, abs=1e-4)  # stopped
        assert np.all(np.diff(vx) <= 1e-6)  # slowing down all the way, never pushed on
        assert x[-1] - x0 == pytest.approx(v0 ** 2 / (2 * mu * G), rel=0.1)
        assert np.all(vx >= -1e-6)  # friction does not reverse it
    assert sliding[0.5][0][-1] - x0 < 0.6 * (sliding[0.25][0][-1] - x0)  # more friction, stops sooner
    x, vx = sliding[0.0]
    assert vx == pytest.approx(np.full(len(vx), v0), rel=1e-4)
    assert x[-1] - x0 == pytest.approx(v0 * 0.1, rel=1e-3)


@pytest.fixture(scope="module")
def bounces():
    """A 4 x 2 x 4 mm box dropped with its centre 19 mm above its resting height (y = 0.01 onto
    the ground at y = -0.01), restitution 0 and 0.8, 200 frames/s: e -> (centre y, its velocity)."""
    out = {}
    for e in (0.0, 0.8):
        scene = make_scene({"b": box(size=(0.004, 0.002, 0.004), position=(0.0, 0.01, 0.0))},
                           time={"fps": 200}, rigid={"ground_height": -0.01, "restitution": e})
        _, recs = run(scene, frames=30)
        out[e] = (series(recs, "b", "center_of_mass")[:, 1], series(recs, "b", "velocity")[:, 1])
    return out


def test_restitution_sets_the_bounce(bounces):
    """The rebound speed is e times the impact speed, so the centre of mass rises e^2 h after
    the first contact, h = 19 mm the drop: 12.2 mm at e = 0.8, nothing at e = 0.

    (At e = 0 the default 8 XPBD iterations leave a fraction of the impact's penetration that the
    next step pushes out: a pop of ~0.4 mm, 2 % of the drop; 32 iterations remove it. The bound
    below allows 1 mm.)"""
    rest, h = -0.009, 0.01 - (-0.009)
    rise = {}
    for e, (y, vy) in bounces.items():
        first = int(np.argmax(vy > -1e-4))  # the first frame after the impact
        assert first > 5 and np.all(vy[:first] < -0.04)  # it was falling freely before
        assert vy[first - 1] == pytest.approx(-G * first * 0.005, rel=1e-3)
        assert y.min() >= rest - 2e-4  # no sinking into the ground
        rise[e] = y[first:].max() - rest
    assert rise[0.8] == pytest.approx(0.8 ** 2 * h, rel=0.15)
    assert rise[0.0] < 0.001
    assert rise[0.8] > 10 * rise[0.0]
    y0, _ = bounces[0.0]
    assert y0[-10:] == pytest.approx(np.full(10, rest), abs=2e-5)  # e = 0: down and still


def test_a_body_dropped_onto_another_rests_on_it_and_names_it():
    """A 4 x 2 x 4 mm box "b" dropped from y = 0 onto an 8 x 2 x 8 mm box "a" lying on the ground
    (y = -0.01): b stops on a's top face (centres 2 mm apart, the sum of the half thicknesses),
    never closer; a stays on the ground; each names the other as touching."""
    scene = make_scene({"a": box(size=(0.008, 0.002, 0.008), position=(0.0, -0.009, 0.0)),
                        "b": box(size=(0.004, 0.002, 0.004), position=(0.001, 0.0, 0.0))},
                       rigid={"ground_height": -0.01})
    _, recs = run(scene, frames=10)
    ya = series(recs, "a", "center_of_mass")[:, 1]
    yb = series(recs, "b", "center_of_mass")[:, 1]
    assert np.all(yb - ya >= 0.002 - 1e-4)
    assert yb[-1] - ya[-1] == pytest.approx(0.002, abs=5e-5)
    assert ya == pytest.approx(np.full(len(ya), -0.009), abs=2e-5)
    assert np.abs(series(recs, "b", "velocity")[-3:]).max() < 1e-4
    last = recs[-1]["solids"]
    assert last["b"]["rigid"]["touching"] == ["a"]
    assert last["a"]["rigid"]["touching"] == ["b", "ground"]
    assert recs[0]["solids"]["b"]["rigid"]["touching"] == []  # in the air at first


# --------------------------------------------------------------------------------------------------
# mass properties from the solid
# --------------------------------------------------------------------------------------------------

def test_mass_centre_and_inertia_follow_the_solid_and_its_dense_head():
    """A match with a capsule head of density 2000 kg/m^3 on a 450 kg/m^3 stick: the rigid mass
    is the solid's mass, and the centre of mass and the inertia are those of its cells' masses
    at their centres (plus each cell's own dx^2/6 m per axis): toward the head, not at mid-length."""
    length = 0.045
    scene = make_scene({"m": match(position=(0.0, 0.0, 0.0), head_radius=0.0015, head_density=2000.0)},
                       domain={"size": [0.06, 0.06, 0.03], "origin": [-0.0075, -0.03, -0.015], "resolution": 12})
    sim, recs = run(scene, frames=2)
    body = sim.bodies["m"]
    m = body.mass.numpy().astype(np.float64)
    idx = np.argwhere(m > 0)
    w = m[m > 0]
    x = np.asarray(body.origin, dtype=float) + (idx + 0.5) * float(body.dx)
    mass = w.sum()
    com = (w[:, None] * x).sum(axis=0) / mass
    r = x - com
    outer = r[:, :, None] * r[:, None, :]
    inertia = (w[:, None, None] * ((r * r).sum(axis=1)[:, None, None] * np.eye(3) - outer)).sum(axis=0)
    inertia += np.eye(3) * mass * float(body.dx) ** 2 / 6.0
    for rec in recs:
        s = rec["solids"]["m"]
        assert s["rigid"]["rigid_mass"] == pytest.approx(s["mass"], rel=1e-6)
    assert recs[-1]["solids"]["m"]["rigid"]["rigid_mass"] == pytest.approx(mass, rel=1e-6)
    # the centre of mass in the body frame (free fall: no rotation)
    rg = recs[-1]["solids"]["m"]["rigid"]
    local = np.array(rg["center_of_mass"]) - np.array(rg["position"])
    assert local == pytest.approx(com, abs=1e-6)
    assert local[0] > 0.55 * length  # toward the head at x = length
    assert abs(local[1]) < 1e-6 and abs(local[2]) < 1e-6
    model = sim.coupler.rigid.model
    assert model.body_com.numpy()[0] == pytest.approx(com, abs=1e-6)
    assert model.body_inertia.numpy()[0] == pytest.approx(inertia, rel=1e-3, abs=1e-4 * inertia.max())


def test_the_rigid_mass_follows_the_solid_as_it_burns():
    """A free headless match held at 900 K along its first 1.5 cm by an igniter pyrolyses: each
    frame its rigid mass is the solid's remaining mass, which falls, and the centre of mass moves
    toward the unburnt end."""
    scene = make_scene({"m": match(position=(0.0, 0.0, 0.0))},
                       domain={"size": [0.06, 0.06, 0.03], "origin": [-0.0075, -0.03, -0.015], "resolution": 12,
                               "gravity": [0.0, 0.0, 0.0]},
                       ignition={"i": {"center": [0.0075, 0.0, 0.0], "size": [0.015, 0.006, 0.006],
                                       "temperature": 1200.0, "solid_temperature": 900.0, "start": 0.0, "end": 1.0}},
                       time={"fps": 20})
    _, recs = run(scene, frames=4)
    mass = np.array([r["solids"]["m"]["mass"] for r in recs])
    rigid_mass = series(recs, "m", "rigid_mass")
    assert rigid_mass == pytest.approx(mass, rel=1e-6)
    assert mass[-1] < 0.999 * recs[0]["solids"]["m"]["mass_initial"]
    assert np.all(np.diff(mass) < 0)
    local_x = series(recs, "m", "center_of_mass")[:, 0] - series(recs, "m", "position")[:, 0]
    assert local_x[-1] > 0.0225 + 1e-6  # lighter at the tail, so the centre moved toward x = length


# --------------------------------------------------------------------------------------------------
# the gas's force: drag and pressure
# --------------------------------------------------------------------------------------------------

def terminal_speed(cd: float) -> float:
    """A horizontal sheet's relative speed at which its drag, C_d on its windward face
    (0.5 rho C_d u^2 A), carries its weight (grammage A g)."""
    return math.sqrt(2.0 * SHEET_GRAMMAGE * G / (RHO_AIR * cd))


@pytest.mark.parametrize("cd", [0.6, 1.2])
def test_a_sheet_falling_through_still_air_follows_the_drag_law(cd):
    """The horizontal paper sheet falls from rest through still air: dv/dt = -g + g (v / u_t)^2,
    so v(t) = -u_t tanh(g t / u_t), u_t = sqrt(2 grammage g / (rho C_d)) (1.48 m/s at C_d = 0.6,
    1.04 m/s at 1.2). The drag grows with the body's own speed (the surface velocity enters u_rel
    with the right sign) and with C_d as the law says; 3 % over 0.12 s (it reaches 0.8 u_t)."""
    ut = terminal_speed(cd)
    scene = make_scene({"s": sheet(position=(-0.01, 0.03, 0.01))},
                       domain={"size": [0.04, 0.08, 0.04], "origin": [-0.02, -0.04, -0.02]},
                       rigid={"gas_force": True, "drag_coefficient": cd})
    sim, recs = run(scene, frames=12)
    t = times(recs)
    vy = series(recs, "s", "velocity")[:, 1]
    assert vy == pytest.approx(-ut * np.tanh(G * t / ut), rel=0.03)
    assert vy[-1] > -0.9 * G * t[-1]  # far slower than free fall
    # the law's premise: the sub-grid sheet (1 mm in 1 cm cells) leaves the air still around it
    assert np.abs(sim.fluid.v.numpy()).max() < 0.01 * ut


def _updraft(U):
    def setup(sim):
        # a uniform upward flow: divergence-free, at ambient temperature (no buoyancy), and kept
        # by the open boundaries (the test checks it is still there at the end)
        sim.fluid.v.fill_(U)
    return setup


def _updraft_law(U, k, t_end, n=20000):
    """v(t) of dv/dt = k (U - v)|U - v| - g from rest (RK4), at t_end [s] divided in n steps."""
    f = lambda v: k * (U - v) * abs(U - v) - G  # noqa: E731
    h, v = t_end / n, 0.0
    for _ in range(n):
        a = f(v)
        b = f(v + 0.5 * h * a)
        c = f(v + 0.5 * h * b)
        d = f(v + h * c)
        v += h * (a + 2 * b + 2 * c + d) / 6.0
    return v


@pytest.mark.parametrize("case", ["drag", "no_drag", "no_gas_force"])
def test_an_updraft_lifts_a_paper_sheet_only_through_its_drag(case):
    """The sheet at rest in a uniform 3 m/s updraft: its drag, 0.5 rho C_d U^2 on its windward (lower)
    face, is four times its weight, so it rises, following dv/dt = (rho C_d / (2 grammage))(U - v)|U - v| - g
    (3 % over 5 ms); with drag_coefficient = 0 (the sub-grid sheet resolves no pressure force) or
    gas_force = false it falls at g."""
    U = 3.0
    rigid = {"drag": {"gas_force": True, "drag_coefficient": 0.6},
             "no_drag": {"gas_force": True, "drag_coefficient": 0.0},
             "no_gas_force": {"gas_force": False, "drag_coefficient": 0.6}}[case]
    scene = make_scene({"s": sheet(position=(-0.01, 0.0, 0.01))}, time={"fps": 1000}, rigid=rigid)
    sim, recs = run(scene, frames=5, setup=_updraft(U))
    assert sim.fluid.v.numpy() == pytest.approx(U)  # the updraft held
    t = times(recs)
    vy = series(recs, "s", "velocity")[:, 1]
    if case == "drag":
        k = RHO_AIR * 0.6 / (2.0 * SHEET_GRAMMAGE)
        assert vy[-1] > 0.0 and series(recs, "s", "center_of_mass")[-1, 1] > 0.0
        assert vy == pytest.approx([_updraft_law(U, k, ti, 2000) for ti in t], rel=0.03)
    else:
        assert vy == pytest.approx(-G * t, rel=1e-3)


@pytest.mark.parametrize("where", ["on_the_floor", "above_the_floor"])
def test_only_gas_in_front_of_a_face_pushes_it(where):
    """The sheet in the 3 m/s updraft, lying on the domain's floor (the ground plane there) or held
    1 cm above it: lying, its lower face has no gas in front of it and its upper face is leeward
    (the gas leaves it), so nothing lifts it and it stays down; above the floor the same updraft
    lifts it (four times its weight). A drag on both faces (suction on the leeward one) would lift
    it off the floor too."""
    y = -0.02 + 0.0005 if where == "on_the_floor" else -0.01
    scene = make_scene({"s": sheet(position=(-0.01, y, 0.01))}, time={"fps": 500},
                       rigid={"gas_force": True, "ground_height": -0.02})
    _, recs = run(scene, frames=10, setup=_updraft(3.0))
    c = series(recs, "s", "center_of_mass")[:, 1]
    if where == "on_the_floor":
        assert np.all(c < -0.02 + 0.0006) and "ground" in recs[-1]["solids"]["s"]["rigid"]["touching"]
    else:
        assert c[-1] > y + 0.001


@pytest.mark.parametrize("head_density", [None, 2000.0])
def test_drag_torque_turns_the_heavy_end_downwind(head_density):
    """A horizontal match in a 6 m/s updraft: the drag, spread over its length, lifts it (it rises)
    and acts about the centre of the wetted surface, the weight at the centre of mass. With a dense
    head at +x the centre of mass is nearer the head, so the drag turns the head down: a negative
    angular velocity about z (the tail rises). Without a head the two centres coincide: no turn."""
    scene = make_scene({"m": match(position=(-0.0225, 0.0, 0.0), head_radius=0.0015 if head_density else 0.0,
                                   head_density=head_density)},
                       domain={"size": [0.06, 0.03, 0.03], "origin": [-0.03, -0.015, -0.015], "resolution": 12},
                       time={"fps": 500}, rigid={"gas_force": True})
    _, recs = run(scene, frames=8, setup=_updraft(6.0))
    assert series(recs, "m", "velocity")[-1, 1] > 0.05
    wz = series(recs, "m", "angular_velocity")[:, 2]
    if head_density:
        assert np.all(wz < 0) and wz[-1] < -2.0
        assert z_angle(recs[-1]["solids"]["m"]["rigid"]["rotation"]) < -0.02
    else:
        assert np.abs(wz).max() < 0.05


@pytest.mark.parametrize("gas_force", [True, False])
def test_pressure_on_a_resolved_body_makes_it_push_the_air(gas_force):
    """A light 1 cm box (20 kg/m^3, two 5 mm fluid cells across) thrown at 0.5 m/s in still air,
    no gravity, drag_coefficient 0 (only the resolved pressure force): the air it sets moving takes
    its momentum at once, the added mass C_a rho_air V of a cube (C_a ~ 0.64 in potential flow), so
    the first frame leaves it v0 / (1 + C_a rho_air / rho) ~ 0.98 v0; it slows ever after and keeps
    its direction. Without the gas's force it keeps v0 exactly."""
    v0, rho = 0.5, 20.0
    scene = make_scene({"b": box(size=(0.01, 0.01, 0.01), position=(-0.01, 0.0, 0.0), density=rho,
                                 velocity=[v0, 0.0, 0.0])},
                       domain={"size": [0.08, 0.04, 0.04], "origin": [-0.04, -0.02, -0.02], "resolution": 16,
                               "gravity": [0.0, 0.0, 0.0]},
                       rigid={"gas_force": gas_force, "drag_coefficient": 0.0})
    sim, recs = run(scene, frames=4)
    vel = series(recs, "b", "velocity")
    if not gas_force:
        assert vel[:, 0] == pytest.approx(np.full(4, v0), rel=1e-6)
        return
    lost = 1.0 - vel[0, 0] / v0  # ~ C_a rho_air / rho for a small loss
    assert 0.3 * RHO_AIR / rho < lost < 1.2 * RHO_AIR / rho
    assert np.all(np.diff(vel[:, 0]) < 0) and vel[-1, 0] > 0.9 * v0
    assert np.abs(vel[:, 1:]).max() < 0.02 * v0  # no sideways push from a symmetric flow
    assert np.abs(sim.fluid.u.numpy()).max() > 0.1 * v0  # it moved the air


# --------------------------------------------------------------------------------------------------
# checkpoint and resume
# --------------------------------------------------------------------------------------------------

def test_a_free_body_resumes_bit_for_bit_from_a_checkpoint(tmp_path):
    """A resolved 1 cm box thrown into the air with the gas's force on (pressure and drag), landing
    on the ground in the second half: 6 frames straight against 3, a checkpoint, a fresh
    Simulation restored from it as ``firesim run --resume`` does (``rebuild`` from the saved
    structure, ``checkpoint.load``, ``restored``), and 3 more. The rigid state, the frame records'
    rigid statistics and the gas are bitwise equal."""
    scene = make_scene({"b": box(size=(0.01, 0.01, 0.01), position=(0.0, -0.002, 0.0), velocity=[0.3, -0.3, 0.0],
                                 angular_velocity=[0.0, 0.0, 2.0])},
                       domain={"resolution": 12}, rigid={"gas_force": True, "ground_height": -0.0125})
    a = Simulation(scene)
    for _ in range(3):
        a.advance_frame()
    path = str(tmp_path / "checkpoint.npz")
    checkpoint.save(path, a.states(), {"structure": json.dumps(a.structure(), sort_keys=True)})
    b = Simulation(scene)
    b.rebuild(json.loads(str(checkpoint.extras(checkpoint.read(path))["structure"])))
    checkpoint.load(path, b.states())
    b.restored()
    b.time, b.frame, b.substeps_total = a.time, a.frame, a.substeps_total
    for _ in range(3):
        ra = a.advance_frame()
        rb = b.advance_frame()
    assert ra["solids"]["b"]["rigid"]["touching"] == ["ground"]  # the contact came after the split
    ka, kb = a.coupler.rigid.state, b.coupler.rigid.state
    for field in ("body_q", "body_qd", "body_com"):
        assert np.array_equal(getattr(ka, field).numpy(), getattr(kb, field).numpy()), field
    for field in ("u", "v", "w", "pressure", "temperature"):
        assert np.array_equal(getattr(a.fluid, field).numpy(), getattr(b.fluid, field).numpy()), field
    assert np.abs(a.fluid.u.numpy()).max() > 0.01  # the body stirred the air: the gas comparison means something
    assert ra["solids"]["b"]["rigid"] == rb["solids"]["b"]["rigid"]
