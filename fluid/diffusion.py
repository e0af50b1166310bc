"""Molecular diffusion of heat and species in the gas (SI units): the mixing that shapes a small,
laminar flame.

A match or paper flame is laminar (Reynolds number ~ 10 over a 3 mm plume): what mixes its fuel with
the air and cools its plume is molecular diffusion, not turbulence. Without it, the first-order
combustion with its oxygen-limited ceiling (``fluid/combustion.py``) leaves the column above a
small fire at the ceiling with fuel in it, so the flame runs up to any domain top. This stage
diffuses the temperature, the fuel and the smoke with one diffusivity (a Lewis number of 1),

    dphi/dt = div(D(T) grad phi),    D(T) = D_amb (T / T_amb)^n,

``D_amb`` = ``FluidParams.gas_diffusivity`` [m^2/s] (air: 2.1e-5 at 293 K) and n =
``gas_diffusivity_exponent`` (air's thermal diffusivity rises as ~ T^1.75 between 300 and 2000 K).
D is evaluated on each face at the mean temperature of its two cells, capped at
``adiabatic_flame_temperature`` (where the fire keeps it anyway), so the step's stability bound is
known on the host. The scheme is explicit and conservative: a face's flux leaves one cell and
enters the other, so the fuel's total is unchanged (its conservative correction stays valid).
Faces to a solid cell and the domain's faces carry no flux (the solid's heat exchange is the
coupling's; the far field's air enters by advection). A substep takes ``substeps(...)`` sweeps of
D dt/(k dx^2) <= 1/6 each (the bound of the 7-point scheme in 3-D, which also keeps every value
between its neighbours'), an even count, so the result ends in the input buffers.
"""
from __future__ import annotations

import math

import warp as wp

from fluid.boundary import face_boundary
from fluid.sampling import axis_unit, cells_along, decode, face_sides

wp.set_module_options({"enable_backward": False})

STABLE = 1.0 / 6.0
"""Largest D dt / dx^2 of one explicit sweep [1]."""


def sweeps(diffusivity: float, exponent: float, t_amb: float, t_cap: float, dt: float, dx: float) -> int:
    """Sweeps per substep of ``dt`` [s] on cells of ``dx`` [m]: the least even count whose sweeps
    each keep D(t_cap) dt / (count dx^2) <= 1/6; 0 when the diffusivity is 0."""
    if diffusivity <= 0.0:
        return 0
    lam = diffusivity * (max(t_cap, t_amb) / t_amb) ** exponent * dt / (dx * dx)
    n = max(1, math.ceil(lam / STABLE))
    return n + (n % 2)


@wp.kernel
def diffuse(t_in: wp.array3d(dtype=float), f_in: wp.array3d(dtype=float), d_in: wp.array3d(dtype=float),
            t_out: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float), d_out: wp.array3d(dtype=float),
            solid: wp.array3d(dtype=float), lam_amb: float, exponent: float, t_amb: float, t_cap: float):
    """One explicit sweep: phi += sum over open faces of lam (phi_q - phi), lam = D(T_face) dt_sweep /
    dx^2 with ``lam_amb`` its value at ``t_amb`` [K]; solid cells copy through."""
    tid = wp.tid()
    nx = t_in.shape[0]
    ny = t_in.shape[1]
    nz = t_in.shape[2]
    c = decode(tid, ny, nz)
    t0 = t_in[c[0], c[1], c[2]]
    f0 = f_in[c[0], c[1], c[2]]
    d0 = d_in[c[0], c[1], c[2]]
    if solid[c[0], c[1], c[2]] > 0.5:
        t_out[c[0], c[1], c[2]] = t0
        f_out[c[0], c[1], c[2]] = f0
        d_out[c[0], c[1], c[2]] = d0
        return
    dt_ = float(0.0)
    df = float(0.0)
    dd = float(0.0)
    for n in range(6):
        e = axis_unit(n // 2)
        if n % 2 == 0:
            e = -e
        q = c + e
        if q[0] >= 0 and q[0] < nx and q[1] >= 0 and q[1] < ny and q[2] >= 0 and q[2] < nz:
            if solid[q[0], q[1], q[2]] <= 0.5:
                tq = t_in[q[0], q[1], q[2]]
                tm = wp.clamp(0.5 * (t0 + tq), t_amb, t_cap)
                lam = lam_amb * wp.pow(tm / t_amb, exponent)
                dt_ += lam * (tq - t0)
                df += lam * (f_in[q[0], q[1], q[2]] - f0)
                dd += lam * (d_in[q[0], q[1], q[2]] - d0)
    t_out[c[0], c[1], c[2]] = t0 + dt_
    f_out[c[0], c[1], c[2]] = f0 + df
    d_out[c[0], c[1], c[2]] = d0 + dd


@wp.kernel
def diffuse_face(f_in: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float), temperature: wp.array3d(dtype=float),
                 solid: wp.array3d(dtype=float), solid_velocity: wp.array3d(dtype=wp.vec3), wall_lo: int,
                 wall_hi: int, comp: int, lam_amb: float, exponent: float, t_amb: float, t_cap: float):
    """One explicit sweep of the viscous term nu(T) lap(u) on velocity component ``comp``: f += lam
    sum over the six neighbouring faces of (f_q - f), lam = nu(T_face) dt_sweep / dx^2 with
    ``lam_amb`` its value at ``t_amb`` and T_face the mean of the face's two cells (nu taken at the
    face, not in divergence form: stable, though not momentum-conserving where nu varies). Faces
    beyond the array add nothing (free slip along the domain's faces); every sweep ends with the
    face's boundary condition (``boundary.face_boundary``: walls, faces touching a solid), so that
    a solid's or a wall's face keeps its value however many sweeps a substep takes."""
    c = decode(wp.tid(), f_in.shape[1], f_in.shape[2])
    n = cells_along(temperature, comp)
    q, qa, ca = face_sides(c, comp, n)
    tf = 0.5 * (temperature[qa[0], qa[1], qa[2]] + temperature[ca[0], ca[1], ca[2]])
    lam = lam_amb * wp.pow(wp.clamp(tf, t_amb, t_cap) / t_amb, exponent)
    f0 = f_in[c[0], c[1], c[2]]
    acc = float(0.0)
    for m in range(6):
        e = axis_unit(m // 2)
        if m % 2 == 0:
            e = -e
        p = c + e
        if p[0] >= 0 and p[0] < f_in.shape[0] and p[1] >= 0 and p[1] < f_in.shape[1] and p[2] >= 0 and p[2] < f_in.shape[2]:
            acc += f_in[p[0], p[1], p[2]] - f0
    f_out[c[0], c[1], c[2]] = face_boundary(f0 + lam * acc, solid, solid_velocity, c, comp, wall_lo, wall_hi)
