"""The rigid-body coupling's kernels on their own, against sums done by hand: the gas pressure's
force and torque on a resolved solid (``coupling.rigid.pressure_force``), the force and torque
handed to Newton (``solid.rigid.finish_force``) and the mass properties from the accumulated
moments (``solid.rigid.finish_mass``). What they do inside a running scene (drag against the
terminal-velocity law, added mass, contacts) is tests/solid/test_rigid.py's."""
import numpy as np
import pytest
import warp as wp

from coupling import rigid as KR
from solid import rigid as SR
from solid.rigid import MOMENTS


def _block(shape, lo, hi):
    """Occupancy 1 on the cells [lo, hi) of a grid of ``shape``, 0 elsewhere; world_phi -1 / +1."""
    occ = np.zeros(shape, dtype=np.float32)
    occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = 1.0
    return occ, np.where(occ > 0.5, -1.0, 1.0).astype(np.float32)


def _pressure_force(occ, phi, p, origin, dx, pose_origin):
    nx, ny, nz = occ.shape
    acc = wp.zeros((1, 6), dtype=float, device="cpu")
    pose_v = wp.array(np.array([pose_origin, [0, 0, 0], [0, 0, 0]], dtype=np.float32), dtype=wp.vec3, device="cpu")
    wp.launch(KR.pressure_force, nx * ny * nz,
              [wp.vec3(*origin), float(dx), nx, ny, nz, wp.array(occ, dtype=float, device="cpu"),
               wp.array(phi, dtype=float, device="cpu"), wp.array(p, dtype=float, device="cpu"), pose_v, 0, acc],
              device="cpu")
    a = acc.numpy()[0].astype(np.float64)
    return a[:3], a[3:]


def test_pressure_force_of_a_uniform_and_a_linear_pressure_field():
    """A 2 x 3 x 2-cell block of resolved solid in a 8^3 grid (dx = 1 cm). A uniform pressure
    pushes equally on every face: no net force or torque. A pressure falling with height,
    p = p0 - G y, pushes up: each face takes the pressure of the gas cell beyond it, so the block
    feels (p(below) - p(above)) A = G (H + dx) A along +y (the gas cells' centres are H + dx
    apart), with the torque (c - o) x F about the pose origin o, c the block's centre."""
    shape, dx, origin = (8, 8, 8), 0.01, np.array([-0.04, -0.03, -0.02])
    lo, hi = (2, 3, 4), (4, 6, 6)
    occ, phi = _block(shape, lo, hi)
    # a cell that is only partly solid (occupancy 0.5 or less) is not resolved: no force from it
    occ[6, 6, 6] = 0.5
    phi[6, 6, 6] = -1.0
    o = np.array([0.003, -0.002, 0.001])
    F, tau = _pressure_force(occ, phi, np.full(shape, 40.0, dtype=np.float32), origin, dx, o)
    assert np.abs(F).max() < 1e-5 and np.abs(tau).max() < 1e-7
    Gp, p0 = 2000.0, 30.0  # Pa/m, Pa
    y = origin[1] + (np.arange(shape[1]) + 0.5) * dx
    p = np.broadcast_to((p0 - Gp * y)[None, :, None], shape).astype(np.float32).copy()
    F, tau = _pressure_force(occ, phi, p, origin, dx, o)
    A = (hi[0] - lo[0]) * (hi[2] - lo[2]) * dx * dx
    H = (hi[1] - lo[1]) * dx
    assert F[1] == pytest.approx(Gp * (H + dx) * A, rel=1e-4)
    assert abs(F[0]) < 1e-6 and abs(F[2]) < 1e-6
    c = origin + 0.5 * (np.array(lo) + np.array(hi)) * dx
    assert tau == pytest.approx(np.cross(c - o, F), rel=1e-3, abs=1e-8)
    # the same field reversed (pressure rising with height) pushes down
    F2, _ = _pressure_force(occ, phi, (2 * p0 - p).astype(np.float32), origin, dx, o)
    assert F2[1] == pytest.approx(-F[1], rel=1e-4)


