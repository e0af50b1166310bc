"""The sub-grid flame's cover of a solid's surface cells [0..1], on the solid's local grid (SI units).

``solid/params.py`` states the model: a surface cell is covered by ``F = max(gas flame,
attachment)``, where the gas flame is the fluid's flame intensity next to it (``gas_flame``, a
coupling input) and the attachment ``clamp(1 - d / flame_attachment_length, 0, 1)`` falls with the
distance d [m] from the nearest *anchor*: a cell that pyrolyses at or above its ignition
temperature with a gas flame of at least ``ANCHOR`` next to it (a burning zone the fluid's flame
stands on). The flow along the spread direction s (the unit vector from the anchor to the cell, in
the solid's local frame) at that cell is

    u = flame_buoyant_speed (up . s) + min(v . s, 0)

the sub-grid flame's own buoyant flow up along the surface (``gas_up``, up in the local frame) and
the part of the resolved gas velocity v (``gas_velocity``, sampled one fluid cell off the surface)
that flows toward the anchor, both along the surface: up and v with their parts along the surface's
outward normal n (from phi) removed, ``up - (up . n) n``. A flow normal to the surface runs onto or
off it (at the underside of a horizontal stick the buoyant flow and the air drawn in rise onto the
surface), not along the spread; counted, it cut the attachment of a stick's underside, whose nearest
anchor is the burning top 2 mm above it (s straight down), to nothing, and the underside of the
shipped match stopped burning after 9 s (docs/physics.md, "The underside burns too").

Where u < 0 (an opposed flow) it shortens the attachment length L to ``L / (1 + |u| L / flame_gas_diffusivity)``: de Ris's heated length of opposed-flow flame spread,
alpha / |u|, joined to L where the flow stops. Where u > 0 (concurrent) it lengthens it to
``min(L (1 + u L / alpha), flame_concurrent_reach)``: the flame's leading edge is carried
downstream over the time L^2 / alpha that heat takes to diffuse across a layer of its thickness,
the same Peclet number u L / alpha as the opposed case, bounded by the length a small flame can
lie along a surface (0, the default, or any value at most L turns the lengthening off). The
resolved flow's concurrent part is left out: one fluid cell off a 2 mm stick lies in the plume
above the flame, not in its stand-off, and its drift along the stick does not say how the
sub-grid flame lies (counted, it sped the level match's front at 3.75 mm cells from 3.3 to 5.0 mm/s
as the resolved plume drifted toward the tail; docs/physics.md). This is what makes a match spread
slower with its head up (the front descends against the buoyant flow) than level, and faster with
its head down (the front climbs inside the flow its own flame drives). A surface facing down keeps
``flame_underside_share`` of the attachment (its cosine with up, ``surface_up``, from the
coupling): the buoyant flow lays the flame over the upper side.
``thermal.conduct`` applies ``F h_f (T_f - T)``.

The distance comes from the jump flooding algorithm (Rong and Tan 2006): every cell keeps the
position of the nearest anchor it has seen; passes with steps of 2^k, ..., 2, 1 cells (then one more
of 1 cell) look at the 26 cells at that step, so a reach of R cells takes about log2(R) + 2 passes
whatever the grid. Every pass is one launch, no host reads.
"""
import math

import warp as wp

wp.set_module_options({"enable_backward": False})

from .levelset import cell_center, outward_normal  # noqa: E402
from .thermal import MaterialParams  # noqa: E402

ANCHOR = 0.005
"""Least gas flame intensity next to a burning cell for the sub-grid flame to stand on it [0..1]: the
gas there burns (a reaction rate above 0.5 % of the fluid's ``flame_reference_rate``, or one within
the flame field's lifetime, ~ 0.2 s at the default ``flame_dissipation``). It is low on purpose: the
flame intensity of a cell is a reaction rate per volume, so it falls as the cells grow coarser
around a flame of the same size."""
NONE = wp.constant(1.0e30)  # "no anchor seen" [m]


@wp.kernel
def anchor_seed(temperature: wp.array3d[float], rate: wp.array3d[float], gas_flame: wp.array3d[float],
                material_id: wp.array3d[wp.int32], materials: wp.array[MaterialParams], origin: wp.vec3, dx: float,
                anchor: float, seed: wp.array3d[wp.vec3]):
    """seed = the cell's centre [m] where it is an anchor (pyrolysing, at or above its ignition
    temperature, gas flame >= anchor next to it), else (NONE, NONE, NONE)."""
    i, j, k = wp.tid()
    s = wp.vec3(NONE)
    if rate[i, j, k] > 0.0 and gas_flame[i, j, k] >= anchor:
        if temperature[i, j, k] >= materials[material_id[i, j, k]].ignition_temperature:
            s = cell_center(origin, dx, i, j, k)
    seed[i, j, k] = s


