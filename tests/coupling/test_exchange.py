"""The exchange between the worlds: fuel books, geometry of the bent solid, heat through the fluid."""
import math

import numpy as np
import pytest
import warp as wp

from sim.scene import scene_from_dict
from sim.simulation import Simulation


def match_scene(device, **extra):
    data = {
        "device": device,
        "domain": {"size": [0.06, 0.0325, 0.0325], "origin": [-0.00625, -0.01625, -0.01625], "resolution": 24},
        "time": {"fps": 30, "frames": 6, "cfl": 2.0, "max_substeps": 6},
        "ffd": {"kind": "stick", "segments": 10, "alpha": 2e-3},
        "solids": {"match": {
            "cell_size": 0.0005,
            "shape": {"kind": "match", "length": 0.04, "width": 0.002, "head_radius": 0.0015,
                      "head_length": 0.004},
            "pose": {"kind": "held", "held_end": "tail"},
            "material": {"heat_transfer_coefficient": 80.0},
        }},
        "ignition": {"lighter": {"center": [0.038, 0.0, 0.0], "size": [0.008, 0.006, 0.006],
                                 "temperature": 1400.0, "solid_temperature": 800.0, "start": 0.0, "end": 1.0}},
    }
    for k, v in extra.items():
        data[k] = v
    return scene_from_dict(data)


def test_fuel_injected_equals_mass_lost_times_yield_every_frame(device):
    sim = Simulation(match_scene(device))
    released = []
    for _ in range(6):
        rec = sim.advance_frame()
        s = rec["solids"]["match"]
        assert s["mass"] == pytest.approx(s["mass_initial"] - s["mass_lost_total"], rel=1e-9, abs=1e-15)
        released.append(s["fuel_released_total"])
        assert s["fuel_injected_total"] == pytest.approx(s["fuel_released_total"], rel=1e-6)
        assert rec["fluid"]["fuel_injected_total"] == s["fuel_injected_total"]
    assert released[-1] > 0.0  # it burnt
    assert all(b >= a for a, b in zip(released, released[1:]))


def _bend_lattice(cs, angle_total):
    """Bend the stick lattice into an arc about +z (tail fixed at x = 0) by writing its vertices."""
    lat = cs.proxy.lattice
    rest = lat.rest_np.astype(np.float64)
    L = lat.hi[0] - lat.lo[0]
    s = (rest[:, 0] - lat.lo[0]) / L  # 0 at the tail, 1 at the head
    theta = s * angle_total
    r = L / angle_total
    # the stick's axis follows a circle of radius r curving toward +y; offsets across it keep their y/z
    y0 = rest[:, 1]
    x = lat.lo[0] + (r - y0) * np.sin(theta)
    y = r - (r - y0) * np.cos(theta)
    out = np.stack([x, y, rest[:, 2]], axis=1).astype(np.float32)
    lat.deformed.assign(wp.array(out, dtype=wp.vec3, device="cpu"))
    wp.copy(cs.previous_vertices, lat.deformed)
    cs.proxy.tetmap.update()
    return out


def test_fluid_sees_the_bent_match_where_it_is(device):
    sim = Simulation(match_scene(device, ignition={}))
    cs = sim.coupler.solids["match"]
    sim.coupler.pre_fluid(0.01, 0.0)
    straight = sim.fluid.solid.numpy().copy()  # numpy() is a view on the CPU
    centers = sim.grid.cell_centers()
    occ = centers[straight > 0.5]
    assert len(occ) > 0 and np.abs(occ[:, 1]).max() < 0.003  # along the x axis
    _bend_lattice(cs, math.pi / 2)  # a quarter circle: the head now points up (+y)
    sim.coupler.pre_fluid(0.01, 0.0)
    bent = sim.fluid.solid.numpy()
    occ = centers[bent > 0.5]
    assert len(occ) > 0
    # cells far up the +y axis are solid now, and the straight match's head region is free
    assert occ[:, 1].max() > 0.01
    head_straight = (np.abs(centers[..., 0] - 0.03) < 0.002) & (np.abs(centers[..., 1]) < 0.001) & \
                    (np.abs(centers[..., 2]) < 0.001)
    assert straight[head_straight].max() > 0.5 and bent[head_straight].max() < 0.5
    # the world level set follows: negative at the bent head's world position
    phi = cs.world_phi.numpy()
    assert phi[bent > 0.5].max() < 0.0 and phi[head_straight].min() > 0.0
    # the world mesh follows the bent lattice
    verts, faces, temp, char = sim.coupler.world_mesh("match")
    assert verts[:, 1].max() > 0.015 and len(faces) > 0 and len(temp) == len(verts)


