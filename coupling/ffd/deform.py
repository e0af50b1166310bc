"""Deformation of the proxy lattice from the mapped face values (paper 3.3, 4, 5).

Every deformer keeps a permanent, time-integrated state (bend angles, fold amounts, contraction
strains) and rebuilds the deformed vertices from that state alone on each ``update(dt)``, so the
result does not depend on how the time was cut into steps (docs/ffd.md). ``update`` launches
kernels only (no host reads) and can be captured in a CUDA graph; ``stats()`` reads back.
"""
from __future__ import annotations

import math

import numpy as np
import warp as wp

from . import kernels as K
from .lattice import Lattice
from .mapping import FaceMap
from .params import ANCHORS, FFDParams

_ANCHORS = {name: i for i, name in enumerate(ANCHORS)}  # the kernels' anchor codes

#: A stick cell's inner side edge keeps at least this fraction of its rest length.
MIN_INNER_EDGE = 0.2


def stick_geometric_angle_limit(seg_len: float, width_a: float, width_b: float) -> float:
    """Largest segment bend [rad] at which no side edge shrinks below MIN_INNER_EDGE of its length.

    A segment bent by theta about its centre has inner edge length h cos(theta/2) - 2 w
    sin(theta/2) for half-width w; w is taken as the half cross-section diagonal (safe in every
    bend direction).
    """
    w = 0.5 * math.hypot(width_a, width_b)
    r = 2.0 * w / seg_len
    return 2.0 * (math.acos(MIN_INNER_EDGE / math.sqrt(1.0 + r * r)) - math.atan(r))


class StickDeformer:
    """Bending of a 1x1xN stick lattice, paper eq. 1-3 and fig. 5.

    Per segment s and per pair of opposing side faces (i, j) = (+a, -a) and (+b, -b):
    d(theta)/dt = alpha (T_i - T_j) + beta (P_i - P_j) when all four values pass the thresholds,
    saturated at ``max_rotation_rate``, theta clamped to the segment's angle limit. The segment
    bends toward the face with the larger value (the side that contracts more). The lattice is
    rebuilt from the angles as a chain of rigid segment rotations about the segment centres.

    Args:
        lattice: a "stick" lattice.
        faces: its FaceMap.
        params: FFD parameters.

    Attributes:
        theta (wp.array): accumulated bend angles [rad] per segment, shape (N,), dtype vec2:
            (toward +a, toward +b), a = (L+1)%3, b = (L+2)%3 for long axis L.
        station_rot (wp.array): rotation of each cross-section, shape (N+1,), dtype mat33.
        station_pos (wp.array): deformed axis point of each cross-section [m], shape (N+1,),
            dtype vec3.
        max_angle (float): the per-segment angle limit in use [rad].
    """

    def __init__(self, lattice: Lattice, faces: FaceMap, params: FFDParams):
        if lattice.kind != "stick":
            raise ValueError(f"StickDeformer: lattice kind must be 'stick', got {lattice.kind!r}")
        self.lattice, self.faces, self.params = lattice, faces, params
        self.device = lattice.device
        L = lattice.long_axis
        self.seg_count = lattice.dims[L]
        self.seg_len = float(lattice.cell_size[L])
        a, b = (L + 1) % 3, (L + 2) % 3
        origin = 0.5 * (lattice.lo + lattice.hi)
        origin[L] = lattice.lo[L]
        self.axis_origin = wp.vec3(*origin.tolist())
        self.max_angle = min(params.max_cell_angle,
                             stick_geometric_angle_limit(self.seg_len, lattice.cell_size[a],
                                                         lattice.cell_size[b]))
        self.theta = wp.zeros(self.seg_count, dtype=wp.vec2, device=self.device)
        self.station_rot = wp.zeros(self.seg_count + 1, dtype=wp.mat33, device=self.device)
        self.station_pos = wp.zeros(self.seg_count + 1, dtype=wp.vec3, device=self.device)

    def state_arrays(self) -> dict:
        """The arrays that carry this deformer from one update to the next (checkpointed): the
        accumulated segment angles [rad] and the chain of stations built from them."""
        return {"theta": self.theta, "station_rot": self.station_rot, "station_pos": self.station_pos}

    def reset(self):
        """Straight stick, no accumulated bend."""
        self.theta.zero_()
        self.lattice.reset()

    def update(self, dt: float):
        """Integrates the bend rates over dt [s] and rebuilds the deformed lattice."""
        p, lat = self.params, self.lattice
        if not p.enabled:
            return
        wp.launch(K.stick_rate, self.seg_count,
                  [self.faces.face_temperature, self.faces.face_pyrolysis, lat.long_axis,
                   float(p.alpha), float(p.beta), float(p.temperature_threshold),
                   float(p.pyrolysis_threshold), float(p.max_rotation_rate),
                   float(self.max_angle), float(dt), self.theta], device=self.device)
        self.rebuild()

    def rebuild(self):
        """Deformed vertices from the accumulated angles alone."""
        lat = self.lattice
        wp.launch(K.stick_chain, 1,
                  [self.theta, self.seg_count, lat.long_axis, self.axis_origin, self.seg_len,
                   _ANCHORS[self.params.anchor], self.station_rot, self.station_pos],
                  device=self.device)
        wp.launch(K.stick_vertices, lat.vertex_count,
                  [lat.rest, lat.dims[0], lat.dims[1], lat.long_axis, self.axis_origin,
                   self.seg_len, self.station_rot, self.station_pos, lat.deformed],
                  device=self.device)

    def stats(self) -> dict:
        """Host read: total and largest segment bend [rad]."""
        th = np.linalg.norm(self.theta.numpy(), axis=1)
        return {"bend_total": float(th.sum()), "bend_max_segment": float(th.max(initial=0.0))}


