"""Tetrahedral FFD map between the rest lattice and the deformed lattice (paper 3.4, fig. 6).

Each lattice cell is split into 5 tetrahedra, in one of two mirrored configurations chosen by
the cell parity (i + j + k) % 2 (Ning and Bloomenthal 1993), so that neighbouring cells cut
their shared face along the same diagonal and the split is conforming. Inside a tet the map is
the linear barycentric interpolation of its four vertices: forward rest -> deformed, inverse by
locating the deformed tet and evaluating the same weights on the rest tet.
"""
from __future__ import annotations

import numpy as np
import warp as wp

from . import kernels_tet as KT
from .lattice import Lattice

# corners c = dx + 2 dy + 4 dz; even cells: centre tet on the odd corners, 4 corner tets on the
# even corners; odd cells: the mirror image.
_EVEN = ((1, 2, 4, 7), (0, 1, 2, 4), (3, 1, 2, 7), (5, 1, 4, 7), (6, 2, 4, 7))
_ODD = ((0, 3, 5, 6), (1, 0, 3, 5), (2, 0, 3, 6), (4, 0, 5, 6), (7, 3, 5, 6))

#: Use a BVH for the inverse map above this many tets (brute force below).
BVH_MIN_TETS = 2048
#: A deformed tet whose signed volume ratio (deformed / rest) is at most this is counted as
#: inverted (or nearly flat) by the quality check; the deformers' limiter keeps every tet above it.
MIN_VOLUME_RATIO = 0.05


def tetrahedralize(lattice: Lattice) -> np.ndarray:
    """(5 C, 4) int32 vertex indices of the tets, positively oriented in the rest lattice.

    Tet ``5 c + q`` belongs to cell c.
    """
    nx, ny, nz = lattice.dims
    cv = lattice.cell_vertices()
    ci, cj, ck = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    parity = ((ci + cj + ck) % 2).transpose(2, 1, 0).reshape(-1)
    tets = np.empty((len(cv), 5, 4), dtype=np.int32)
    for q in range(5):
        for par, table in ((0, _EVEN), (1, _ODD)):
            sel = parity == par
            tets[sel, q] = cv[sel][:, list(table[q])]
    tets = tets.reshape(-1, 4)
    x = lattice.rest_np.astype(np.float64)
    m = np.stack([x[tets[:, 1]] - x[tets[:, 0]], x[tets[:, 2]] - x[tets[:, 0]],
                  x[tets[:, 3]] - x[tets[:, 0]]], axis=-1)
    neg = np.linalg.det(m) < 0.0
    tets[neg, 2], tets[neg, 3] = tets[neg, 3].copy(), tets[neg, 2].copy()
    return tets


