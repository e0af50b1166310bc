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
from .tetmap import MIN_VOLUME_RATIO, tetrahedralize

_ANCHORS = {name: i for i, name in enumerate(ANCHORS)}  # the kernels' anchor codes

#: A stick cell's inner side edge keeps at least this fraction of its rest length; no edge of a
#: stick or sheet lattice's tets gets shorter than this fraction of its rest length either (the
#: limiter, docs/ffd.md "Keeping the lattice valid").
MIN_INNER_EDGE = 0.2
#: The limiter's soft projections aim this much inside the hard bounds: tets at a volume ratio
#: below SOFT_VOLUME_RATIO and edges below (1 + SOFT_EDGE_MARGIN) x their bound are pushed out.
SOFT_VOLUME_RATIO = 2.0 * MIN_VOLUME_RATIO
SOFT_EDGE_MARGIN = 0.02
#: Passes of the step limit: this many halvings of a failing vertex's step, then this many
#: passes that cut a failing vertex's step to 0 (back to its previous, valid place).
STEP_HALVINGS = 4
STEP_RESETS = 4
#: The soft projection of the tets runs in the last this many spring iterations of an update (a
#: sheet gets at least this many: alone after its relaxation when relax_iterations is smaller).
LIMIT_ITERATIONS = 8
#: A sheet update that would break a tet bound first undoes, in this many passes, the fold
#: increments of the cells whose strips move the failing tets, so that the rest of the sheet keeps
#: folding; the limiter's all-or-nothing undo remains the guarantee.
SHEET_REVERT_PASSES = 3


def stick_geometric_angle_limit(seg_len: float, width_a: float, width_b: float) -> float:
    """Largest segment bend [rad] at which no side edge shrinks below MIN_INNER_EDGE of its length.

    A segment bent by theta about its centre has inner edge length h cos(theta/2) - 2 w
    sin(theta/2) for half-width w; w is taken as the half cross-section diagonal (safe in every
    bend direction).
    """
    w = 0.5 * math.hypot(width_a, width_b)
    r = 2.0 * w / seg_len
    return 2.0 * (math.acos(MIN_INNER_EDGE / math.sqrt(1.0 + r * r)) - math.atan(r))


