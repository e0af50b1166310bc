"""The rigid-body part of the solid module (paper section 6: heat transfer, decomposition and a
rigid-body solver): the solids whose pose is ``free`` move as rigid bodies, on Newton (the Warp
physics engine: ``newton.ModelBuilder``, ``newton.CollisionPipeline``, ``newton.solvers.SolverXPBD``),
on the same device and in the same Warp arrays as the rest of the simulation, CPU or CUDA.

A free solid's body frame is its deformed-local frame: ``x_world = R x_local + t`` with (R, t) its
Newton transform ``body_q``; the FFD deforms the local space under it, as for any other pose.
Newton's velocity ``body_qd`` is that of the centre of mass [m/s] and the angular velocity
[rad/s], both world vectors. One ``RigidWorld`` holds every free solid of a scene; per coupled
substep, all on the device and without host reads (capturable in a CUDA graph):

1. mass properties: the coupling accumulates each body's mass and its first and second moments
   from the solid cells' remaining mass at their FFD-mapped positions (``mass_moments``, float64),
   and ``finish_mass`` turns them into mass, centre of mass and inertia about it in Newton's model,
   so they change as the solid burns (floored at ``RigidParams.min_mass``);
2. the gas's force: the coupling accumulates the force and its torque about the body frame's origin
   (``force_moments``); ``finish_force`` writes ``body_f`` (force at the centre of mass, torque
   about it);
3. collision shapes: one box per FFD lattice cell, moved with the deformed lattice by the coupling
   (``shape_start`` / ``shape_count`` index them in ``model.shape_transform``);
4. ``step(dt)``: ``RigidParams.substeps`` Newton steps of dt / substeps, each a collision detection
   (boxes against the ground plane, the domain walls and the other bodies) and an XPBD solve with
   gravity (the scene's vector), friction and restitution;
5. ``sync``: each solid's ``DevicePose`` from ``body_q`` and ``body_qd`` (the origin's velocity
   ``v_com + w x (t - c)``), which the next substep's geometry reads.

Units SI. Newton is imported only when a scene has a free solid.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .params import RigidParams

wp.set_module_options({"enable_backward": False})

MOMENTS = 14
"""Slots of ``mass_moments`` per body: m, m x (3), m x x^T (xx, yy, zz, xy, xz, yz), the cells' own
inertia sum(m dx^2 / 6), and m v (3) with v the FFD's velocity of the matter in the body frame."""


@dataclass(eq=False)
class RigidState:
    """What a checkpoint saves of the rigid bodies (Warp arrays, one row per free solid)."""

    body_q: wp.array
    """Body frame transforms in the world: p [m] and the quaternion (x, y, z, w), float32 (B, 7), a
    view of Newton's transform array (the per-frame NaN/Inf test, ``wp.isfinite``, takes no
    transform dtype)."""
    body_qd: wp.array
    """Centre-of-mass velocity [m/s] and angular velocity [rad/s], world, spatial_vector (B,)."""
    body_com: wp.array
    """Centre of mass in the body frame [m] of the last substep, vec3 (B,) (the pose's origin velocity
    is derived with it)."""


