"""Char: it insulates (two-layer conduction against the analytic solution), it stores heat as char
(one-step heat capacity), and the sub-grid flame's heat flux and cover (size and reach)."""
import math

import numpy as np
import pytest

from solid import ShapeSpec, SolidBody, SolidMaterial
from solid.flame import ANCHOR, jump_steps

DX = 2.5e-4
INERT = dict(pyrolysis_temperature=4000.0, ignition_temperature=4000.0)  # nothing pyrolyses


def _bar(device, length=0.004, **material):
    """A 4 mm x 0.5 mm x 0.5 mm bar along local x (16 x 2 x 2 cells), inert."""
    mat = SolidMaterial(**{**INERT, **material})
    return SolidBody(ShapeSpec(kind="box", size=(length, 2 * DX, 2 * DX)), mat, DX, device=device), mat


def test_char_insulates_two_layer_steady_state(device):
    """Steady conduction along a bar whose first 6 cells are char (k_char = 0.04) and the other 10
    wood (k = 0.12 W/(m K)), its end cells held at 600 K and 300 K by the gas (h = 1e6, all other
    faces insulated): the temperature is the analytic two-layer solution, linear in each layer
    with q = dT / (L_c / k_c + L_w / k_w) and the jump of slope k_w / k_c at the interface
    (L_c = 5.5 dx, L_w = 9.5 dx between the end cells' centres and the interface).

    Catches: char conducting like wood (the interface would sit at 490 K instead of 410 K), the
    conductivities not mixed by the char field, a wrong mean at the interface."""
    k_w, k_c = 0.12, 0.04
    b, mat = _bar(device, conductivity=k_w, char_conductivity=k_c, heat_transfer_coefficient=1.0e6,
                  density=100.0, specific_heat=1000.0)
    x = b.cell_centers()[..., 0]
    solid = b.phi.numpy() < 0.0
    xs = np.unique(np.round(x[solid] / DX, 3))
    i_lo, i_hi = xs.min(), xs.max()  # the end cells' centres [cells]
    xi = np.round(x / DX, 3)
    char = np.where(solid & (xi < i_lo + 6), 1.0, 0.0).astype(np.float32)
    b.char.assign(char)
    ends = solid & ((xi == i_lo) | (xi == i_hi))
    b.exposure.assign(np.where(ends, 1.0, 0.0).astype(np.float32))
    b.gas_temperature.assign(np.where(xi == i_lo, 600.0, 300.0).astype(np.float32))
    b.temperature.fill_(300.0)
    for _ in range(400):
        b.step(0.05)
    T = b.temperature.numpy()
    # the continuum solution between the end cells' centres (the end cells sit at the gas temperature
    # to within q / (h A) ~ 1e-3 K)
    L_c, L_w = 5.5 * DX, 9.5 * DX
    q = 300.0 / (L_c / k_c + L_w / k_w)
    t_int = 600.0 - q * L_c / k_c
    s = (xi - i_lo) * DX  # distance from the hot end's centre
    exact = np.where(s <= L_c, 600.0 - q * s / k_c, t_int - q * (s - L_c) / k_w)
    assert t_int == pytest.approx(409.6, abs=0.1)
    np.testing.assert_allclose(T[solid], exact[solid], atol=0.3)
    # without the char's conductivity the same bar would be linear: far from this profile
    linear = 600.0 - 300.0 * s / (15 * DX)
    assert np.abs(linear[solid] - exact[solid]).max() > 70.0