class TetMap:
    """Forward and inverse tetrahedral FFD on a lattice.

    Call ``update()`` after the lattice deforms (it refreshes the deformed tets' inverse
    matrices and, for large lattices, refits the BVH, and checks the deformed tets' orientation
    and edge lengths on the device); ``inverse()`` does so by default. ``quality_stats()`` reads
    the worst check since its previous call back (host read, once per frame).

    Args:
        lattice: the proxy lattice (its ``deformed`` array is read, never written).
        tolerance: points within this many cells of the lattice (forward) or with barycentric
            weights >= -tolerance (inverse) count as inside.
        use_bvh: locate deformed tets through a wp.Bvh over their bounds; None: when there are
            more than BVH_MIN_TETS tets.

    Attributes:
        tet_vertices (wp.array2d): vertex indices of each tet, shape (T, 4), int32.
        rest_inv (wp.array): inverse edge matrices of the rest tets [1/m], shape (T,), mat33.
        rest_x0 (wp.array): first vertex of each rest tet [m], shape (T,), vec3.
        def_inv (wp.array): inverse edge matrices of the deformed tets [1/m], shape (T,), mat33.
        def_x0 (wp.array): first vertex of each deformed tet [m], shape (T,), vec3.
        def_valid (wp.array): 1 for a deformed tet oriented as at rest and not degenerate, 0
            for an inverted or flat one (the inverse map skips it), shape (T,), int32.
        quality (wp.array): the last update's check, shape (3,), float: smallest signed volume
            ratio deformed / rest [1], number of tets with ratio <= MIN_VOLUME_RATIO, smallest
            tet edge ratio deformed / rest length [1].
        quality_worst (wp.array): the worst of ``quality`` over the updates since the last
            ``quality_stats()`` (min, max, min), shape (3,), float.
        def_lower, def_upper (wp.array): padded bounds of the deformed tets [m], shape (T,).
        bvh (wp.Bvh or None): BVH over the deformed tet bounds.
    """

    def __init__(self, lattice: Lattice, tolerance=1.0e-5, use_bvh=None):
        if not tolerance >= 0.0:
            raise ValueError(f"TetMap: tolerance must be >= 0, got {tolerance}")
        self.lattice = lattice
        self.device = lattice.device
        self.tolerance = float(tolerance)
        self.tet_vertices_np = tetrahedralize(lattice)
        self.tet_count = len(self.tet_vertices_np)
        dev = self.device
        t = self.tet_count
        self.tet_vertices = wp.array(self.tet_vertices_np, dtype=wp.int32, device=dev)
        self.rest_inv = wp.zeros(t, dtype=wp.mat33, device=dev)
        self.rest_x0 = wp.zeros(t, dtype=wp.vec3, device=dev)
        self._rest_valid = wp.zeros(t, dtype=wp.int32, device=dev)
        self.def_inv = wp.zeros(t, dtype=wp.mat33, device=dev)
        self.def_x0 = wp.zeros(t, dtype=wp.vec3, device=dev)
        self.def_valid = wp.zeros(t, dtype=wp.int32, device=dev)
        self.def_lower = wp.zeros(t, dtype=wp.vec3, device=dev)
        self.def_upper = wp.zeros(t, dtype=wp.vec3, device=dev)
        self.quality = wp.zeros(3, dtype=float, device=dev)
        self.quality_worst = wp.zeros(3, dtype=float, device=dev)
        lo_tmp = wp.zeros(t, dtype=wp.vec3, device=dev)
        hi_tmp = wp.zeros(t, dtype=wp.vec3, device=dev)
        wp.launch(KT.tet_update, t,
                  [self.tet_vertices, lattice.rest, 0.0, self.rest_inv, self.rest_x0,
                   self._rest_valid, lo_tmp, hi_tmp], device=dev)
        self.use_bvh = (t > BVH_MIN_TETS) if use_bvh is None else bool(use_bvh)
        self.bvh = None
        self._update_tets()
        wp.copy(self.quality_worst, self.quality)
        if self.use_bvh:
            self.bvh = wp.Bvh(self.def_lower, self.def_upper)
        self._lat_lo = wp.vec3(*lattice.lo.tolist())
        self._lat_cell = wp.vec3(*lattice.cell_size.tolist())

    def _update_tets(self):
        wp.launch(KT.tet_update, self.tet_count,
                  [self.tet_vertices, self.lattice.deformed, 10.0 * self.tolerance,
                   self.def_inv, self.def_x0, self.def_valid, self.def_lower, self.def_upper],
                  device=self.device)
        self.check()

    def check(self):
        """The device check of the deformed lattice (kernels, no host read): signed volume ratio
        and edge ratio of every tet into ``quality``, folded into ``quality_worst``."""
        dev = self.device
        wp.launch(KT.quality_reset, 1, [self.quality], device=dev)
        wp.launch(KT.tet_quality, self.tet_count,
                  [self.tet_vertices, self.lattice.rest, self.lattice.deformed,
                   float(MIN_VOLUME_RATIO), self.quality], device=dev)
        wp.launch(KT.quality_accumulate, 1, [self.quality, self.quality_worst], device=dev)

    def quality_stats(self, reset: bool = True) -> dict:
        """Host read: the worst lattice check since the previous call (or construction).

        Returns:
            {"min_volume_ratio": smallest signed volume ratio deformed / rest of any tet [1],
            "inverted_tets": largest number of tets with ratio <= MIN_VOLUME_RATIO in one update,
            "min_edge_ratio": smallest tet edge length / its rest length [1]}. With ``reset`` the
            accumulation starts again from the current lattice.
        """
        w = self.quality_worst.numpy().copy()  # on the CPU numpy() is a view of the array
        if reset:
            wp.copy(self.quality_worst, self.quality)
        return {"min_volume_ratio": float(w[0]), "inverted_tets": int(round(float(w[1]))),
                "min_edge_ratio": float(w[2])}

    def update(self):
        """Refreshes the deformed tets from lattice.deformed (kernels; capturable)."""
        self._update_tets()
        if self.bvh is not None:
            self.bvh.refit()

    @property
    def bvh_id(self) -> int:
        """BVH handle for inverse_point (0 when brute force)."""
        return self.bvh.id if self.bvh is not None else 0

    def forward_args(self) -> tuple:
        """Arguments after ``x`` of ``kernels_tet.forward_point`` for use in other kernels."""
        nx, ny, nz = self.lattice.dims
        return (self._lat_lo, self._lat_cell, nx, ny, nz, self.tolerance, self.tet_vertices,
                self.rest_inv, self.rest_x0, self.lattice.deformed)

    def inverse_args(self) -> tuple:
        """Arguments after ``x`` of ``kernels_tet.inverse_point`` for use in other kernels."""
        return (self.tet_count, self.tolerance, self.tet_vertices, self.def_inv, self.def_x0,
                self.def_valid, self.lattice.rest, wp.uint64(self.bvh_id), int(self.use_bvh))

    def _outputs(self, n, out, out_tet, out_bary):
        dev = self.device
        out = wp.empty(n, dtype=wp.vec3, device=dev) if out is None else out
        out_tet = wp.empty(n, dtype=wp.int32, device=dev) if out_tet is None else out_tet
        out_bary = wp.empty(n, dtype=wp.vec4, device=dev) if out_bary is None else out_bary
        return out, out_tet, out_bary

    def forward(self, points, out=None, out_tet=None, out_bary=None):
        """Rest points [m] -> deformed-local points [m] (batch kernel).

        Args:
            points: wp.array of vec3, local (rest) positions [m], shape (n,).
            out, out_tet, out_bary: optional output arrays (n,) of vec3, int32, vec4.

        Returns:
            (deformed positions [m], tet index or -1 outside the lattice, barycentric weights).
        """
        out, out_tet, out_bary = self._outputs(len(points), out, out_tet, out_bary)
        wp.launch(KT.forward_batch, len(points), [points, *self.forward_args(), out, out_tet,
                                                  out_bary], device=self.device)
        return out, out_tet, out_bary

    def inverse(self, points, out=None, out_tet=None, out_bary=None, refresh=True):
        """Deformed-local points [m] -> rest points [m] (batch kernel).

        Args:
            points: wp.array of vec3, deformed-local positions [m], shape (n,).
            out, out_tet, out_bary: optional output arrays (n,) of vec3, int32, vec4.
            refresh: call update() first.

        Returns:
            (rest positions [m], tet index or -1 where no deformed tet contains the point,
            barycentric weights).
        """
        if refresh:
            self.update()
        out, out_tet, out_bary = self._outputs(len(points), out, out_tet, out_bary)
        wp.launch(KT.inverse_batch, len(points), [points, *self.inverse_args(), out, out_tet,
                                                  out_bary], device=self.device)
        return out, out_tet, out_bary