class _Springs:
    """The lattice's spring network on the device (axis edges, face and body diagonals)."""

    def __init__(self, lattice: Lattice):
        pairs, rest, is_edge = lattice.springs(diagonals=True)
        dev = lattice.device
        self.count = len(pairs)
        self.pairs = wp.array(pairs, dtype=wp.int32, device=dev)
        self.rest0 = wp.array(rest, dtype=float, device=dev)
        self.rest_len = wp.array(rest, dtype=float, device=dev)
        self.is_edge = is_edge
        self.pairs_np, self.rest0_np = pairs, rest
        e = np.nonzero(is_edge)[0]
        self.edge_pairs = wp.array(pairs[e], dtype=wp.int32, device=dev)
        self.edge_rest0 = wp.array(rest[e], dtype=float, device=dev)
        self.corr = wp.zeros(lattice.vertex_count, dtype=wp.vec3, device=dev)
        self.cnt = wp.zeros(lattice.vertex_count, dtype=float, device=dev)
        self.residual = wp.zeros(2, dtype=float, device=dev)

    def iterate(self, x, iterations, stretch_only, max_stretch, rest_len=None, omega=1.0):
        rest_len = self.rest_len if rest_len is None else rest_len
        for _ in range(iterations):
            wp.launch(K.spring_project, self.count,
                      [x, self.pairs, rest_len, int(stretch_only), float(max_stretch), self.corr,
                       self.cnt], device=x.device)
            wp.launch(K.spring_apply, len(x), [x, self.corr, self.cnt, float(omega)],
                      device=x.device)

    def measure(self, x, pairs, rest_len, ref_len):
        """Launches the residual kernel into self.residual (read it on the host later)."""
        wp.launch(K.fill_float, 2, [self.residual, -1.0e30], device=x.device)
        wp.launch(K.spring_residual, len(rest_len), [x, pairs, rest_len, ref_len, self.residual],
                  device=x.device)