def test_char_heat_capacity_one_step(device):
    """A fully charred bar (char: char_fraction * density * char_specific_heat = 0.2 * 450 * 1100
    J/(m^3 K), 8.6 times less than the wood's) in 1000 K gas, negligible conduction: each surface cell
    moves point-implicitly to (C T0 + H T_gas) / (C + H), C = C_char dx^3 / dt, H = h A.

    Catches: char storing heat like wood (each cell would warm 8.6 times less), or its heat capacity
    not mixed by the char field."""
    b, mat = _bar(device, conductivity=1.0e-6, char_conductivity=1.0e-6, heat_transfer_coefficient=50.0)
    solid = b.phi.numpy() < 0.0
    b.char.assign(np.where(solid, 1.0, 0.0).astype(np.float32))
    b.gas_temperature.fill_(1000.0)
    b.temperature.fill_(300.0)
    dt = 0.01
    assert b.conduction_substeps(dt) == 1
    b.step(dt)
    area = b.surface_area.numpy().astype(np.float64)
    C = 0.2 * 450.0 * 1100.0 * DX ** 3 / dt
    assert mat.char_heat_capacity == pytest.approx(0.2 * 450.0 * 1100.0)
    H = 50.0 * area
    expect = (C * 300.0 + H * 1000.0) / (C + H)
    T = b.temperature.numpy()
    np.testing.assert_allclose(T[solid], expect[solid], rtol=1e-5)
    assert (T[solid] - 300.0).min() > 5.0  # [K]: as wood they would warm by < 1 K


def test_flame_heat_flux_size(device):
    """The sub-grid flame's flux F h_f (T_f - T) into a cold bar fully covered by the gas flame
    (gas_flame = 1), with no convection and negligible conduction: one step moves each surface cell
    to (C T0 + H_f T_f) / (C + H_f), H_f = h_f A; with no gas flame and nothing burning it does
    nothing.

    Catches: the term dropped, its sign flipped, h_f or T_f lost, the cover not applied."""
    hf, tf = 60.0, 1700.0
    for flame in (1.0, 0.0):
        b, mat = _bar(device, conductivity=1.0e-6, char_conductivity=1.0e-6, heat_transfer_coefficient=0.0,
                      flame_heat_transfer_coefficient=hf, flame_temperature=tf)
        b.gas_flame.fill_(flame)
        b.temperature.fill_(300.0)
        dt = 0.01
        b.step(dt)
        solid = b.phi.numpy() < 0.0
        T = b.temperature.numpy()
        if flame == 0.0:
            np.testing.assert_array_equal(T[solid], np.float32(300.0))
            continue
        area = b.surface_area.numpy().astype(np.float64)
        C = mat.density * mat.specific_heat * DX ** 3 / dt
        H = hf * area
        np.testing.assert_allclose(T[solid], ((C * 300.0 + H * tf) / (C + H))[solid], rtol=1e-5)
        assert (T[solid] - 300.0).min() > 1.0


@pytest.mark.parametrize("cover", [1.0, 0.5])
def test_flame_cover_partitions_the_surface(device, cover):
    """Where the sub-grid flame covers a share F of a surface cell, that share exchanges with the
    flame and only the rest with the resolved gas: one step moves each surface cell to
    (C T0 + (1 - F) H T_g + F H_f T_f) / (C + (1 - F) H + F H_f), H = h A, H_f = h_f A (the gas
    cold, 300 K, below the wood at 500 K; no radiation, negligible conduction).

    Catches: the flame's flux added on top of the convection to the cold gas (the covered wood
    would keep losing heat to a gas the flame displaces), the partition dropped or inverted."""
    h, hf, tf, tg, t0 = 80.0, 40.0, 1700.0, 300.0, 500.0
    b, mat = _bar(device, conductivity=1.0e-6, char_conductivity=1.0e-6, heat_transfer_coefficient=h,
                  emissivity=0.0, flame_heat_transfer_coefficient=hf, flame_temperature=tf)
    b.gas_flame.fill_(cover)
    b.gas_temperature.fill_(tg)
    b.temperature.fill_(t0)
    dt = 0.01
    b.step(dt)
    solid = b.phi.numpy() < 0.0
    T = b.temperature.numpy()
    area = b.surface_area.numpy().astype(np.float64)
    C = mat.density * mat.specific_heat * DX ** 3 / dt
    H, Hf = h * area, hf * area
    want = (C * t0 + (1 - cover) * H * tg + cover * Hf * tf) / (C + (1 - cover) * H + cover * Hf)
    np.testing.assert_allclose(T[solid], want[solid], rtol=1e-5)
    additive = (C * t0 + H * tg + cover * Hf * tf) / (C + H + cover * Hf)
    surf = solid & (area > 0)
    assert np.all(T[surf] - additive[surf] > 0.05)