@wp.kernel
def jump(src: wp.array3d[wp.vec3], dst: wp.array3d[wp.vec3], origin: wp.vec3, dx: float, step: int,
         nx: int, ny: int, nz: int):
    """One jump flooding pass: the nearest of the anchors known to this cell and to the 26 cells
    ``step`` cells away."""
    i, j, k = wp.tid()
    x = cell_center(origin, dx, i, j, k)
    best = src[i, j, k]
    bd = wp.length_sq(best - x)
    for a in range(-1, 2):
        for b in range(-1, 2):
            for c in range(-1, 2):
                ii = i + a * step
                jj = j + b * step
                kk = k + c * step
                if ii >= 0 and jj >= 0 and kk >= 0 and ii < nx and jj < ny and kk < nz:
                    q = src[ii, jj, kk]
                    if q[0] < NONE:
                        d = wp.length_sq(q - x)
                        if d < bd:
                            bd = d
                            best = q
    dst[i, j, k] = best


@wp.kernel
def cover(seed: wp.array3d[wp.vec3], gas_flame: wp.array3d[float], gas_velocity: wp.array3d[wp.vec3],
          gas_up: wp.array3d[wp.vec3], surface_up: wp.array3d[float], area: wp.array3d[float], phi: wp.array3d[float],
          material_id: wp.array3d[wp.int32],
          materials: wp.array[MaterialParams],
          origin: wp.vec3, dx: float, use_seed: int, attachment_only: int, out: wp.array3d[float]):
    """The flame's cover of each surface cell: max(gas flame, clamp(1 - d / L, 0, 1)), where the
    reach L = flame_reach / (1 + |u| flame_reach / alpha) shrinks with a flow u < 0 toward the
    nearest anchor (opposed) and L = min(flame_reach (1 + u flame_reach / alpha), flame_concurrent)
    grows with a flow u > 0 away from it (concurrent), u = flame_buoyant (up . s) + min(v . s, 0)
    along the spread direction s (the module docstring), the attachment scaled by
    1 - (1 - flame_under) max(0, -c) for a surface facing down (c the cosine of its normal with up); 0 off
    the surface. With ``attachment_only`` 1, the attachment alone (the gas flame left out)."""
    i, j, k = wp.tid()
    f = float(0.0)
    if area[i, j, k] > 0.0:
        if attachment_only == 0:
            f = wp.clamp(gas_flame[i, j, k], 0.0, 1.0)
        m = materials[material_id[i, j, k]]
        reach = m.flame_reach
        if use_seed != 0 and reach > 0.0:
            q = seed[i, j, k]
            if q[0] < NONE:
                r = cell_center(origin, dx, i, j, k) - q
                d = wp.length(r)
                if d > 0.0 and m.flame_alpha > 0.0:
                    # the flow along the spread (positive: away from the anchor): the sub-grid flame's own
                    # buoyant flow, and the resolved flow's part toward the anchor (opposed), each along the
                    # surface (its part normal to the surface flows onto or off it, not along the spread)
                    n = outward_normal(phi, i, j, k, phi.shape[0], phi.shape[1], phi.shape[2])
                    up = gas_up[i, j, k]
                    v = gas_velocity[i, j, k]
                    up = up - wp.dot(up, n) * n
                    v = v - wp.dot(v, n) * n
                    along = (m.flame_buoyant * wp.dot(up, r) + wp.min(wp.dot(v, r), 0.0)) / d
                    if along < 0.0:
                        reach = reach / (1.0 - along * reach / m.flame_alpha)
                    else:
                        reach = wp.min(reach * (1.0 + along * reach / m.flame_alpha), m.flame_concurrent)
                side = 1.0 - (1.0 - m.flame_under) * wp.max(-surface_up[i, j, k], 0.0)
                f = wp.max(f, side * wp.clamp(1.0 - d / reach, 0.0, 1.0))
    out[i, j, k] = f


def jump_steps(reach: float, dx: float) -> list[int]:
    """The jump flooding steps [cells] for a reach of ``reach`` [m] on cells of ``dx`` [m]:
    2^k >= the reach in cells down to 1, then 1 again; [] for no reach."""
    if reach <= 0.0:
        return []
    n = max(1, int(math.ceil(reach / dx)))
    top = 1 << max(0, int(math.ceil(math.log2(n))))
    steps = []
    while top >= 1:
        steps.append(top)
        top //= 2
    return steps + [1]


def flame_cover(temperature, rate, gas_flame, gas_velocity, gas_up, surface_up, area, phi, material_id, materials,
                origin, dx: float, reach: float, seed_a, seed_b, out, device, attachment_only: bool = False) -> None:
    """The sub-grid flame's cover [0..1] of every surface cell into ``out`` (see the module
    docstring); ``reach`` [m] is the largest attachment length of the body's materials, ``seed_a`` and
    ``seed_b`` vec3 scratch of the grid's shape. With ``attachment_only``, the attachment alone,
    without the gas flame's share (the coupling's sub-grid gas weight). Launches only."""
    nx, ny, nz = temperature.shape
    steps = jump_steps(reach, dx)
    src = seed_a
    if steps:
        wp.launch(anchor_seed, temperature.shape, [temperature, rate, gas_flame, material_id, materials, origin, dx,
                                                   float(ANCHOR), seed_a], device=device)
        dst = seed_b
        for st in steps:
            wp.launch(jump, temperature.shape, [src, dst, origin, dx, int(st), nx, ny, nz], device=device)
            src, dst = dst, src
    wp.launch(cover, temperature.shape, [src, gas_flame, gas_velocity, gas_up, surface_up, area, phi, material_id, materials,
                                         origin, dx, int(bool(steps)), int(bool(attachment_only)), out], device=device)
