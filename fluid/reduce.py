"""Launch helpers and block reductions: how firesim's kernels sum or take the maximum over a whole grid.

A reduction kernel is a tiled launch of ``blocks`` blocks of ``BLOCK_DIM`` threads (one thread per
block on the CPU, where Warp runs a block as a single lane). Each thread walks a grid-stride share
of the ``n`` items (``for c in range(first, n, stride)`` with ``first, stride = grid_stride(n,
blocks)``), accumulates locally, and the block combines its threads' values in shared memory
(``block_sum``, ``block_max``) before one atomic per block goes to the result. On a GPU this keeps
every SM busy (a launch of a few thousand threads cannot cover the memory latency) while the
atomics on the result stay a few per SM; a per-cell atomic on one address serialises the whole grid.
"""
import math
from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})

BLOCK_DIM = 256
"""Threads per block on CUDA (Warp's default block size, so no module is compiled twice)."""

CPU_BLOCKS = 64
"""Blocks (single-lane) of a reduction on the CPU, whose backend runs a launch on one core."""

BLOCKS_PER_SM = 8
"""Resident blocks per SM a reduction asks for on CUDA: 8 x 256 threads fill an SM."""


def reduction_blocks(device, n: int) -> int:
    """Blocks of a reduction over ``n`` items on ``device`` (a ``wp.Device``)."""
    n = max(int(n), 1)
    if device.is_cpu:
        return min(n, CPU_BLOCKS)
    return max(1, min(math.ceil(n / BLOCK_DIM), BLOCKS_PER_SM * max(int(device.sm_count), 1)))


def launch(kernel, arr, inputs: list, device) -> None:
    """Launches the per-item ``kernel`` flat over the items of ``arr`` (one thread per cell or face)."""
    wp.launch(kernel, dim=arr.size, inputs=inputs, device=device)


def launch_reduce_over(kernel, arr, inputs: list, device) -> None:
    """A reduction ``kernel`` over the items of ``arr`` (``launch_reduce`` with ``n = arr.size``)."""
    launch_reduce(kernel, arr.size, inputs, device)


def launch_reduce(kernel, n: int, inputs: list, device, blocks: int | None = None) -> None:
    """Launches the reduction ``kernel`` over ``n`` items; the kernel's last two arguments are
    ``n`` and ``blocks`` (appended here)."""
    device = wp.get_device(device)
    blocks = reduction_blocks(device, n) if blocks is None else blocks
    wp.launch_tiled(kernel, dim=[blocks], inputs=[*inputs, int(n), blocks], block_dim=BLOCK_DIM, device=device)


@wp.func
def grid_stride(blk: int, lane: int, blocks: int) -> wp.vec2i:
    """(first item, stride) of the thread ``lane`` of block ``blk`` in a launch of ``blocks``."""
    bd = wp.block_dim()
    return wp.vec2i(blk * bd + lane, blocks * bd)


@wp.func
def block_sum(out: wp.array(dtype=wp.float64), slot: int, value: wp.float64):
    """out[slot] += the sum of ``value`` over the threads of the block (every thread must call)."""
    wp.tile_atomic_add(out, wp.tile_sum(wp.tile(value)), offset=slot)


@wp.func
def block_max(out: wp.array(dtype=float), slot: int, value: float, lane: int):
    """out[slot] = max(out[slot], the maximum of ``value`` over the block) (every thread must call)."""
    m = wp.tile_max(wp.tile(value))
    if lane == 0:
        wp.atomic_max(out, slot, m[0])


@wp.kernel
def flag_nonfinite(a: wp.array(dtype=Any), flags: wp.array(dtype=wp.int32), slot: int):
    """flags[slot] = 1 if any element of the flat array ``a`` holds a NaN or an Inf (scalars,
    vectors or matrices of floats). A plain store, no atomic: every writer writes the same 1."""
    i = wp.tid()
    if not wp.isfinite(a[i]):
        flags[slot] = 1