@wp.kernel
def finish_mass(acc: wp.array2d(dtype=wp.float64), min_mass: float, dt: float,
                body_mass: wp.array(dtype=float), body_inv_mass: wp.array(dtype=float),
                body_com: wp.array(dtype=wp.vec3), body_inertia: wp.array(dtype=wp.mat33),
                body_inv_inertia: wp.array(dtype=wp.mat33), body_q: wp.array(dtype=wp.transform),
                body_qd: wp.array(dtype=wp.spatial_vector)):
    """Mass [kg], centre of mass [m] and inertia about it [kg m^2] of each body from its moments,
    and what the change of its centre of mass c in the body frame since the last substep means
    for the rigid state. Two things move c. The FFD moves the matter in the body frame (by
    dt sum(m v_ffd) / M, ``acc[b, 11:14]``): an internal motion, which cannot move the centre of mass
    in the world, so the frame's origin moves the other way. Burning removes matter (the rest of the
    change): the matter left does not move, nor change its velocity, so the frame stays and the
    velocity of the new centre of mass is that of its point, v + w x (c_new - c_old)."""
    b = wp.tid()
    m64 = acc[b, 0]
    floor = wp.float64(min_mass)
    if m64 < floor:
        m64 = floor
    c = wp.vec3(float(acc[b, 1] / m64), float(acc[b, 2] / m64), float(acc[b, 3] / m64))
    # inertia about the centre of mass: sum m (|r|^2 I - r r^T) with r = x - c, from the moments
    sxx = acc[b, 4] - m64 * wp.float64(c[0] * c[0])
    syy = acc[b, 5] - m64 * wp.float64(c[1] * c[1])
    szz = acc[b, 6] - m64 * wp.float64(c[2] * c[2])
    sxy = acc[b, 7] - m64 * wp.float64(c[0] * c[1])
    sxz = acc[b, 8] - m64 * wp.float64(c[0] * c[2])
    syz = acc[b, 9] - m64 * wp.float64(c[1] * c[2])
    own = acc[b, 10]
    m = float(m64)
    # a floor that keeps a (nearly) burnt-away body invertible: a 1 mm sphere of its mass
    i_floor = 0.4 * m * 1.0e-6
    ixx = wp.max(float(syy + szz + own), i_floor)
    iyy = wp.max(float(sxx + szz + own), i_floor)
    izz = wp.max(float(sxx + syy + own), i_floor)
    I = wp.mat33(ixx, -float(sxy), -float(sxz), -float(sxy), iyy, -float(syz), -float(sxz), -float(syz), izz)
    X = body_q[b]
    q = wp.transform_get_rotation(X)
    moved = wp.vec3(float(acc[b, 11] / m64), float(acc[b, 12] / m64), float(acc[b, 13] / m64)) * dt
    body_q[b] = wp.transform(wp.transform_get_translation(X) - wp.quat_rotate(q, moved), q)
    lost = c - moved - body_com[b]  # where the burn moved the centre of mass, in the body frame
    qd = body_qd[b]
    w = wp.spatial_bottom(qd)
    body_qd[b] = wp.spatial_vector(wp.spatial_top(qd) + wp.cross(w, wp.quat_rotate(q, lost)), w)
    body_mass[b] = m
    body_inv_mass[b] = 1.0 / m
    body_com[b] = c
    body_inertia[b] = I
    body_inv_inertia[b] = wp.inverse(I)


@wp.kernel
def finish_force(acc: wp.array2d(dtype=float), body_q: wp.array(dtype=wp.transform),
                 body_com: wp.array(dtype=wp.vec3), on: int, body_f: wp.array(dtype=wp.spatial_vector)):
    """``body_f`` (force [N] at the centre of mass, torque [N m] about it) from the force and its
    torque about the body frame's origin."""
    b = wp.tid()
    F = wp.vec3(acc[b, 0], acc[b, 1], acc[b, 2])
    tau_o = wp.vec3(acc[b, 3], acc[b, 4], acc[b, 5])
    q = wp.transform_get_rotation(body_q[b])
    rc = wp.quat_rotate(q, body_com[b])  # centre of mass - origin, world
    tau = tau_o - wp.cross(rc, F)
    if on == 0:
        F = wp.vec3(0.0)
        tau = wp.vec3(0.0)
    body_f[b] = wp.spatial_vector(F, tau)


@wp.kernel
def sync_pose(body_q: wp.array(dtype=wp.transform), body_qd: wp.array(dtype=wp.spatial_vector),
              body_com: wp.array(dtype=wp.vec3), b: int,
              pose_R: wp.array(dtype=wp.mat33), pose_v: wp.array(dtype=wp.vec3)):
    """Body ``b``'s rigid state -> its solid's ``DevicePose`` (rotation, origin [m], origin velocity
    [m/s], angular velocity [rad/s])."""
    X = body_q[b]
    q = wp.transform_get_rotation(X)
    t = wp.transform_get_translation(X)
    v = wp.spatial_top(body_qd[b])
    w = wp.spatial_bottom(body_qd[b])
    rc = wp.quat_rotate(q, body_com[b])
    pose_R[0] = wp.quat_to_matrix(q)
    pose_v[0] = t
    pose_v[1] = v - wp.cross(w, rc)
    pose_v[2] = w


