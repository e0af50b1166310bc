"""Warp kernels of a solid's world-space output, once per frame (never inside the substep):

- ``solid_char``: the solid's local char resampled on the fluid grid: each fluid cell inside the
  deformed lattice's world bounds is taken world -> deformed-local (inverse pose) -> rest (inverse
  FFD), as the geometry pass (``kernels.solid_geometry``) does, and the local field is sampled there;
- ``surface_to_world``: the surface mesh's rest vertices -> world positions and the world velocity
  of those material points (forward FFD and pose);
- ``surface_distance``: the narrow-band signed distance to that world surface on a voxel grid of
  the solid's own cell size (the VDB level set).
"""
import warp as wp

from fluid.sampling import sample_cell_centred

from .ffd.kernels_tet import bary_eval, forward_point, inverse_point
from .kernels import clamp_to_box

wp.set_module_options({"enable_backward": False})


@wp.kernel
def solid_char(
    # fluid grid
    f_origin: wp.vec3, f_dx: float, nx: int, ny: int, nz: int,
    # pose and bounds
    pose_R: wp.array(dtype=wp.mat33), pose_v: wp.array(dtype=wp.vec3), aabb: wp.array(dtype=wp.vec3),
    # inverse FFD
    tet_count: int, tol: float, tet_v: wp.array2d(dtype=wp.int32), def_inv: wp.array(dtype=wp.mat33),
    def_x0: wp.array(dtype=wp.vec3), def_valid: wp.array(dtype=wp.int32), rest: wp.array(dtype=wp.vec3),
    bvh: wp.uint64, use_bvh: int,
    # the solid's local grid
    s_origin: wp.vec3, s_dx: float, sx: int, sy: int, sz: int, phi: wp.array3d(dtype=float),
    s_char: wp.array3d(dtype=float),
    # output
    world_char: wp.array3d(dtype=float),
):
    """The solid's char [0..1] at each fluid cell centre inside the lattice's world bounds
    ``aabb``: trilinear (cell-centred) at the inverse-mapped rest point where the solid's phi
    there is <= 0; other cells write nothing (the caller zeroes ``world_char`` before)."""
    c = wp.tid()
    i = c % nx  # i fastest, as in solid_geometry: a warp covers 32 cells along x
    j = (c // nx) % ny
    k = c // (nx * ny)
    x = f_origin + wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5) * f_dx
    lo = aabb[0]
    hi = aabb[1]
    if x[0] < lo[0] or x[1] < lo[1] or x[2] < lo[2] or x[0] > hi[0] or x[1] > hi[1] or x[2] > hi[2]:
        return
    xd = wp.transpose(pose_R[0]) * (x - pose_v[0])
    xr, t, b = inverse_point(xd, tet_count, tol, tet_v, def_inv, def_x0, def_valid, rest, bvh, use_bvh)
    if t < 0:
        return
    if sample_cell_centred(phi, s_origin, s_dx, sx, sy, sz, xr) > 0.0:
        return
    world_char[i, j, k] = wp.clamp(sample_cell_centred(s_char, s_origin, s_dx, sx, sy, sz, xr), 0.0, 1.0)


@wp.kernel
def surface_to_world(
    points: wp.array(dtype=wp.vec3),
    # forward FFD
    lat_lo: wp.vec3, lat_hi: wp.vec3, lat_cell: wp.vec3, lnx: int, lny: int, lnz: int,
    tet_v: wp.array2d(dtype=wp.int32), rest_inv: wp.array(dtype=wp.mat33), rest_x0: wp.array(dtype=wp.vec3),
    deformed: wp.array(dtype=wp.vec3), vertex_velocity: wp.array(dtype=wp.vec3),
    # pose
    pose_R: wp.array(dtype=wp.mat33), pose_v: wp.array(dtype=wp.vec3),
    # outputs
    out_x: wp.array(dtype=wp.vec3), out_v: wp.array(dtype=wp.vec3),
):
    """Rest points (surface mesh vertices) -> world position [m] and world velocity [m/s] of the
    material point: forward FFD (clamped into the lattice, as ``kernels.local_to_world``), then the
    pose; the velocity is the lattice vertices' velocity (deformed-local frame, the last substep's)
    through the same barycentric weights, rotated into the world, plus the pose's rigid motion
    v + w x (x - t)."""
    v = wp.tid()
    p = clamp_to_box(points[v], lat_lo, lat_hi)
    xd, t, b = forward_point(p, lat_lo, lat_cell, lnx, lny, lnz, 1.0e-3, tet_v, rest_inv, rest_x0, deformed)
    R = pose_R[0]
    x = R * xd + pose_v[0]
    vl = wp.vec3(0.0)
    if t >= 0:
        vl = bary_eval(b, t, tet_v, vertex_velocity)
    out_x[v] = x
    out_v[v] = R * vl + pose_v[1] + wp.cross(pose_v[2], x - pose_v[0])


@wp.kernel
def surface_distance(
    mesh: wp.uint64,
    # the level set's voxels: centre of voxel (i, j, k) at origin + (lo + (i, j, k) + 0.5) h
    origin: wp.vec3, h: float, lo_i: int, lo_j: int, lo_k: int,
    band: float,
    out: wp.array3d(dtype=float),
):
    """Signed distance [m] from each voxel centre to the closed, outward-wound world surface
    ``mesh`` (negative inside), clamped to [-band, band]; voxels farther than ``band`` from the
    surface get +band (the caller marks them inactive and floods the sign inward)."""
    i, j, k = wp.tid()
    p = origin + wp.vec3(float(lo_i + i) + 0.5, float(lo_j + j) + 0.5, float(lo_k + k) + 0.5) * h
    q = wp.mesh_query_point_sign_winding_number(mesh, p, 1.01 * band, 2.0, 0.5)
    d = band
    if q.result:
        c = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
        d = wp.clamp(wp.length(p - c) * q.sign, -band, band)
    out[i, j, k] = d