@pytest.mark.parametrize("reach,wind,ub,upx,conc", [
    (0.001, 0.0, 0.0, 0.0, 0.0), (0.003, 0.0, 0.0, 0.0, 0.006),  # still gas
    (0.003, 0.2, 0.0, 0.0, 0.006), (0.003, -0.2, 0.0, 0.0, 0.006),  # resolved flow: opposed, concurrent
    (0.003, 0.0, 0.4, -0.5, 0.0), (0.003, 0.0, 0.4, -0.5, 0.006), (0.001, 0.0, 0.4, -0.5, 0.006),  # climbing
    (0.003, 0.0, 0.4, 0.5, 0.006), (0.003, 0.1, 0.4, -0.5, 0.006)])  # descending; climbing against a wind
def test_flame_cover_reaches_attachment_length_from_burning_cells(device, reach, wind, ub, upx, conc):
    """A 10 mm stick burning (800 K, above ignition, gas flame 0.1 >= ANCHOR next to it) over its
    last 2 mm, cold elsewhere and with no gas flame: the flame's cover of each surface cell is
    clamp(1 - d / L, 0, 1), d the distance to the nearest burning cell's centre; 0 beyond L. In
    still gas L is the attachment length; gas flowing along +x at ``wind`` m/s toward the burning
    part (opposed to the spread) shortens it to L / (1 + |u| L / alpha); the sub-grid flame's own
    buoyant flow ``flame_buoyant_speed`` along up (``gas_up``, told here as the coupling would: up
    toward -x, the spread's way, is a stick whose head points down) lengthens it where the spread
    climbs to min(L (1 + u L / alpha), flame_concurrent_reach), u = ub (up . s) + min(wind . s, 0)
    for the spread direction s = (x - q) / d, up and wind taken along the surface (their parts
    along the cell's outward normal removed). A resolved flow along the spread (wind < 0) leaves L.

    Catches: a cover that ignores the burning cells (jump flooding broken, or not flooded as far as
    the concurrent reach), reaches too far or not far enough, needs no gas flame to stand on, an
    opposed flow that lengthens the reach (sign) or leaves it, a climbing spread that shortens it,
    leaves it or passes its bound, a resolved concurrent flow that lengthens it."""
    alpha = 2.0e-4
    mat = SolidMaterial(flame_heat_transfer_coefficient=40.0, flame_attachment_length=reach,
                        flame_gas_diffusivity=alpha, flame_concurrent_reach=conc, flame_buoyant_speed=ub)
    b = SolidBody(ShapeSpec(kind="box", size=(0.01, 0.001, 0.001)), mat, DX, device=device)
    x = b.cell_centers()[..., 0]
    hot = x > 0.003
    b.temperature.assign(np.where(hot, 800.0, 293.15).astype(np.float32))
    b.gas_flame.assign(np.where(hot, 0.1, 0.0).astype(np.float32))
    b.gas_velocity.fill_((wind, 0.0, 0.0))
    b.gas_up.fill_((upx, float(np.sqrt(1.0 - upx * upx)), 0.0))
    assert 0.1 >= ANCHOR
    b.step(1.0e-4)
    cover = b.scratch.flame_cover.numpy()
    area = b.surface_area.numpy()
    solid = b.phi.numpy() < 0.0
    burning = solid & hot & (b.pyrolysis_rate.numpy() > 0.0)
    assert burning.sum() > 0
    centres = b.cell_centers()
    seeds = centres[burning]
    surf = area > 0
    pts = centres[surf]
    dist = np.linalg.norm(pts[:, None, :] - seeds[None, :, :], axis=2)
    near = np.argmin(dist, axis=1)
    d = dist[np.arange(len(pts)), near]
    r = pts - seeds[near]
    up = np.array([upx, np.sqrt(1.0 - upx * upx), 0.0])
    s = r / np.where(d > 0, d, 1.0)[:, None]
    # both flows along the surface: their parts along the outward normal (central differences of phi) removed
    n = _normals(b.phi.numpy())[surf]
    up_t = up[None, :] - (n @ up)[:, None] * n
    v = np.array([wind, 0.0, 0.0])
    v_t = v[None, :] - (n @ v)[:, None] * n
    u = np.where(d > 0, ub * np.sum(s * up_t, axis=1) + np.minimum(np.sum(s * v_t, axis=1), 0.0), 0.0)
    L = np.where(u < 0.0, reach / np.maximum(1.0 - u * reach / alpha, 1.0),
                 np.minimum(reach * (1.0 + u * reach / alpha), max(conc, reach)))
    expect = np.maximum(np.clip(1.0 - d / L, 0.0, 1.0), np.where(hot[surf], 0.1, 0.0))
    np.testing.assert_allclose(cover[surf], expect, atol=1e-5)
    climbs = ub * -upx - max(wind, 0.0) > 0.0  # the spread (-x) climbs against any opposed wind
    far = max(reach, conc) if climbs else reach
    assert cover[surf & (x < 0.003 - far - DX)].max() == 0.0
    if wind > 0.0 and ub == 0.0:  # opposed: the reach is 4 times shorter (u L / alpha = 3)
        assert cover[surf & (x < 0.003 - reach / 3.0)].max() == 0.0
    if upx > 0.0:  # descending: the flame's buoyant flow opposes it (u L / alpha = 3 along the axis)
        assert cover[surf & (x < 0.003 - reach / 3.0)].max() == 0.0
    if climbs and conc > reach:  # concurrent: the flame lies beyond L (at most conc)
        assert cover[surf & (x < 0.003 - reach - DX)].max() > 0.0
    assert np.count_nonzero(cover[surf & ~hot] > 0.0) > 0
    # no gas flame: nothing to stand on, no cover
    b2 = SolidBody(ShapeSpec(kind="box", size=(0.01, 0.001, 0.001)), mat, DX, device=device)
    b2.temperature.assign(np.where(hot, 800.0, 293.15).astype(np.float32))
    b2.step(1.0e-4)
    assert b2.scratch.flame_cover.numpy().max() == 0.0