class SheetDeformer:
    """Folding of an NxMx1 sheet lattice, paper eq. 4-6, with spring relaxation (fig. 9).

    Per cell i the fold amount D_i [rad] integrates eq. 3 over time from its top (+n) and bottom
    (-n) faces. The lattice is rebuilt from the rest lattice and all D_i by eq. 4 (see
    kernels.sheet_displace for the directions), then ``relax_iterations`` Jacobi iterations pull
    springs stretched beyond (1 + max_stretch) of their initial length back to that length.

    Args:
        lattice: a "sheet" lattice.
        faces: its FaceMap.
        params: FFD parameters.

    Attributes:
        amount (wp.array): accumulated fold amounts D_i [rad] per cell, shape (N M,).
    """

    def __init__(self, lattice: Lattice, faces: FaceMap, params: FFDParams):
        if lattice.kind != "sheet":
            raise ValueError(f"SheetDeformer: lattice kind must be 'sheet', got {lattice.kind!r}")
        self.lattice, self.faces, self.params = lattice, faces, params
        self.device = lattice.device
        self.amount = wp.zeros(lattice.cell_count, dtype=float, device=self.device)
        self.springs = _Springs(lattice)

    def state_arrays(self) -> dict:
        """The arrays that carry this deformer from one update to the next (checkpointed): the
        accumulated fold amount of each cell [rad]."""
        return {"amount": self.amount}

    def reset(self):
        """Flat sheet, no accumulated fold."""
        self.amount.zero_()
        self.lattice.reset()

    def update(self, dt: float):
        """Integrates the fold rates over dt [s] and rebuilds and relaxes the lattice."""
        p = self.params
        if not p.enabled:
            return
        wp.launch(K.sheet_rate, self.lattice.cell_count,
                  [self.faces.face_temperature, self.faces.face_pyrolysis,
                   self.lattice.normal_axis, float(p.alpha), float(p.beta),
                   float(p.temperature_threshold), float(p.pyrolysis_threshold),
                   float(p.max_rotation_rate), float(p.max_cell_angle), float(dt), self.amount],
                  device=self.device)
        self.rebuild()

    def rebuild(self, relax_iterations=None):
        """Deformed vertices from the accumulated fold amounts alone (eq. 4), then relaxation."""
        p, lat = self.params, self.lattice
        it = p.relax_iterations if relax_iterations is None else relax_iterations
        nx, ny, _ = lat.dims
        wp.launch(K.sheet_displace, lat.vertex_count,
                  [lat.rest, self.amount, nx, ny, lat.cell_count, lat.normal_axis,
                   wp.vec3(*lat.lo.tolist()), wp.vec3(*lat.cell_size.tolist()),
                   float(p.fold_gain), float(p.pull_gain), float(p.falloff_cells), lat.deformed],
                  device=self.device)
        self.springs.iterate(lat.deformed, it, True, p.max_stretch)

    def stats(self) -> dict:
        """Host read: largest edge stretch |l|/l0 - 1 and largest |D_i| [rad]."""
        s = self.springs
        s.measure(self.lattice.deformed, s.edge_pairs, s.edge_rest0, s.edge_rest0)
        r = s.residual.numpy()
        return {"max_edge_stretch": float(r[1]),
                "max_fold": float(np.abs(self.amount.numpy()).max(initial=0.0))}