def test_heat_travels_between_distant_parts_of_a_u_bent_match_through_the_fluid(device):
    """Bent into a U, the match's head lies 2.5 cm above its tail. Hot gas made at the tail rises
    through the world-space fluid and heats the head, 4 cm away along the stick; a straight match's
    head, out of the plume, stays at ambient. No special case: only the forward map places the head."""
    heads = {}
    for shape in ("straight", "u"):
        scene = match_scene(device, ignition={},
                            domain={"size": [0.06, 0.05, 0.0325], "origin": [-0.00625, -0.01625, -0.01625],
                                    "resolution": 24},
                            ffd={"enabled": False, "kind": "stick", "segments": 10})
        sim = Simulation(scene)
        cs = sim.coupler.solids["match"]
        body = cs.body
        if shape == "u":
            _bend_lattice(cs, math.pi)
        dt = 2.5e-3
        for _ in range(40):
            sim.fluid.apply_hot_region((-0.004, -0.004, -0.004), (0.006, 0.004, 0.004), 1200.0)
            sim.coupler.pre_fluid(dt, 0.0)
            sim.fluid.step(dt)
            sim.coupler.post_fluid(dt, 0.0)
        gas = body.gas_temperature.numpy()
        xc = body.cell_centers()[..., 0]
        near = np.abs(body.phi.numpy()) < 2 * body.dx
        assert gas[near & (xc < 0.004)].max() > 800.0  # the tail sits in the hot gas either way
        heads[shape] = float(gas[near & (xc > 0.034)].max())
    assert heads["straight"] < 300.0
    assert heads["u"] > 400.0


@pytest.mark.parametrize("tau", [0.0, 0.004])
def test_lit_volatiles_heat_the_gas_at_the_material_rate(device, tau):
    """Volatiles from a surface at or above its ignition temperature heat the gas cells they enter
    toward the surface temperature: by the fraction 1 - exp(-dt / volatile_heating_time) of the
    difference in one substep, or all the way with 0 s (a hold). Set-up: the match's surface held
    at 800 K (above its 623 K ignition temperature) and losing mass everywhere, the gas at 300 K;
    one fuel injection of one substep (dt = 2 ms). Every gas cell that received fuel must sit at
    300 + 500 f K, each once, however many solid cells feed it; the others stay at 300 K.

    Catches: the rate's size or sign wrong (f = exp(-dt/tau), or a cell heated once per feeding
    solid cell), the hold lost (tau = 0 not reaching 800 K)."""
    sim = Simulation(match_scene(device, solids={"match": {
        "cell_size": 0.0005,
        "shape": {"kind": "match", "length": 0.04, "width": 0.002, "head_radius": 0.0015, "head_length": 0.004},
        "pose": {"kind": "held", "held_end": "tail"},
        "material": {"heat_transfer_coefficient": 80.0, "volatile_heating_time": tau},
        "head_material": {"volatile_heating_time": tau}}}))
    c = sim.coupler
    cs = c.solids["match"]
    body = cs.body
    dt = 0.002
    c.pre_fluid(dt, 0.0)  # the geometry: which fluid cells are solid
    body.temperature.fill_(800.0)
    body.fuel_released.assign(np.where(body.phi.numpy() < 0.0, 1e-12, 0.0).astype(np.float32))
    sim.fluid.temperature.fill_(300.0)
    sim.fluid.fuel.zero_()
    c._inject_and_deform(cs, dt)
    T = sim.fluid.temperature.numpy()
    fed = (sim.fluid.fuel.numpy() > 0.0) & (sim.fluid.solid.numpy() <= 0.5)
    assert fed.sum() > 10
    f = 1.0 if tau == 0.0 else 1.0 - math.exp(-dt / tau)
    np.testing.assert_allclose(T[fed], 300.0 + 500.0 * f, rtol=1e-5)
    np.testing.assert_allclose(T[~fed & (sim.fluid.solid.numpy() <= 0.5)], 300.0)


