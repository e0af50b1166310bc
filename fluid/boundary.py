"""Boundary conditions on the fluid's faces and cells: walls (no flow), faces touching a solid (the
solid's normal velocity [m/s]), and the one-layer extension of a cell field into the solid cells
beside the gas (so that sampling near a surface sees gas values).
"""
from __future__ import annotations

import warp as wp
from fluid.sampling import axis_unit, cells_along, component, component_f, decode, face_sides

wp.set_module_options({"enable_backward": False})


@wp.kernel
def extrapolate_into_solid(f: wp.array3d(dtype=float), solid: wp.array3d(dtype=float)):
    """A solid cell with fluid face neighbours takes their mean (one layer of extension), so that
    interpolation near a surface (coupling's gas temperature) sees gas values."""
    tid = wp.tid()
    nx = f.shape[0]
    ny = f.shape[1]
    nz = f.shape[2]
    c = decode(tid, ny, nz)
    if solid[c[0], c[1], c[2]] <= 0.5:
        return
    acc = float(0.0)
    count = int(0)
    for n in range(6):
        d = axis_unit(n // 2)
        if n % 2 == 0:
            d = -d
        q = c + d
        if q[0] >= 0 and q[0] < nx and q[1] >= 0 and q[1] < ny and q[2] >= 0 and q[2] < nz:
            if solid[q[0], q[1], q[2]] <= 0.5:
                acc += f[q[0], q[1], q[2]]
                count += 1
    if count > 0:
        f[c[0], c[1], c[2]] = acc / float(count)


@wp.func
def face_boundary(value: float, solid: wp.array3d(dtype=float), solid_velocity: wp.array3d(dtype=wp.vec3),
                  c: wp.vec3i, comp: int, wall_lo: int, wall_hi: int) -> float:
    """The velocity [m/s] of face c of component ``comp`` after its boundary condition: 0 on a
    wall; on a face touching a solid cell the solid's normal velocity (the mean over the solid
    cells beside the face); ``value`` elsewhere."""
    n = cells_along(solid, comp)
    a = component(c, comp)
    # both solid loads issued at once (see apply_face_force); an off-grid side loads the other
    q, qa, ca = face_sides(c, comp, n)
    sq = solid[qa[0], qa[1], qa[2]]
    sc = solid[ca[0], ca[1], ca[2]]
    in_q = a > 0 and sq > 0.5
    in_c = a < n and sc > 0.5
    res = value
    if in_q or in_c:
        acc = float(0.0)
        cnt = float(0.0)
        if in_q:
            acc += component_f(solid_velocity[q[0], q[1], q[2]], comp)
            cnt += 1.0
        if in_c:
            acc += component_f(solid_velocity[c[0], c[1], c[2]], comp)
            cnt += 1.0
        res = acc / cnt
    if (a == 0 and wall_lo == 1) or (a == n and wall_hi == 1):
        res = 0.0
    return res


@wp.kernel
def enforce_boundary_faces(f: wp.array3d(dtype=float), solid: wp.array3d(dtype=float),
                           solid_velocity: wp.array3d(dtype=wp.vec3), comp: int,
                           wall_lo: int, wall_hi: int):
    """Faces on a wall get 0; faces touching a solid cell get the solid's normal velocity (the
    mean over the solid cells beside the face). Other faces are left alone (``face_boundary``)."""
    tid = wp.tid()
    c = decode(tid, f.shape[1], f.shape[2])
    old = f[c[0], c[1], c[2]]
    new = face_boundary(old, solid, solid_velocity, c, comp, wall_lo, wall_hi)
    if new != old:
        f[c[0], c[1], c[2]] = new