class RigidWorld:
    """Every free solid of a scene as a Newton rigid body, with the ground and the domain walls.

    Args:
        bodies: one mapping per free solid, in order: ``name``; ``R`` (3, 3), ``t`` (3,) its initial
            pose; ``velocity`` (3,) of its centre of mass [m/s] and ``angular_velocity`` (3,) [rad/s];
            ``mass`` [kg], ``com`` (3,) [m, body frame] and ``inertia`` (3, 3) [kg m^2, about the
            centre of mass] at the start; ``boxes``: (K, 3) half extents [m] and (K, 3) centres
            [m, body frame] of its collision boxes.
        params: ``solid.params.RigidParams``.
        gravity: the scene's gravity vector [m/s^2].
        domain: (lo, hi) of the fluid domain [m] (the walls, with ``params.walls``).
        device: Warp device.
    """

    def __init__(self, bodies: list, params: RigidParams, gravity, domain, device):
        import newton

        self.params = params
        self.device = device
        self.names = [b["name"] for b in bodies]
        g = np.asarray(gravity, dtype=float)
        gn = float(np.linalg.norm(g))
        self.up = -g / gn if gn > 0 else None
        up_axis = int(np.argmax(np.abs(g))) if gn > 0 else 2
        builder = newton.ModelBuilder(up_axis=newton.Axis(up_axis), gravity=tuple(float(x) for x in g))
        builder.rigid_gap = float(params.contact_gap)
        cfg = newton.ModelBuilder.ShapeConfig(density=0.0, mu=float(params.friction),
                                              restitution=float(params.restitution), gap=float(params.contact_gap))
        self.shape_start, self.shape_count = [], []
        self.box_cells = []
        """Per body: the lattice cell (flat index) of each of its collision boxes, int32 device array."""
        self.box_offsets = []
        """Per body: each box's centre from its lattice cell's centre, rest frame [m], vec3 device array."""
        for b in bodies:
            R = np.asarray(b["R"], dtype=float)
            q = _quat_xyzw(R)
            bid = builder.add_body(xform=wp.transform(wp.vec3(*map(float, b["t"])), wp.quat(*q)),
                                   mass=float(max(b["mass"], params.min_mass)), com=wp.vec3(*map(float, b["com"])),
                                   inertia=wp.mat33(*np.asarray(b["inertia"], dtype=float).reshape(-1).tolist()),
                                   lock_inertia=True, label=b["name"])
            half, centres = np.asarray(b["boxes"][0], dtype=float), np.asarray(b["boxes"][1], dtype=float)
            self.shape_start.append(builder.shape_count)
            for h, c in zip(half, centres):
                builder.add_shape_box(bid, xform=wp.transform(wp.vec3(*map(float, c)), wp.quat_identity()),
                                      hx=float(h[0]), hy=float(h[1]), hz=float(h[2]), cfg=cfg)
            self.shape_count.append(len(half))
            cells = b.get("cells")
            self.box_cells.append(wp.array(np.asarray(cells if cells is not None else np.arange(len(half)),
                                                      dtype=np.int32), dtype=wp.int32, device=device))
            off = b.get("offsets")
            self.box_offsets.append(wp.array(np.asarray(off if off is not None else np.zeros((len(half), 3)),
                                                        dtype=np.float32), dtype=wp.vec3, device=device))
        # the pieces of one scene solid ("group") part where they touched: they never collide
        for i, a in enumerate(bodies):
            for j in range(i):
                if a.get("group") is not None and a.get("group") == bodies[j].get("group"):
                    for sa in range(self.shape_start[i], self.shape_start[i] + self.shape_count[i]):
                        for sb in range(self.shape_start[j], self.shape_start[j] + self.shape_count[j]):
                            builder.shape_collision_filter_pairs.append((min(sa, sb), max(sa, sb)))
        static = newton.ModelBuilder.ShapeConfig(density=0.0, mu=float(params.friction),
                                                 restitution=float(params.restitution), gap=float(params.contact_gap))
        self.ground = None
        if params.ground_height is not None and self.up is not None:
            n = self.up
            self.ground = (n * float(params.ground_height), n)
            builder.add_shape_plane(xform=_plane_xform(n * float(params.ground_height), n), width=0.0, length=0.0,
                                    cfg=static, label="ground")
        if params.walls:
            lo, hi = (np.asarray(x, dtype=float) for x in domain)
            for ax in range(3):
                n = np.zeros(3)
                n[ax] = 1.0
                builder.add_shape_plane(xform=_plane_xform(n * lo[ax], n), width=0.0, length=0.0, cfg=static,
                                        label=f"wall_{'xyz'[ax]}_min")
                builder.add_shape_plane(xform=_plane_xform(n * hi[ax], -n), width=0.0, length=0.0, cfg=static,
                                        label=f"wall_{'xyz'[ax]}_max")
        # our kernels write the mass properties every substep (finish_mass); a millimetre body's inertia
        # (~1e-11 kg m^2) is below the validator's absolute tolerance, which would "correct" it
        self.model = builder.finalize(device=device, skip_validation_inertia=True)
        self.solver = newton.solvers.SolverXPBD(self.model, iterations=int(params.iterations),
                                                enable_restitution=params.restitution > 0.0)
        self.pipeline = newton.CollisionPipeline(self.model)
        self.contacts = self.pipeline.contacts()
        self.control = self.model.control()
        self._s0 = self.model.state()
        self._s1 = self.model.state()
        qd = np.zeros((len(bodies), 6), dtype=np.float32)
        for i, b in enumerate(bodies):
            qd[i, :3] = b.get("velocity", (0.0, 0.0, 0.0))
            qd[i, 3:] = b.get("angular_velocity", (0.0, 0.0, 0.0))
        self._s0.body_qd.assign(wp.array(qd, dtype=wp.spatial_vector, device="cpu"))
        n = len(bodies)
        self.mass_moments = wp.zeros((n, MOMENTS), dtype=wp.float64, device=device)
        """Per body: the moments the coupling accumulates each substep (``MOMENTS``) [kg, kg m, kg m^2]."""
        self.force_moments = wp.zeros((n, 6), dtype=float, device=device)
        """Per body: the gas's force [N] and its torque about the body frame's origin [N m], world."""
        q = self._s0.body_q
        q_flat = wp.array(ptr=q.ptr, dtype=wp.float32, shape=(n, 7), device=q.device)  # the same memory
        self.state = RigidState(body_q=q_flat, body_qd=self._s0.body_qd, body_com=self.model.body_com)
        """What a checkpoint saves (``RigidState``)."""
        self._shape_body = self.model.shape_body.numpy()

    @property
    def shape_transform(self) -> wp.array:
        """Newton's shape transforms (body frame), which the coupling moves with the lattice."""
        return self.model.shape_transform

    def index(self, name: str) -> int:
        return self.names.index(name)

    # -- the substep ------------------------------------------------------------------------------
    def begin(self) -> None:
        """Zero the accumulators (before the coupling adds this substep's moments and forces)."""
        self.mass_moments.zero_()
        self.force_moments.zero_()

    def finish(self, dt: float) -> None:
        """Moments -> Newton's mass properties and ``body_f`` (``dt`` [s]: the substep the FFD's
        velocities in the moments moved the matter over)."""
        m = self.model
        n = len(self.names)
        wp.launch(finish_mass, n, [self.mass_moments, float(self.params.min_mass), float(dt), m.body_mass,
                                   m.body_inv_mass, m.body_com, m.body_inertia, m.body_inv_inertia, self._s0.body_q,
                                   self._s0.body_qd], device=self.device)
        # XPBD integrates with its own copies of the inverse mass and inertia (zero for kinematic
        # bodies): refresh them from the model, a kernel launch (capturable)
        self.solver._refresh_kinematic_state()
        wp.launch(finish_force, n, [self.force_moments, self._s0.body_q, m.body_com, int(self.params.gas_force),
                                    self._s0.body_f], device=self.device)

    def step(self, dt: float) -> None:
        """``params.substeps`` Newton steps covering ``dt`` [s] (collisions, then XPBD)."""
        n = int(self.params.substeps)
        h = float(dt) / n
        for _ in range(n):
            self.pipeline.collide(self._s0, self.contacts)
            self.solver.step(self._s0, self._s1, self.control, self.contacts, h)
            wp.copy(self._s0.body_q, self._s1.body_q)
            wp.copy(self._s0.body_qd, self._s1.body_qd)

    def sync(self, name: str, pose_R: wp.array, pose_v: wp.array) -> None:
        """Body ``name``'s state -> its ``DevicePose`` arrays."""
        wp.launch(sync_pose, 1, [self._s0.body_q, self._s0.body_qd, self.model.body_com, self.index(name),
                                 pose_R, pose_v], device=self.device)

    # -- once per frame ---------------------------------------------------------------------------
    def stats(self) -> dict:
        """name -> position [m], rotation (w, x, y, z), centre of mass [m, world], its velocity [m/s],
        angular velocity [rad/s], mass [kg], and the contacts the last step found (count, and the
        shapes touched: "ground", "wall_x_min", ..., or another solid's name) (host reads)."""
        q = self._s0.body_q.numpy()
        qd = self._s0.body_qd.numpy()
        com = self.model.body_com.numpy()
        mass = self.model.body_mass.numpy()
        count = int(self.contacts.rigid_contact_count.numpy()[0])
        s0 = self.contacts.rigid_contact_shape0.numpy()[:count]
        s1 = self.contacts.rigid_contact_shape1.numpy()[:count]
        labels = self.model.shape_label if hasattr(self.model, "shape_label") else None
        out = {}
        for b, name in enumerate(self.names):
            R = _matrix_from_xyzw(q[b, 3:7])
            touched = {}
            for a, c in zip(s0, s1):
                for me, other in ((a, c), (c, a)):
                    if me >= 0 and self._shape_body[me] == b:
                        ob = self._shape_body[other] if other >= 0 else -1
                        key = self.names[ob] if ob >= 0 else (labels[other] if labels is not None and other >= 0
                                                              else "static")
                        touched[key] = touched.get(key, 0) + 1
            out[name] = {
                "position": q[b, :3].astype(float).tolist(),
                "rotation": [float(q[b, 6]), *q[b, 3:6].astype(float).tolist()],
                "center_of_mass": (R @ com[b] + q[b, :3]).astype(float).tolist(),
                "velocity": qd[b, :3].astype(float).tolist(),
                "angular_velocity": qd[b, 3:].astype(float).tolist(),
                "rigid_mass": float(mass[b]),
                "contacts": int(sum(touched.values())),
                "touching": sorted(touched),
            }
        return out


def _plane_xform(point, normal):
    """The transform of a Newton plane through ``point`` whose collision normal (its local z) is the
    unit ``normal``: the shortest rotation of z onto it (a half turn about x for -z)."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, n)
    s, c = float(np.linalg.norm(axis)), float(n @ z)
    if s < 1e-9:
        q = (0.0, 0.0, 0.0, 1.0) if c > 0 else (1.0, 0.0, 0.0, 0.0)
    else:
        h = 0.5 * np.arctan2(s, c)
        a = axis / s * np.sin(h)
        q = (float(a[0]), float(a[1]), float(a[2]), float(np.cos(h)))
    return wp.transform(wp.vec3(*map(float, point)), wp.quat(*q))


def _quat_xyzw(R) -> tuple:
    """Warp's quaternion (x, y, z, w) of a rotation matrix."""
    from .pose import quat_from_matrix

    w, x, y, z = quat_from_matrix(R)
    return float(x), float(y), float(z), float(w)


def _matrix_from_xyzw(q) -> np.ndarray:
    from .pose import quat_to_matrix

    return quat_to_matrix([q[3], q[0], q[1], q[2]])