def test_fuel_enters_the_gas_cell_of_its_release_point(device):
    """Each solid cell's fuel goes into the one gas cell that holds its release point, one fluid
    cell outside its surface point: so every gas cell that receives fuel has its centre within
    dx (1 + sqrt(3) / 2) of the surface (its world mesh's vertices, within a solid cell of it), and
    the mass is exact. Catches: the trilinear splat of the releases up to a5c8c95, which put fuel into cells up
    to dx (1 + sqrt(3)) away, a cell ahead of the burning wood (docs/physics.md)."""
    sim = Simulation(match_scene(device, solids={"match": {
        "cell_size": 0.0005,
        "shape": {"kind": "match", "length": 0.04, "width": 0.002, "head_radius": 0.0015, "head_length": 0.004},
        "pose": {"kind": "held", "held_end": "tail"}}}))
    c = sim.coupler
    cs = c.solids["match"]
    body = cs.body
    dt = 0.002
    c.pre_fluid(dt, 0.0)
    released = np.where(body.phi.numpy() < 0.0, 1e-12, 0.0).astype(np.float32)
    body.fuel_released.assign(released)
    sim.fluid.fuel.zero_()
    c._inject_and_deform(cs, dt)
    dx = sim.grid.dx
    fuel = sim.fluid.fuel.numpy()
    fed = fuel > 0.0
    assert fed.sum() > 10
    g = sim.grid
    centres = np.asarray(g.origin) + (np.argwhere(fed) + 0.5) * dx
    verts = c.world_surface("match").vertices
    near = np.sqrt(((centres[:, None, :] - verts[None, :, :]) ** 2).sum(-1)).min(axis=1)
    assert near.max() <= dx * (1.0 + 0.5 * np.sqrt(3.0)) + body.dx, near.max() / dx
    assert fuel.sum() * dx ** 3 == pytest.approx(float(released.astype(np.float64).sum()), rel=1e-4)


def test_fuel_on_a_fluid_cell_face_is_split_so_a_mirror_symmetric_match_feeds_symmetric_cells(device):
    """match_bend's grids are mirror-symmetric about z = 0, and two of the match's solid cell centres
    per row (x = 9 and 39 mm) fall on fluid cell faces: the release points there are split evenly
    between the cells on either side, so the fuel the match releases fills a mirror-symmetric field.
    Catches: floor() alone, which puts such a point on one side by round-off and, at the head,
    feeds 3 % more fuel into one side's cell than into its mirror, a seed the flame then grows
    into a sideways bend."""
    from sim import load_scene

    scene = load_scene("scenes/match_bend.toml", ["domain.resolution=40"])
    sim = Simulation(scene, device=device)
    c = sim.coupler
    cs = c.solids["match"]
    body = cs.body
    c.pre_fluid(0.001, 0.0)
    phi = body.phi.numpy()
    assert np.abs(phi - phi[:, :, ::-1]).max() < 1e-8  # the solid grid is symmetric too
    released = np.where(phi < 0.5 * body.dx, 1e-12, 0.0).astype(np.float32)
    body.fuel_released.assign(released)
    sim.fluid.fuel.zero_()
    c._inject_and_deform(cs, 0.001)
    fuel = sim.fluid.fuel.numpy()
    assert fuel.max() > 0.0
    np.testing.assert_allclose(fuel, fuel[:, :, ::-1], rtol=0.0, atol=1e-5 * fuel.max())
    dx = sim.grid.dx
    assert fuel.sum() * dx ** 3 == pytest.approx(float(released.astype(np.float64).sum()), rel=1e-4)


@pytest.mark.parametrize("gravity,bend", [((0.0, -9.81, 0.0), False), ((0.0, 0.0, -9.81), False),
                                          ((0.0, -9.81, 0.0), True)])