def _normals(phi):
    """The outward unit normals of ``solid.levelset.outward_normal``: central differences of phi,
    one-sided at the grid's edge."""
    g = np.zeros(phi.shape + (3,))
    for a in range(3):
        hi = np.take(phi, np.minimum(np.arange(phi.shape[a]) + 1, phi.shape[a] - 1), axis=a)
        lo = np.take(phi, np.maximum(np.arange(phi.shape[a]) - 1, 0), axis=a)
        g[..., a] = hi - lo
    n = np.linalg.norm(g, axis=-1, keepdims=True)
    return np.where(n > 0, g / np.where(n > 0, n, 1.0), 0.0)


def test_the_underside_under_a_burning_top_keeps_its_attachment(device):
    """A horizontal 10 mm bar (1 mm square, up +y) whose upper half burns over its last 2 mm, with the
    sub-grid flame's buoyant flow (0.4 m/s) and air rising onto it from below (0.2 m/s): the
    underside's nearest anchors are the burning cells above it, straight up, but neither flow runs
    along the underside (both rise onto it), so its attachment keeps the still-gas reach L (cover
    1 - d / L), while on the vertical sides, where the buoyant flow runs up along the surface
    against a spread that descends from the top, it is shorter.

    Catches: the flows taken in 3-D instead of along the surface, which cut the underside's reach
    to L / (1 + 0.6 L / alpha) (0.12 of L) and its cover to 0 a millimetre below the top (the shipped
    match's underside then stopped burning after 9 s); the tangential part dropped on the sides."""
    reach, alpha = 0.003, 2.0e-4
    mat = SolidMaterial(flame_heat_transfer_coefficient=40.0, flame_attachment_length=reach,
                        flame_gas_diffusivity=alpha, flame_buoyant_speed=0.4)
    b = SolidBody(ShapeSpec(kind="box", size=(0.01, 0.001, 0.001)), mat, DX, device=device)
    c = b.cell_centers()
    x, y = c[..., 0], c[..., 1]
    hot = (x > 0.003) & (y > 0.0)
    b.temperature.assign(np.where(hot, 800.0, 293.15).astype(np.float32))
    b.gas_flame.assign(np.where(hot, 0.1, 0.0).astype(np.float32))
    b.gas_velocity.fill_((0.0, 0.2, 0.0))
    b.gas_up.fill_((0.0, 1.0, 0.0))
    b.step(1.0e-4)
    cover = b.scratch.flame_cover.numpy()
    surf = b.surface_area.numpy() > 0
    solid = b.phi.numpy() < 0.0
    burning = solid & hot & (b.pyrolysis_rate.numpy() > 0.0)
    n = _normals(b.phi.numpy())
    seeds = c[burning]
    under = surf & (n[..., 1] < -0.9) & (x > 0.0045) & (x < 0.0055)  # the bottom face under the burning top
    side = surf & (np.abs(n[..., 2]) > 0.9) & (y < 0.0) & (x > 0.0045) & (x < 0.0055)  # the lower sides
    assert under.sum() > 0 and side.sum() > 0
    for sel in (under, side):
        d = np.linalg.norm(c[sel][:, None, :] - seeds[None, :, :], axis=2).min(axis=1)
        still = np.clip(1.0 - d / reach, 0.0, 1.0)
        if sel is under:
            assert d.min() > 0.4e-3
            np.testing.assert_allclose(cover[sel], still, atol=1e-5)
            assert cover[sel].min() > 0.5
        else:
            assert np.all(cover[sel] < still - 0.05)


