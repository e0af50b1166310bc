"""Advection of the fluid's fields: the kernels and the host stage that launches them.

Semi-Lagrangian with an RK2 (midpoint) backtrace, or MacCormack with the clamping limiter
(Selle et al. 2008), per field. The four cell-centred scalars (temperature [K], fuel [kg/m^3],
smoke [kg/m^3], flame [1]) are packed per cell (``pack4``) so a stencil corner is one load; the
trace happens inside the advection kernels, and MacCormack's reverse step inside its correction.
Conventions of positions and indices: ``fluid/sampling.py``.

``Advector`` owns the scratch buffers and launch sequence on one grid; ``advect_scalar`` and
``advect_velocity`` run it on arrays a caller hands in (for tests and tools).
"""
from __future__ import annotations

import warp as wp

from fluid.grid import FluidGrid, face_shapes, zeros_like_grid
from fluid.reduce import launch

wp.set_module_options({"enable_backward": False})

from fluid.sampling import (axis_unit, beyond_open_face, cell_centre_velocity, decode, face_centre_velocity, face_offset,
                            lerp_clamped, lerp_clamped_mm, sample_velocity, stencil4, touches_open_ghost)


#: Bound on |D dt| in the expansion dilution (``pack4``): beyond it the flow is far past any CFL
#: limit; the bound only keeps exp() finite in a blown-up state.
DILUTION_BOUND = 2.0