def test_pressure_on_faces_at_the_domain_boundary_is_not_counted():
    """A block touching the domain's low-y face gets no push through it (there is no gas cell
    there): a uniform pressure then lifts nothing but pushes it down with p A on its top."""
    shape, dx = (6, 6, 6), 0.01
    occ, phi = _block(shape, (2, 0, 2), (4, 2, 4))
    F, _ = _pressure_force(occ, phi, np.full(shape, 10.0, dtype=np.float32), (0.0, 0.0, 0.0), dx, (0.0, 0.0, 0.0))
    assert F[1] == pytest.approx(-10.0 * 4 * dx * dx, rel=1e-5)
    assert abs(F[0]) < 1e-6 and abs(F[2]) < 1e-6


def _quat_z(angle):
    return (0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2))  # Warp's (x, y, z, w)


def test_finish_force_moves_the_torque_to_the_centre_of_mass():
    """The coupling sums the force F and its torque about the body frame's origin; Newton wants the
    torque about the centre of mass c: tau_c = tau_o - (R c) x F, R the body's rotation. With
    gas_force off (on = 0) both are zero."""
    F = np.array([0.3, -1.2, 0.5])
    tau_o = np.array([0.01, 0.02, -0.03])
    c_body = np.array([0.02, 0.001, -0.003])
    angle = 0.7
    R = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    acc = wp.array(np.concatenate([F, tau_o])[None].astype(np.float32), dtype=float, device="cpu")
    body_q = wp.array([wp.transform(wp.vec3(0.1, 0.2, 0.3), wp.quat(*_quat_z(angle)))], dtype=wp.transform,
                      device="cpu")
    body_com = wp.array([wp.vec3(*c_body)], dtype=wp.vec3, device="cpu")
    for on in (1, 0):
        out = wp.zeros(1, dtype=wp.spatial_vector, device="cpu")
        wp.launch(SR.finish_force, 1, [acc, body_q, body_com, on, out], device="cpu")
        f = out.numpy()[0].astype(np.float64)
        if on:
            assert f[:3] == pytest.approx(F, rel=1e-6)
            assert f[3:] == pytest.approx(tau_o - np.cross(R @ c_body, F), rel=1e-5, abs=1e-9)
        else:
            assert np.all(f == 0.0)


def _finish_mass(acc, min_mass, com0=None, q=(0.0, 0.0, 0.0, 1.0), qd=(0.0,) * 6, dt=0.001):
    n = acc.shape[0]
    arrs = {k: wp.zeros(n, dtype=t, device="cpu") for k, t in
            (("m", float), ("im", float), ("c", wp.vec3), ("I", wp.mat33), ("iI", wp.mat33))}
    if com0 is not None:
        arrs["c"].assign(np.asarray(com0, dtype=np.float32))
    X = wp.array([wp.transform(wp.vec3(0.01, 0.02, 0.03), wp.quat(*q))] * n, dtype=wp.transform, device="cpu")
    V = wp.array([wp.spatial_vector(*qd)] * n, dtype=wp.spatial_vector, device="cpu")
    wp.launch(SR.finish_mass, n, [wp.array(acc, dtype=wp.float64, device="cpu"), float(min_mass), float(dt),
                                  arrs["m"], arrs["im"], arrs["c"], arrs["I"], arrs["iI"], X, V], device="cpu")
    out = {k: a.numpy().astype(np.float64) for k, a in arrs.items()}
    out["q"] = X.numpy().astype(np.float64)
    out["qd"] = V.numpy().astype(np.float64)
    return out


def _point_mass_moments(m, c, v=(0.0, 0.0, 0.0)):
    acc = np.zeros((1, MOMENTS))
    acc[0, 0] = m
    acc[0, 1:4] = m * np.asarray(c)
    acc[0, 4:7] = m * np.asarray(c) ** 2 + 1e-12
    acc[0, 7:10] = m * np.array([c[0] * c[1], c[0] * c[2], c[1] * c[2]])
    acc[0, 11:14] = m * np.asarray(v)
    return acc


_Q60 = (0.0, 0.0, np.sin(np.pi / 6), np.cos(np.pi / 6))  # 60 degrees about z
_R60 = np.array([[np.cos(np.pi / 3), -np.sin(np.pi / 3), 0.0], [np.sin(np.pi / 3), np.cos(np.pi / 3), 0.0],
                 [0.0, 0.0, 1.0]])
_T0 = np.array([0.01, 0.02, 0.03])


