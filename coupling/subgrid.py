"""The sub-grid gas temperature a solid's surface sees: the resolved excess heat of each gas cell,
shared over the surface beneath it by where the sub-grid flame stands (SI units: m, K).

The coupling reads the gas temperature one fluid cell off a solid's surface, trilinearly
(``kernels.sample_gas_temperature``). Where a fluid cell is wider than the flame's leading edge, a
gas cell over the edge of a burning zone is hot as a whole, and every surface point that reads it
would see that heat: unburnt wood a cell ahead of the front would be heated as if the flame stood
over it, a preheat that grows with the cell (docs/physics.md, "What the surface reads of the
gas"). This module shares each gas cell's excess temperature over the ambient among the surface
cells that read it, by a sub-grid weight

    w = 1                                   on burning or charred surface (pyrolysing, or char > 0)
    w = max(FLOOR, A)                       on unburnt surface, A the sub-grid flame's attachment

(``solid.flame``: 1 at the burning zone, falling to 0 over the attachment length ahead of it,
longer with a concurrent flow, shorter with an opposed one). A surface cell then reads

    T_seen = T_amb + sum_c b_c (T_c - T_amb) min(w / m_c, 1),   m_c = sum_s b_sc a_s w_s / sum_s b_sc a_s

over the trilinear stencil cells c of its sample point (weights b_c), m_c the area-weighted mean
weight of the surface cells that read gas cell c (areas a_s). Burning and charred surface (w = 1 >=
m_c) keeps the trilinear reading; unburnt surface under a gas cell that a burning zone also reads
sees only its share w / m_c of that cell's excess, the rest of its heat coming from the sub-grid
flame's own flux (``thermal.conduct``: the cover's share exchanges with the flame). Where all the
surface under a gas cell has one weight (cells fine against the flame's leading edge, a cell away
from any front, no flame at all) the share is 1 and T_seen is the trilinear reading: the model
vanishes as the cells resolve the flame. It never reads hotter than the trilinear value. This is
the surface-side counterpart of a fire code's sub-grid wall model (FDS Technical Reference Guide,
"convective heat transfer to solid surfaces"): the first gas cell's temperature is not the gas
temperature at every point of the wall beneath it.

Three launches over the solid's cells (splat, read, clear), two float accumulators on the fluid
grid that are zero between substeps. No host reads.
"""
import warp as wp

from fluid.sampling import cell_stencil

wp.set_module_options({"enable_backward": False})

FLOOR = 0.05
"""Least weight of unburnt surface [-]: unburnt wood beyond the flame's reach, under a gas cell that
a burning zone also reads, keeps at least 1/20 of the share per area that the burning zone's mean
weight gives (all of it where the cell's readers are all such wood)."""


@wp.func
def _corner(q: int, f: wp.vec3) -> float:
    di = q & 1
    dj = (q >> 1) & 1
    dk = (q >> 2) & 1
    return wp.where(di == 1, f[0], 1.0 - f[0]) * wp.where(dj == 1, f[1], 1.0 - f[1]) * wp.where(dk == 1, f[2], 1.0 - f[2])


@wp.kernel
def splat_weights(area: wp.array3d(dtype=float), rate: wp.array3d(dtype=float), charred: wp.array3d(dtype=float),
                  attachment: wp.array3d(dtype=float), gas_point: wp.array3d(dtype=wp.vec3), least: float,
                  f_origin: wp.vec3, f_dx: float, nx: int, ny: int, nz: int,
                  weight: wp.array3d(dtype=float), sum_w: wp.array3d(dtype=float), sum_a: wp.array3d(dtype=float)):
    """Each surface cell's weight w (module docstring) into ``weight``; a w b and a b [m^2] added to
    the fluid accumulators ``sum_w`` and ``sum_a`` at the trilinear stencil of its gas sample point."""
    i, j, k = wp.tid()
    a = area[i, j, k]
    if a <= 0.0:
        return
    w = wp.max(least, wp.clamp(attachment[i, j, k], 0.0, 1.0))
    if rate[i, j, k] > 0.0 or charred[i, j, k] > 0.0:
        w = 1.0
    weight[i, j, k] = w
    c, f = cell_stencil(f_origin, f_dx, nx, ny, nz, gas_point[i, j, k])
    for q in range(8):
        b = _corner(q, f)
        if b > 0.0:
            ii = c[0] + (q & 1)
            jj = c[1] + ((q >> 1) & 1)
            kk = c[2] + ((q >> 2) & 1)
            wp.atomic_add(sum_w, ii, jj, kk, a * w * b)
            wp.atomic_add(sum_a, ii, jj, kk, a * b)


@wp.kernel
def read_temperature(area: wp.array3d(dtype=float), weight: wp.array3d(dtype=float),
                     gas_point: wp.array3d(dtype=wp.vec3), ambient: float,
                     f_origin: wp.vec3, f_dx: float, nx: int, ny: int, nz: int, temperature: wp.array3d(dtype=float),
                     sum_w: wp.array3d(dtype=float), sum_a: wp.array3d(dtype=float),
                     gas_temperature: wp.array3d(dtype=float)):
    """T_seen [K] of each surface cell (module docstring) into ``gas_temperature``; cells off the
    surface keep their trilinear reading."""
    i, j, k = wp.tid()
    if area[i, j, k] <= 0.0:
        return
    w = weight[i, j, k]
    c, f = cell_stencil(f_origin, f_dx, nx, ny, nz, gas_point[i, j, k])
    excess = float(0.0)
    for q in range(8):
        b = _corner(q, f)
        ii = c[0] + (q & 1)
        jj = c[1] + ((q >> 1) & 1)
        kk = c[2] + ((q >> 2) & 1)
        share = float(1.0)
        sw = sum_w[ii, jj, kk]
        if b > 0.0 and sw > 0.0:
            share = wp.min(w * sum_a[ii, jj, kk] / sw, 1.0)
        excess += b * (temperature[ii, jj, kk] - ambient) * share
    gas_temperature[i, j, k] = ambient + excess


@wp.kernel
def clear_sums(area: wp.array3d(dtype=float), gas_point: wp.array3d(dtype=wp.vec3),
               f_origin: wp.vec3, f_dx: float, nx: int, ny: int, nz: int,
               sum_w: wp.array3d(dtype=float), sum_a: wp.array3d(dtype=float)):
    """Zeroes the accumulators where ``splat_weights`` wrote (cheaper than a fill of the fluid grid)."""
    i, j, k = wp.tid()
    if area[i, j, k] <= 0.0:
        return
    c, f = cell_stencil(f_origin, f_dx, nx, ny, nz, gas_point[i, j, k])
    for q in range(8):
        ii = c[0] + (q & 1)
        jj = c[1] + ((q >> 1) & 1)
        kk = c[2] + ((q >> 2) & 1)
        sum_w[ii, jj, kk] = 0.0
        sum_a[ii, jj, kk] = 0.0