class SpringDeformer:
    """General (box) lattice: springs whose rest lengths contract with the mapped values (3.3).

    Each face slot accumulates a permanent contraction strain, d(eps)/dt = alpha (T - T_thresh)
    + beta P above both thresholds, capped at ``max_contraction``; each vertex takes the largest
    strain of its faces, each spring (edges and diagonals) the mean of its two ends,
    rest_len = L0 (1 - eps). ``box_iterations`` Jacobi projections per update, warm-started from
    the previous shape, relax the lattice toward the equilibrium of those rest lengths.

    Args:
        lattice: any lattice (normally "box").
        faces: its FaceMap.
        params: FFD parameters.

    Attributes:
        strain (wp.array): accumulated contraction strain of each face slot, shape (6 C,).
        vertex_strain (wp.array): strain of each vertex, shape (V,).
        springs: the spring network (rest_len: current rest lengths [m], shape (S,)).
    """

    def __init__(self, lattice: Lattice, faces: FaceMap, params: FFDParams):
        self.lattice, self.faces, self.params = lattice, faces, params
        self.device = lattice.device
        self.strain = wp.zeros(lattice.cell_count * 6, dtype=float, device=self.device)
        self.vertex_strain = wp.zeros(lattice.vertex_count, dtype=float, device=self.device)
        self.springs = _Springs(lattice)

    def state_arrays(self) -> dict:
        """The arrays that carry this deformer from one update to the next (checkpointed): the
        accumulated contraction of each cell face [1], its vertex average and the springs' rest
        lengths [m] derived from it."""
        return {"strain": self.strain, "vertex_strain": self.vertex_strain, "rest_len": self.springs.rest_len}

    def reset(self):
        """Undeformed lattice, no accumulated contraction."""
        self.strain.zero_()
        self.vertex_strain.zero_()
        wp.copy(self.springs.rest_len, self.springs.rest0)
        self.lattice.reset()

    def update(self, dt: float, iterations=None):
        """Integrates the contraction over dt [s], then relaxes toward equilibrium."""
        p, lat = self.params, self.lattice
        if not p.enabled:
            return
        wp.launch(K.box_strain_rate, len(self.strain),
                  [self.faces.face_temperature, self.faces.face_pyrolysis, float(p.alpha),
                   float(p.beta), float(p.temperature_threshold), float(p.pyrolysis_threshold),
                   float(p.max_contraction), float(dt), self.strain], device=self.device)
        self.vertex_strain.zero_()
        wp.launch(K.box_vertex_strain, len(self.strain),
                  [self.strain, lat.dims[0], lat.dims[1], self.vertex_strain],
                  device=self.device)
        s = self.springs
        wp.launch(K.box_rest_lengths, s.count,
                  [s.pairs, s.rest0, self.vertex_strain, float(p.max_contraction), s.rest_len],
                  device=self.device)
        s.iterate(lat.deformed, p.box_iterations if iterations is None else iterations, False,
                  0.0)

    def stats(self) -> dict:
        """Host read: equilibrium residual max |l/rest_len - 1| and largest face strain."""
        s = self.springs
        s.measure(self.lattice.deformed, s.pairs, s.rest_len, s.rest0)
        r = s.residual.numpy()
        return {"spring_residual": float(r[0]),
                "max_contraction": float(self.strain.numpy().max(initial=0.0))}


def make_deformer(lattice: Lattice, faces: FaceMap, params: FFDParams):
    """The deformer for the lattice's kind: stick -> StickDeformer, sheet -> SheetDeformer,
    box -> SpringDeformer."""
    if lattice.kind == "stick":
        return StickDeformer(lattice, faces, params)
    if lattice.kind == "sheet":
        return SheetDeformer(lattice, faces, params)
    return SpringDeformer(lattice, faces, params)


class FFDProxy:
    """One solid's proxy: lattice, face mapping, deformer and tetrahedral map together.

    Args:
        lo: (3,) lower corner of the solid's local bounds [m].
        hi: (3,) upper corner [m].
        params: FFD parameters.
        device: Warp device.

    Attributes:
        lattice (Lattice), faces (FaceMap), deformer (StickDeformer | SheetDeformer |
        SpringDeformer), tetmap (TetMap).
    """

    def __init__(self, lo, hi, params: FFDParams, device=None):
        from .tetmap import TetMap

        self.params = params
        self.lattice = Lattice.from_params(lo, hi, params, device=device)
        self.faces = FaceMap(self.lattice)
        self.deformer = make_deformer(self.lattice, self.faces, params)
        self.tetmap = TetMap(self.lattice)

    def update(self, body, dt: float, centre_offset=0.5):
        """Substep stage 6: map the solid's surface values, deform, refresh the tet map.

        Args:
            body: duck-typed solid with phi, temperature, pyrolysis_rate, origin, dx.
            dt: time step [s].
            centre_offset: see FaceMap.map_solid.
        """
        if not self.params.enabled:
            return
        self.faces.map_body(body, centre_offset)
        self.deformer.update(dt)
        self.tetmap.update()

    def stats(self) -> dict:
        """Host read, once per frame: the deformer's statistics."""
        return self.deformer.stats()