def test_the_ffd_moving_matter_moves_the_body_frame_not_the_centre_of_mass():
    # the FFD moved the matter by v dt in the body frame (c0 -> c1 = c0 + v dt): an internal motion,
    # so the frame's origin moves by -R v dt in the world and the world centre of mass stays put
    c0, v, dt = np.array([0.01, 0.0, 0.0]), np.array([-3.0, 1.0, -0.5]), 0.002
    c1 = c0 + v * dt
    out = _finish_mass(_point_mass_moments(2.0e-4, c1, v), 1e-9, com0=[c0], q=_Q60, qd=(0, 0, 0, 0, 0, 5.0), dt=dt)
    t1 = out["q"][0, :3]
    assert np.allclose(out["c"][0], c1, atol=1e-7)
    assert np.allclose(_R60 @ c1 + t1, _R60 @ c0 + _T0, atol=1e-7)  # the world centre of mass did not move
    assert np.allclose(out["q"][0, 3:], _Q60, atol=1e-7)  # nor did the frame turn
    assert np.allclose(out["qd"][0], [0, 0, 0, 0, 0, 5.0], atol=1e-6)  # nor the velocity change


def test_a_burn_moving_the_centre_of_mass_leaves_the_matter_where_it_was():
    # matter burnt away moved the centre of mass from c0 to c1 (no FFD motion): the frame stays, and
    # the new centre of mass, a point of the spinning body, moves at v + w x R (c1 - c0)
    c0, c1 = np.array([0.01, 0.0, 0.0]), np.array([0.004, 0.002, -0.001])
    w = np.array([0.0, 0.0, 5.0])
    out = _finish_mass(_point_mass_moments(2.0e-4, c1), 1e-9, com0=[c0], q=_Q60, qd=(0.1, 0, 0, *w))
    assert np.allclose(out["q"][0, :3], _T0, atol=1e-7)
    assert np.allclose(out["qd"][0, :3], np.array([0.1, 0, 0]) + np.cross(w, _R60 @ (c1 - c0)), atol=1e-6)
    assert np.allclose(out["qd"][0, 3:], w, atol=1e-6)


def test_finish_mass_gives_the_mass_centre_and_inertia_of_the_moments_and_floors_them():
    """Cells of masses m_i at x_i (each a cube of edge dx): the moments coupling.rigid.mass_moments
    accumulates (m, m x, m x x^T, m dx^2 / 6) give the total mass, the centre of mass and the
    inertia about it, sum m_i (|r_i|^2 I - r_i r_i^T) + (sum m_i dx^2 / 6) I, r_i = x_i - c, and
    its inverse. A body with no mass left gets min_mass and an invertible inertia."""
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.01, 0.03, (50, 3))
    m = rng.uniform(1e-7, 1e-6, 50)
    dx = 5e-4
    acc = np.zeros((2, MOMENTS))
    acc[0, 0] = m.sum()
    acc[0, 1:4] = (m[:, None] * x).sum(0)
    acc[0, 4:7] = (m[:, None] * x * x).sum(0)
    acc[0, 7] = (m * x[:, 0] * x[:, 1]).sum()
    acc[0, 8] = (m * x[:, 0] * x[:, 2]).sum()
    acc[0, 9] = (m * x[:, 1] * x[:, 2]).sum()
    acc[0, 10] = (m * dx * dx / 6).sum()
    out = _finish_mass(acc, 1e-9)
    c = (m[:, None] * x).sum(0) / m.sum()
    r = x - c
    inertia = (m[:, None, None] * ((r * r).sum(1)[:, None, None] * np.eye(3) - r[:, :, None] * r[:, None, :])).sum(0)
    inertia += np.eye(3) * (m * dx * dx / 6).sum()
    assert out["m"][0] == pytest.approx(m.sum(), rel=1e-6)
    assert out["im"][0] == pytest.approx(1.0 / m.sum(), rel=1e-6)
    assert out["c"][0] == pytest.approx(c, rel=1e-5, abs=1e-9)
    assert out["I"][0] == pytest.approx(inertia, rel=1e-3, abs=1e-4 * np.abs(inertia).max())
    assert out["iI"][0] @ out["I"][0] == pytest.approx(np.eye(3), abs=1e-3)
    # burnt away: the floors
    assert out["m"][1] == pytest.approx(1e-9, rel=1e-6)
    assert np.all(np.isfinite(out["iI"][1]))
    assert np.diag(out["I"][1]) == pytest.approx(np.full(3, 0.4 * 1e-9 * 1e-6), rel=1e-5)