class LatticeLimiter:
    """Keeps a deformed lattice valid: every tet's signed volume ratio (deformed / rest) above
    MIN_VOLUME_RATIO and every tet edge at least ``min_edge_ratio`` of its rest length
    (docs/ffd.md, "Keeping the lattice valid"). All kernels, no host reads.

    ``begin()`` keeps the lattice (and the deformer's ``state`` arrays) as they are before an
    update: valid, the previous update's result or the rest lattice. ``project(x, corr, cnt)``
    adds the soft projections to a spring iteration's accumulators: tets below
    SOFT_VOLUME_RATIO are pushed back along their volume gradient, springs below
    (1 + SOFT_EDGE_MARGIN) ``min_edge_ratio`` of their initial length are lengthened; nothing is
    added where no bound is near. ``relax(n)`` runs n such iterations alone. ``apply()`` is the
    guarantee, in one of two modes:

    * ``state`` None (a lattice warm-started from its last shape, the box): each vertex's step
      from the kept lattice is limited; where a tet would break a bound, the steps of its
      vertices are halved (STEP_HALVINGS passes) and then undone (STEP_RESETS passes);
    * ``state`` given (a lattice rebuilt from that state alone, stick and sheet): when any tet
      breaks a bound the whole update is undone, state and lattice, so the lattice stays the
      function of the state that docs/ffd.md describes, stopped at its last valid shape.

    Where no tet breaks a bound the lattice is left bit for bit as the deformer built it.

    Args:
        lattice: the proxy lattice (``deformed`` is limited in place).
        min_edge_ratio: hard lower bound of a tet edge / its rest length [1] (0: none).
        springs: the deformer's spring network for the soft edge projection (None: none).
        state: name -> the deformer's state arrays, undone with the lattice (None: step mode).

    Attributes:
        x_old (wp.array): the lattice before the update [m], shape (V,), vec3.
        step (wp.array): each vertex's fraction of its step kept by the last ``apply`` [1].
        limited (wp.array): vertex steps cut since the last ``read_limited()``, shape (1,), int32.
    """

    def __init__(self, lattice: Lattice, min_edge_ratio: float, springs=None, state=None):
        self.lattice = lattice
        self.device = dev = lattice.device
        self.min_edge_ratio = float(min_edge_ratio)
        self.springs = springs
        tets = tetrahedralize(lattice)
        self.tet_count = len(tets)
        self.tets = wp.array(tets, dtype=wp.int32, device=dev)
        # vertex -> its tets (CSR), for the per-vertex passes
        owner = np.repeat(np.arange(len(tets), dtype=np.int32), 4)
        vert = tets.reshape(-1)
        order = np.argsort(vert, kind="stable")
        start = np.zeros(lattice.vertex_count + 1, dtype=np.int32)
        np.add.at(start, vert + 1, 1)
        self.adj_start = wp.array(np.cumsum(start).astype(np.int32), dtype=wp.int32, device=dev)
        self.adj_tets = wp.array(owner[order], dtype=wp.int32, device=dev)
        self.x_old = wp.clone(lattice.deformed)
        self.step = wp.ones(lattice.vertex_count, dtype=float, device=dev)
        self._step_b = wp.ones(lattice.vertex_count, dtype=float, device=dev)
        self.limited = wp.zeros(1, dtype=wp.int32, device=dev)
        self.bad = wp.zeros(1, dtype=wp.int32, device=dev)
        self.state = dict(state) if state is not None else None
        self.state_old = ({k: wp.clone(v) for k, v in self.state.items()}
                          if self.state is not None else None)
        if springs is None:
            self._corr = wp.zeros(lattice.vertex_count, dtype=wp.vec3, device=dev)
            self._cnt = wp.zeros(lattice.vertex_count, dtype=float, device=dev)
        else:
            self._corr, self._cnt = springs.corr, springs.cnt

    def begin(self):
        """Keep the lattice (and the state) before the update: its last valid shape."""
        wp.copy(self.x_old, self.lattice.deformed)
        if self.state is not None:
            for k, v in self.state.items():
                wp.copy(self.state_old[k], v)

    @property
    def soft_edge_ratio(self) -> float:
        """The soft projection's edge target: (1 + SOFT_EDGE_MARGIN) min_edge_ratio [1]."""
        return self.min_edge_ratio * (1.0 + SOFT_EDGE_MARGIN)

    def project(self, x, corr, cnt, springs=True):
        """Soft projections of one spring iteration into its accumulators (corr [m], cnt); the
        springs' edge bound too unless ``springs`` is False (done by ``spring_project_limited``)."""
        wp.launch(K.tet_volume_project, self.tet_count,
                  [self.tets, self.lattice.rest, x, float(SOFT_VOLUME_RATIO), corr, cnt],
                  device=self.device)
        if springs and self.springs is not None and self.min_edge_ratio > 0.0:
            s = self.springs
            wp.launch(K.spring_min_project, s.count,
                      [x, s.pairs, s.rest0, self.soft_edge_ratio, corr, cnt], device=self.device)

    def relax(self, iterations: int):
        """``iterations`` Jacobi iterations of the soft projections alone on the lattice."""
        x = self.lattice.deformed
        for _ in range(iterations):
            self.project(x, self._corr, self._cnt)
            wp.launch(K.spring_apply, len(x), [x, self._corr, self._cnt, 1.0], device=self.device)

    def apply(self):
        """Limit the update so that no tet breaks a bound (see the class)."""
        lat, dev = self.lattice, self.device
        self.step.fill_(1.0)
        if self.state is not None:
            self.bad.zero_()
            wp.launch(K.step_limit_check, self.tet_count,
                      [self.tets, lat.rest, self.x_old, lat.deformed, self.step,
                       float(MIN_VOLUME_RATIO), self.min_edge_ratio, self.bad], device=dev)
            wp.launch(K.undo, lat.vertex_count, [self.bad, self.x_old, lat.deformed],
                      device=dev)
            for k, v in self.state.items():
                wp.launch(K.undo, len(v), [self.bad, self.state_old[k], v], device=dev)
            wp.launch(K.count_undone, 1, [self.bad, lat.vertex_count, self.limited], device=dev)
            return
        a, b = self.step, self._step_b
        for p in range(STEP_HALVINGS + STEP_RESETS):
            wp.launch(K.step_limit_pass, lat.vertex_count,
                      [self.tets, lat.rest, self.x_old, lat.deformed, self.adj_start,
                       self.adj_tets, a, float(MIN_VOLUME_RATIO), self.min_edge_ratio,
                       int(p >= STEP_HALVINGS), b], device=dev)
            a, b = b, a
        if a is not self.step:
            wp.copy(self.step, a)
        wp.launch(K.step_limit_apply, lat.vertex_count, [self.x_old, lat.deformed, self.step,
                                                         self.limited], device=dev)

    def read_limited(self, reset: bool = True) -> int:
        """Host read: vertex steps cut (or undone) since the previous call."""
        n = int(self.limited.numpy()[0])
        if reset:
            self.limited.zero_()
        return n