def test_surface_up_is_the_world_normals_cosine_with_up(device, gravity, bend):
    """The coupling tells each near-surface cell of a match the cosine between its outward normal in
    the world and up (against the scene's gravity): the straight stick's top face (local +y) reads
    +1 with gravity along -y, its bottom -1, its sides 0; with gravity along -z the local +z face is
    the top. Bent into a quarter circle (the head pointing up), the head's +x end face turns up while
    the tail's stays sideways: the normal is carried through the FFD.

    Catches: the cosine taken in local space (no FFD, no pose), against gravity instead of up (sign),
    or a fixed up axis."""
    sim = Simulation(match_scene(device, ignition={}, domain={
        "size": [0.06, 0.0325, 0.0325], "origin": [-0.00625, -0.01625, -0.01625], "resolution": 24,
        "gravity": list(gravity)}))
    cs = sim.coupler.solids["match"]
    if bend:
        _bend_lattice(cs, math.pi / 2)
    sim.coupler.pre_fluid(0.01, 0.0)
    sim.coupler._sample_heat(cs)
    body = cs.body
    up = body.surface_up.numpy()
    phi = body.phi.numpy()
    c = body.cell_centers()
    dx = body.dx
    shell = (phi < 0.0) & (phi > -dx)  # the solid's outermost cells
    ax = 1 if gravity[1] != 0.0 else 2
    other = 3 - ax
    mid = shell & (c[..., 0] > 0.005) & (c[..., 0] < 0.02)  # the stick, away from both ends
    side_extent = np.abs(c[..., other])
    # 4 x 4 cells across the 2 mm stick: the middle two of each face
    top = mid & (c[..., ax] > 0.0) & (side_extent < dx)
    bottom = mid & (c[..., ax] < 0.0) & (side_extent < dx)
    side = mid & (np.abs(c[..., ax]) < dx) & (side_extent > dx)
    assert top.sum() > 0 and bottom.sum() > 0 and side.sum() > 0
    if not bend:
        assert up[top].min() > 0.9 and up[bottom].max() < -0.9
        assert np.abs(up[side]).max() < 0.1
    else:
        # the head end (local +x face) points up in the bent world; the tail end's face points along -x
        end = shell & (c[..., 0] > c[..., 0][phi < 0].max() - 0.5 * dx) & (np.abs(c[..., 1]) < dx) & \
            (np.abs(c[..., 2]) < dx)
        tail = shell & (c[..., 0] < c[..., 0][phi < 0].min() + 0.5 * dx) & (np.abs(c[..., 1]) < dx) & \
            (np.abs(c[..., 2]) < dx)
        assert end.sum() > 0 and tail.sum() > 0
        assert up[end].mean() > 0.8
        assert np.abs(up[tail]).max() < 0.2


@pytest.mark.parametrize("tilt", [0.0, -30.0, 30.0])
def test_gas_up_is_up_in_the_solids_frame(device, tilt):
    """The coupling tells every near-surface cell of a match the unit vector against gravity in the
    match's local frame: (0, 1, 0) for a level match in a -y gravity; held turned by ``tilt`` degrees
    about +z (positive lifts the head, local +x), up in its frame is (sin tilt, cos tilt, 0), so the
    sub-grid flame's buoyant flow climbs toward the tail (-x) when the head points down.

    Catches: up left in world coordinates (the tilt ignored), turned the wrong way (head up and down
    swapped), or not set (zero: no buoyant term)."""
    pose = {"kind": "held", "held_end": "tail", "rotation": [0.0, 0.0, 1.0, tilt]}
    sim = Simulation(match_scene(device, ignition={}, solids={"match": {
        "cell_size": 0.0005,
        "shape": {"kind": "match", "length": 0.04, "width": 0.002, "head_radius": 0.0015, "head_length": 0.004},
        "pose": pose, "material": {"heat_transfer_coefficient": 80.0}}}))
    cs = sim.coupler.solids["match"]
    sim.coupler.pre_fluid(0.01, 0.0)
    sim.coupler._sample_heat(cs)
    body = cs.body
    near = body.phi.numpy() <= 2.0 * body.dx
    g = body.gas_up.numpy()[near]
    a = math.radians(tilt)
    np.testing.assert_allclose(g, np.broadcast_to([math.sin(a), math.cos(a), 0.0], g.shape), atol=1e-6)