def test_jump_steps_cover_the_reach():
    assert jump_steps(0.0, DX) == []
    steps = jump_steps(0.003, DX)  # 12 cells
    assert steps == [16, 8, 4, 2, 1, 1] and sum(steps[:-1]) >= math.ceil(0.003 / DX)


@pytest.mark.parametrize("share", [1.0, 0.25])
def test_flame_attachment_underside_share(device, share):
    """The same burning stick, its surface cells told (as the coupling would) that they face up
    (cosine +1), sideways (0) or down (-1) by the sign of their local y: the attachment a cell
    facing down receives is ``flame_underside_share`` of what the same cell would get facing up;
    sideways and upward faces keep all of it; share 1 treats all faces alike.

    Catches: the share ignored, applied to upward faces, its sense reversed (1 - share), or applied
    to the gas flame's own cover."""
    mat = SolidMaterial(flame_heat_transfer_coefficient=40.0, flame_attachment_length=0.003,
                        flame_underside_share=share)
    covers = {}
    for facing in (1.0, 0.0, -1.0):
        b = SolidBody(ShapeSpec(kind="box", size=(0.01, 0.001, 0.001)), mat, DX, device=device)
        x = b.cell_centers()[..., 0]
        hot = x > 0.003
        b.temperature.assign(np.where(hot, 800.0, 293.15).astype(np.float32))
        b.gas_flame.assign(np.where(hot, 0.1, 0.0).astype(np.float32))
        b.surface_up.fill_(facing)
        b.step(1.0e-4)
        covers[facing] = b.scratch.flame_cover.numpy()
        surf = b.surface_area.numpy() > 0
        cold = surf & ~hot
    up, side, down = covers[1.0], covers[0.0], covers[-1.0]
    assert up[cold].max() > 0.5
    np.testing.assert_array_equal(side, up)
    np.testing.assert_allclose(down[cold], share * up[cold], rtol=1e-6, atol=1e-7)
    # the gas flame's own cover (0.1 on the burning part) is not scaled
    np.testing.assert_allclose(down[surf & hot], np.maximum(up[surf & hot] * share, 0.1), atol=1e-6)