class StickDeformer:
    """Bending of a 1x1xN stick lattice, paper eq. 1-3 and fig. 5.

    Per segment s and per pair of opposing side faces (i, j) = (+a, -a) and (+b, -b):
    d(theta)/dt = alpha (T_i - T_j) + beta (P_i - P_j) when all four values pass the thresholds,
    saturated at ``max_rotation_rate``, theta clamped to the segment's angle limit. The segment
    bends toward the face with the larger value (the side that contracts more). The lattice is
    rebuilt from the angles as a chain of rigid segment rotations about the segment centres; the
    angle limit keeps it valid, and the ``limiter`` (``LatticeLimiter``) guarantees it.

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
        # the angle limit keeps the tets valid already; the limiter is the guarantee (with a
        # little slack below MIN_INNER_EDGE for the round-off of a segment at its limit)
        self.limiter = LatticeLimiter(lattice, MIN_INNER_EDGE * (1.0 - 1.0e-3),
                                      state=self.state_arrays())

    def state_arrays(self) -> dict:
        """The arrays that carry this deformer from one update to the next (checkpointed): the
        accumulated segment angles [rad] and the chain of stations built from them."""
        return {"theta": self.theta, "station_rot": self.station_rot, "station_pos": self.station_pos}

    def reset(self):
        """Straight stick, no accumulated bend."""
        self.theta.zero_()
        self.lattice.reset()

    def update(self, dt: float):
        """Integrates the bend rates over dt [s], rebuilds the deformed lattice and limits it."""
        p, lat = self.params, self.lattice
        if not p.enabled:
            return
        self.limiter.begin()
        wp.launch(K.stick_rate, self.seg_count,
                  [self.faces.face_temperature, self.faces.face_pyrolysis, lat.long_axis,
                   float(p.alpha), float(p.beta), float(p.temperature_threshold),
                   float(p.pyrolysis_threshold), float(p.max_rotation_rate),
                   float(self.max_angle), float(dt), self.theta], device=self.device)
        self.rebuild()
        self.limiter.apply()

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

    def iterate(self, x, iterations, stretch_only, max_stretch, rest_len=None, omega=1.0,
                limiter=None):
        """Jacobi iterations of the springs; a ``LatticeLimiter`` adds its soft projections."""
        rest_len = self.rest_len if rest_len is None else rest_len
        for it in range(iterations):
            # a limiter's soft projections: its springs' edge bound in every iteration (in the
            # same launch as the springs' own projection), its tets in the last LIMIT_ITERATIONS
            tets = limiter is not None and it >= iterations - LIMIT_ITERATIONS
            if limiter is not None and limiter.springs is self and limiter.min_edge_ratio > 0.0:
                wp.launch(K.spring_project_limited, self.count,
                          [x, self.pairs, rest_len, int(stretch_only), float(max_stretch),
                           self.rest0, limiter.soft_edge_ratio, self.corr, self.cnt],
                          device=x.device)
                if tets:
                    limiter.project(x, self.corr, self.cnt, springs=False)
            else:
                wp.launch(K.spring_project, self.count,
                          [x, self.pairs, rest_len, int(stretch_only), float(max_stretch),
                           self.corr, self.cnt], device=x.device)
                if tets:
                    limiter.project(x, self.corr, self.cnt)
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
    springs stretched beyond (1 + max_stretch) of their initial length back to that length; the
    ``limiter`` keeps every tet's volume ratio > MIN_VOLUME_RATIO and every tet edge >=
    MIN_INNER_EDGE of its rest length.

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
        self.limiter = LatticeLimiter(lattice, MIN_INNER_EDGE, springs=self.springs,
                                      state=self.state_arrays())
        self._bad_cell = wp.zeros(lattice.cell_count, dtype=wp.int32, device=self.device)
        self.revert_passes = SHEET_REVERT_PASSES

    def state_arrays(self) -> dict:
        """The arrays that carry this deformer from one update to the next (checkpointed): the
        accumulated fold amount of each cell [rad]."""
        return {"amount": self.amount}

    def reset(self):
        """Flat sheet, no accumulated fold."""
        self.amount.zero_()
        self.lattice.reset()

    def update(self, dt: float):
        """Integrates the fold rates over dt [s], rebuilds, relaxes and limits the lattice.

        Where the rebuilt lattice breaks a tet bound, ``SHEET_REVERT_PASSES`` passes undo the fold
        increments of the cells whose strips reach the failing tets' cells and rebuild (launches
        only: a pass that finds nothing changes nothing); the limiter then undoes the whole update
        if a bound is still broken."""
        p, lat, lim = self.params, self.lattice, self.limiter
        if not p.enabled:
            return
        lim.begin()
        wp.launch(K.sheet_rate, lat.cell_count,
                  [self.faces.face_temperature, self.faces.face_pyrolysis,
                   lat.normal_axis, float(p.alpha), float(p.beta),
                   float(p.temperature_threshold), float(p.pyrolysis_threshold),
                   float(p.max_rotation_rate), float(p.max_cell_angle), float(dt), self.amount],
                  device=self.device)
        self.rebuild()
        nx, ny, _ = lat.dims
        lim.step.fill_(1.0)
        for _ in range(self.revert_passes):
            self._bad_cell.zero_()
            wp.launch(K.mark_bad_cells, lim.tet_count,
                      [lim.tets, lat.rest, lim.x_old, lat.deformed, lim.step, float(MIN_VOLUME_RATIO),
                       lim.min_edge_ratio, self._bad_cell], device=self.device)
            wp.launch(K.sheet_revert_cells, lat.cell_count,
                      [self._bad_cell, lim.state_old["amount"], self.amount, nx, ny, lat.cell_count,
                       lat.normal_axis, float(p.falloff_cells) + 0.5, int(p.fold_side == "edge"), lim.limited],
                      device=self.device)
            self.rebuild()
        lim.apply()

    def rebuild(self, relax_iterations=None):
        """Deformed vertices from the accumulated fold amounts alone (eq. 4), then relaxation
        (with the limiter's soft projections; the step limit is ``update``'s)."""
        p, lat = self.params, self.lattice
        it = p.relax_iterations if relax_iterations is None else relax_iterations
        nx, ny, _ = lat.dims
        wp.launch(K.sheet_displace, lat.vertex_count,
                  [lat.rest, self.amount, nx, ny, lat.cell_count, lat.normal_axis,
                   wp.vec3(*lat.lo.tolist()), wp.vec3(*lat.cell_size.tolist()),
                   float(p.fold_gain), float(p.pull_gain), float(p.falloff_cells), int(p.fold_side == "edge"),
                   lat.deformed],
                  device=self.device)
        self.springs.iterate(lat.deformed, it, True, p.max_stretch, limiter=self.limiter)
        self.limiter.relax(max(0, LIMIT_ITERATIONS - it))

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
    the previous shape, relax the lattice toward the equilibrium of those rest lengths; the
    ``limiter`` keeps every tet edge >= (1 - max_contraction) of its rest length and every tet's
    volume ratio > MIN_VOLUME_RATIO (the equilibrium alone compresses springs beyond their cap).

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
        # max_contraction holds for the lattice itself, not only for the springs' rest lengths
        self.limiter = LatticeLimiter(lattice, 1.0 - float(params.max_contraction),
                                      springs=self.springs)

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
        """Integrates the contraction over dt [s], relaxes toward equilibrium and limits."""
        p, lat = self.params, self.lattice
        if not p.enabled:
            return
        self.limiter.begin()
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
                  0.0, limiter=self.limiter)
        self.limiter.apply()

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

    def quality_stats(self) -> dict:
        """Host read, once per frame: the worst device check of the lattice since the previous
        call (``TetMap.quality_stats``: ``min_volume_ratio``, ``inverted_tets``,
        ``min_edge_ratio``), ``tets`` (their number) and ``limited_vertices`` (vertex steps
        the limiter cut in that time)."""
        out = self.tetmap.quality_stats()
        out["tets"] = self.tetmap.tet_count
        out["limited_vertices"] = self.deformer.limiter.read_limited()
        return out