@wp.kernel
def pack4(a0: wp.array3d(dtype=float), a1: wp.array3d(dtype=float), a2: wp.array3d(dtype=float),
          a3: wp.array3d(dtype=float), out: wp.array3d(dtype=wp.vec4),
          u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
          solid: wp.array3d(dtype=float), dilute: wp.vec4, dtdx: float):
    """out = (a0, a1, a2, a3) per cell: the four advected scalars side by side, so that each
    corner of the advection stencils is one 16-byte load instead of four scattered ones.

    The fields with ``dilute`` = 1 are densities [kg/m^3] (fuel, smoke): their conservative form
    d(rho)/dt + div(rho u) = 0 is, along a path, D(rho)/Dt = -rho div u. The advection carries
    values along paths; this pack applies the other factor, exp(-D dt) with D the cell's face-flux
    divergence [1/s] (= the expansion source S after the projection), so that gas expanding as it
    burns dilutes its fuel and smoke locally instead of creating mass. Solid cells are not diluted."""
    c = decode(wp.tid(), out.shape[1], out.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    ddt = dtdx * (u[i + 1, j, k] - u[i, j, k] + v[i, j + 1, k] - v[i, j, k] + w[i, j, k + 1] - w[i, j, k])
    f = wp.exp(-wp.clamp(ddt, -DILUTION_BOUND, DILUTION_BOUND))
    f = wp.where(solid[i, j, k] > 0.5, 1.0, f)
    keep = wp.vec4(1.0) - dilute
    out[i, j, k] = wp.cw_mul(wp.vec4(a0[i, j, k], a1[i, j, k], a2[i, j, k], a3[i, j, k]), keep + f * dilute)


@wp.kernel
def trace_kernel(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                 dep: wp.array3d(dtype=wp.vec3), fwd: wp.array3d(dtype=wp.vec3), comp: int,
                 dtdx: float, both: int):
    """RK2 (midpoint) trace of face (i, j, k) of component ``comp``: ``dep`` = departure point
    after ``dt`` (backward in time); with ``both`` = 1 also ``fwd`` = the point reached forward in
    time (MacCormack's reverse step). The first velocity sample is shared."""
    tid = wp.tid()
    c = decode(tid, dep.shape[1], dep.shape[2])
    p = wp.vec3(float(c[0]), float(c[1]), float(c[2])) + face_offset(comp)
    v0 = face_centre_velocity(u, v, w, c, comp)
    v1 = sample_velocity(u, v, w, p - (0.5 * dtdx) * v0)
    dep[c[0], c[1], c[2]] = p - dtdx * v1
    if both == 1:
        v2 = sample_velocity(u, v, w, p + (0.5 * dtdx) * v0)
        fwd[c[0], c[1], c[2]] = p + dtdx * v2


# The two cell-advection kernels carry a register cap: left alone, the compiler gives them far
# more registers a thread than leave enough warps in flight for their gathers; 128 was the fastest
# cap measured (lower caps spill; docs/performance.md). The CPU ignores the cap.
ADVECT_MAX_REGISTERS = 128


@wp.kernel(cuda_max_registers=ADVECT_MAX_REGISTERS)
def advect_cells_traced(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                        a: wp.array3d(dtype=wp.vec4), o0: wp.array3d(dtype=float), o1: wp.array3d(dtype=float),
                        o2: wp.array3d(dtype=float), o3: wp.array3d(dtype=float), hat: wp.array3d(dtype=wp.vec4),
                        lo4: wp.array3d(dtype=wp.vec4), hi4: wp.array3d(dtype=wp.vec4),
                        fwd: wp.array3d(dtype=wp.vec3),
                        solid: wp.array3d(dtype=float), open_lo: wp.vec3i, open_hi: wp.vec3i, ambient: wp.vec4,
                        dtdx: float, store: int):
    """The RK2 trace of each cell centre and the semi-Lagrangian step of four cell-centred
    scalars (packed in ``a``, ``pack4``) in one launch. ``store`` = 0 writes the result to
    o0..o3; ``store`` = 1 writes it packed to ``hat`` together with the range of the stencil it
    came from (``lo4``, ``hi4``: the clamp of the MacCormack correction) and the forward point
    ``fwd`` (for ``advect_cells_mc2``, the second MacCormack pass). Solid cells keep their value
    (and their own value as the range). The first velocity sample, at the cell centre, reads the
    cell's six faces (``cell_centre_velocity``). Where the departure point's stencil reaches an
    ambient ghost cell beyond an open face, the stored range is the value itself, so the
    MacCormack correction leaves the semi-Lagrangian value there."""
    tid = wp.tid()
    c = decode(tid, a.shape[1], a.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    p = wp.vec3(float(i), float(j), float(k)) + wp.vec3(0.5, 0.5, 0.5)
    v0 = cell_centre_velocity(u, v, w, i, j, k)
    v1 = sample_velocity(u, v, w, p - (0.5 * dtdx) * v0)
    back = p - dtdx * v1
    own = a[i, j, k]
    val = own
    lo = own
    hi = own
    if solid[i, j, k] <= 0.5:
        val, lo, hi = stencil4(a, solid, back, open_lo, open_hi, ambient, own)
        if touches_open_ghost(back, wp.vec3i(a.shape[0], a.shape[1], a.shape[2]), open_lo, open_hi):
            # inflow from the ambient ghost: no MacCormack correction (an empty clamp range)
            lo = val
            hi = val
    if store == 1:
        v2 = sample_velocity(u, v, w, p + (0.5 * dtdx) * v0)
        fwd[i, j, k] = p + dtdx * v2
        hat[i, j, k] = val
        lo4[i, j, k] = lo
        hi4[i, j, k] = hi
    else:
        o0[i, j, k] = val[0]
        o1[i, j, k] = val[1]
        o2[i, j, k] = val[2]
        o3[i, j, k] = val[3]


@wp.kernel(cuda_max_registers=ADVECT_MAX_REGISTERS)
def advect_cells_mc2(a: wp.array3d(dtype=wp.vec4), h: wp.array3d(dtype=wp.vec4),
                     o0: wp.array3d(dtype=float), o1: wp.array3d(dtype=float), o2: wp.array3d(dtype=float),
                     o3: wp.array3d(dtype=float), lo4: wp.array3d(dtype=wp.vec4), hi4: wp.array3d(dtype=wp.vec4),
                     fwd: wp.array3d(dtype=wp.vec3),
                     solid: wp.array3d(dtype=float), open_lo: wp.vec3i, open_hi: wp.vec3i, ambient: wp.vec4,
                     use_mc: wp.vec4):
    """The second MacCormack pass (Selle et al. 2008), the reverse step and the clamped
    correction in one launch: b = the semi-Lagrangian step of the packed forward result h from
    the forward point, o = clamp(h + (a - b)/2, [lo4, hi4]) for the fields with use_mc = 1, o = h
    for the others (a packed by ``pack4``; lo4 and hi4 the range of the stencil of a at the
    departure point, stored by the forward pass, so that this pass interpolates once). The reverse
    step needs no array of its own: b is interpolated where the correction needs it.

    The correction is made only where both traces stay inside the domain: where the forward
    point's stencil reaches the ambient ghost beyond an open face (gas leaving the domain), the
    reverse step would compare the cell with air that is not there, and with a clamp range that
    holds the cell's own value (a trace shorter than a cell) the error only ever raises the value,
    a ratchet up to the flame temperature at an outflow face. There o = h, the semi-Lagrangian
    value (and likewise for inflow, through the empty range ``advect_cells_traced`` stores)."""
    tid = wp.tid()
    c = decode(tid, a.shape[1], a.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    own = a[i, j, k]
    res = own
    if solid[i, j, k] <= 0.5:
        hat = h[i, j, k]
        res = hat
        pf = fwd[i, j, k]
        if not touches_open_ghost(pf, wp.vec3i(a.shape[0], a.shape[1], a.shape[2]), open_lo, open_hi):
            bar, blo, bhi = stencil4(h, solid, pf, open_lo, open_hi, ambient, hat)
            corr = wp.min(wp.max(hat + 0.5 * (own - bar), lo4[i, j, k]), hi4[i, j, k])
            res = hat + wp.cw_mul(use_mc, corr - hat)
    o0[i, j, k] = res[0]
    o1[i, j, k] = res[1]
    o2[i, j, k] = res[2]
    o3[i, j, k] = res[3]


@wp.func
def face_cells(f: wp.array3d(dtype=float), comp: int) -> wp.vec3i:
    """Cells per axis of the grid whose ``comp`` faces ``f`` holds."""
    return wp.vec3i(f.shape[0], f.shape[1], f.shape[2]) - axis_unit(comp)


@wp.kernel
def advect_face_sl(f_in: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float),
                   dep: wp.array3d(dtype=wp.vec3), comp: int, open_lo: wp.vec3i, open_hi: wp.vec3i):
    """Semi-Lagrangian step of one MAC velocity component; a departure point beyond an open face
    tangential to the component takes the far field's air at rest (0 m/s, see
    ``advect_face_traced``)."""
    tid = wp.tid()
    c = decode(tid, f_in.shape[1], f_in.shape[2])
    pd = dep[c[0], c[1], c[2]]
    q = pd - face_offset(comp)
    val = lerp_clamped(f_in, q[0], q[1], q[2])
    if beyond_open_face(pd, face_cells(f_in, comp), open_lo, open_hi, comp):
        val = 0.0
    f_out[c[0], c[1], c[2]] = val


@wp.kernel
def advect_face_traced(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                       f_in: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float), comp: int, dtdx: float,
                       open_lo: wp.vec3i, open_hi: wp.vec3i):
    """Semi-Lagrangian step of the MAC velocity component ``comp`` (``f_in`` is u, v or w) with
    the RK2 trace of each face done in place: ``trace_kernel`` and ``advect_face_sl`` in one
    launch, without the departure-point array between them (24 bytes per face less traffic).

    The far field beyond an open face is air at rest: the velocity tangential to an open face
    that flows in through it is 0 m/s (entrained air brings no sideways momentum), while the
    normal component keeps the inside value (zero gradient; the projection then sets the inflow
    the pressure asks for). Extrapolating the tangential velocity too would let a uniform wind
    across an open box persist and grow, since nothing removes it."""
    tid = wp.tid()
    c = decode(tid, f_in.shape[1], f_in.shape[2])
    off = face_offset(comp)
    p = wp.vec3(float(c[0]), float(c[1]), float(c[2])) + off
    v0 = face_centre_velocity(u, v, w, c, comp)
    v1 = sample_velocity(u, v, w, p - (0.5 * dtdx) * v0)
    pd = p - dtdx * v1
    q = pd - off
    val = lerp_clamped(f_in, q[0], q[1], q[2])
    if beyond_open_face(pd, face_cells(f_in, comp), open_lo, open_hi, comp):
        val = 0.0
    f_out[c[0], c[1], c[2]] = val


@wp.kernel
def advect_face_mc(f_orig: wp.array3d(dtype=float), f_hat: wp.array3d(dtype=float),
                   f_bar: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float),
                   dep: wp.array3d(dtype=wp.vec3), fwd: wp.array3d(dtype=wp.vec3), comp: int,
                   open_lo: wp.vec3i, open_hi: wp.vec3i):
    """MacCormack correction with clamping of one MAC velocity component, made only where neither
    trace (``dep``, ``fwd``) leaves the domain through an open face tangential to the component,
    where the far field's air at rest replaces the extrapolated velocity (see
    ``advect_cells_mc2``, ``advect_face_traced``)."""
    tid = wp.tid()
    c = decode(tid, f_orig.shape[1], f_orig.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    pd = dep[i, j, k]
    n = face_cells(f_orig, comp)
    hat = f_hat[i, j, k]
    res = hat
    if not (beyond_open_face(pd, n, open_lo, open_hi, comp) or beyond_open_face(fwd[i, j, k], n, open_lo, open_hi, comp)):
        q = pd - face_offset(comp)
        s = lerp_clamped_mm(f_orig, q[0], q[1], q[2])
        val = hat + 0.5 * (f_orig[i, j, k] - f_bar[i, j, k])
        res = wp.clamp(val, s[1], s[2])
    f_out[i, j, k] = res


# ----------------------------------------------------------------------------------------------
# host stage

def check_scheme(scheme):
    if scheme not in ("semi_lagrangian", "maccormack"):
        raise ValueError(f"advection scheme {scheme!r} must be 'semi_lagrangian' or 'maccormack'")


class Advector:
    """Scratch buffers and launch sequence of the advection stage on one grid."""

    def __init__(self, grid: FluidGrid, device, cell_mc: bool, face_mc: bool):
        self.device = device
        self.shape = grid.shape
        lo, hi = grid.open_flags()
        self.open_lo = wp.vec3i(*lo)
        self.open_hi = wp.vec3i(*hi)
        z3 = lambda s: wp.zeros(s, dtype=float, device=device)  # noqa: E731
        mc_shape = grid.shape if cell_mc else (1, 1, 1)
        self.cell_lo = wp.zeros(mc_shape, dtype=wp.vec4, device=device)
        """Smallest of the four fields over the stencil at each cell centre's departure point,
        packed (MacCormack's clamp; the semi-Lagrangian step traces inside its kernel)."""
        self.cell_hi = wp.zeros(mc_shape, dtype=wp.vec4, device=device)
        """Largest of the four fields there, packed."""
        self.dep_cell_fwd = wp.zeros(mc_shape, dtype=wp.vec3, device=device)
        """Forward-traced points of the cell centres (MacCormack's reverse step)."""
        self.packed = wp.zeros(grid.shape, dtype=wp.vec4, device=device)
        """The four advected fields packed per cell (``pack4``), shape (nx, ny, nz), vec4."""
        self.cell_hat = wp.zeros(mc_shape, dtype=wp.vec4, device=device)
        """Forward semi-Lagrangian results of the four fields, packed (MacCormack)."""
        fs = face_shapes(grid.shape)
        # the semi-Lagrangian velocity traces each face inside its advection kernel
        self.dep_face = [wp.zeros(s, dtype=wp.vec3, device=device) for s in fs] if face_mc else None
        self.dep_face_fwd = [wp.zeros(s, dtype=wp.vec3, device=device) for s in fs] if face_mc else None
        self.face_hat = [z3(s) for s in fs] if face_mc else None
        self.face_bar = [z3(s) for s in fs] if face_mc else None

    def cells(self, u, v, w, dtdx, ins, outs, schemes, solid, ambients, dilute=(0.0, 0.0, 0.0, 0.0)):
        """Advect four cell-centred fields ins -> outs with the MAC velocity (u, v, w) at the start
        of the step; ``schemes``, ``ambients`` (inflow value through open faces) and ``dilute`` (1
        for a density that the flow's expansion dilutes, ``pack4``) per field.
        The four fields are first packed per cell (``pack4``). Then, semi-Lagrangian only:
        one launch (trace and step); with a MacCormack field: two, the forward step (storing its
        result, the range of its stencil and the forward point) and the reverse step with the
        clamped correction."""
        lo, hi, d = self.open_lo, self.open_hi, self.device
        amb = wp.vec4(*[float(a) for a in ambients])
        mc = [1.0 if sc == "maccormack" else 0.0 for sc in schemes]
        a, hat = self.packed, self.cell_hat
        launch(pack4, a, [*ins, a, u, v, w, solid, wp.vec4(*[float(x) for x in dilute]), dtdx], d)
        if not any(mc):
            launch(advect_cells_traced, a, [u, v, w, a, *outs, hat, self.cell_lo, self.cell_hi, self.dep_cell_fwd,
                                               solid, lo, hi, amb, dtdx, 0], d)
            return
        launch(advect_cells_traced, a, [u, v, w, a, *outs, hat, self.cell_lo, self.cell_hi, self.dep_cell_fwd,
                                           solid, lo, hi, amb, dtdx, 1], d)
        launch(advect_cells_mc2, a, [a, hat, *outs, self.cell_lo, self.cell_hi, self.dep_cell_fwd, solid, lo, hi,
                                        amb, wp.vec4(*mc)], d)

    def velocity(self, u, v, w, outs, dtdx, scheme):
        """Self-advection of the MAC velocity (u, v, w) -> outs."""
        d = self.device
        lo, hi = self.open_lo, self.open_hi
        mc = scheme == "maccormack"
        comps = (u, v, w)
        if not mc:
            for c in range(3):
                launch(advect_face_traced, comps[c], [u, v, w, comps[c], outs[c], c, dtdx, lo, hi], d)
            return
        for c in range(3):
            launch(trace_kernel, self.dep_face[c],
                    [u, v, w, self.dep_face[c], self.dep_face_fwd[c], c, dtdx, 1], d)
        for c in range(3):
            f = comps[c]
            hat, bar = self.face_hat[c], self.face_bar[c]
            launch(advect_face_sl, f, [f, hat, self.dep_face[c], c, lo, hi], d)
            launch(advect_face_sl, f, [hat, bar, self.dep_face_fwd[c], c, lo, hi], d)
            launch(advect_face_mc, f, [f, hat, bar, outs[c], self.dep_face[c], self.dep_face_fwd[c], c, lo, hi], d)


def advect_scalar(field, u, v, w, dt: float, grid: FluidGrid, scheme: str = "semi_lagrangian",
                  solid=None, ambient: float = 0.0, density: bool = False):
    """Return the cell-centred ``field`` carried by the MAC velocity (u, v, w) [m/s] over ``dt`` [s].

    ``ambient`` is the value flowing in through open domain faces; ``solid`` (optional occupancy)
    cells keep their value and are never sampled. ``density``: the field is a density [kg/m^3]
    (conservative form: diluted by the flow's expansion, ``pack4``), else a value carried as it is.
    """
    check_scheme(scheme)
    device = field.device
    solid = zeros_like_grid(grid, device) if solid is None else solid
    adv = Advector(grid, device, scheme == "maccormack", False)
    outs = [zeros_like_grid(grid, device) for _ in range(4)]
    adv.cells(u, v, w, float(dt) / grid.dx, (field, field, field, field), outs, (scheme,) * 4, solid, (ambient,) * 4,
              (float(density),) * 4)
    return outs[0]


def advect_velocity(u, v, w, dt: float, grid: FluidGrid, scheme: str = "semi_lagrangian"):
    """Return the MAC velocity (u, v, w) [m/s] advected by itself over ``dt`` [s]."""
    check_scheme(scheme)
    device = u.device
    adv = Advector(grid, device, False, scheme == "maccormack")
    outs = tuple(wp.zeros(s, dtype=float, device=device) for s in face_shapes(grid.shape))
    adv.velocity(u, v, w, outs, float(dt) / grid.dx, scheme)
    return outs
