"""Once-per-frame statistics of the fluid: block reductions (``fluid.reduce``) over the grid for the
frame's maxima and totals and for the CFL substep count. Read on the host once per frame, never
inside a substep.
"""
from __future__ import annotations

import warp as wp
from fluid.sampling import component, decode
from fluid.reduce import block_max, block_sum, grid_stride

wp.set_module_options({"enable_backward": False})


@wp.kernel
def field_stats(temperature: wp.array3d(dtype=float), fuel: wp.array3d(dtype=float),
                smoke: wp.array3d(dtype=float), solid: wp.array3d(dtype=float), cell_volume: float,
                top_axis: int, top_index: int,
                max_out: wp.array(dtype=float), sums: wp.array(dtype=wp.float64), n: int, blocks: int):
    """max_out[0] = max gas temperature [K] (0 before: temperatures are > 0), max_out[1] = the same
    over the layer of cells ``top_index`` along ``top_axis`` (the top layer; top_axis -1: none);
    sums[0] = fuel [kg], sums[1] = smoke [kg] (all cells). A reduction (``launch_reduce``)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    tmax = float(0.0)
    ttop = float(0.0)
    fsum = wp.float64(0.0)
    ssum = wp.float64(0.0)
    for tid in range(gs[0], n, gs[1]):
        c = decode(tid, fuel.shape[1], fuel.shape[2])
        i = c[0]
        j = c[1]
        k = c[2]
        if solid[i, j, k] <= 0.5:
            tmax = wp.max(tmax, temperature[i, j, k])
            if top_axis >= 0 and component(c, top_axis) == top_index:  # by selects: no local-memory vector on CUDA
                ttop = wp.max(ttop, temperature[i, j, k])
        fsum += wp.float64(fuel[i, j, k] * cell_volume)
        ssum += wp.float64(smoke[i, j, k] * cell_volume)
    block_max(max_out, 0, tmax, lane)
    block_max(max_out, 1, ttop, lane)
    block_sum(sums, 0, fsum)
    block_sum(sums, 1, ssum)


@wp.kernel
def max_cell_speed(u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                   sy: int, sz: int, max_out: wp.array(dtype=float), n: int, blocks: int):
    """max_out[0] = max over cells of |(max|u|, max|v|, max|w|) over the cell's faces| [m/s]
    (0 before). A reduction (``launch_reduce``)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    largest = float(0.0)
    for tid in range(gs[0], n, gs[1]):
        c = decode(tid, sy, sz)
        i = c[0]
        j = c[1]
        k = c[2]
        a = wp.max(wp.abs(u[i, j, k]), wp.abs(u[i + 1, j, k]))
        b = wp.max(wp.abs(v[i, j, k]), wp.abs(v[i, j + 1, k]))
        e = wp.max(wp.abs(w[i, j, k]), wp.abs(w[i, j, k + 1]))
        largest = wp.max(largest, wp.sqrt(a * a + b * b + e * e))
    block_max(max_out, 0, largest, lane)
