"""Pressure Poisson solver: conjugate gradient preconditioned with geometric multigrid (MGPCG).

Follows McAdams, Sifakis & Teran, "A parallel multigrid Poisson solver for fluids simulation on
large grids" (SCA 2010): one multigrid V-cycle is the preconditioner of a conjugate gradient
solve of the cell-centred 7-point Poisson matrix on a voxelized domain with solid (Neumann) cells
and open (Dirichlet) or wall (Neumann) domain faces.

The matrix, on the active cells c (fluid cells, see below)::

    (A p)_c = 1/dx^2 * sum over the 6 faces of c of
                 p_c - p_n   if the neighbour n across the face is a fluid cell,
                 p_c - 0     if the face is an "open" domain face (Dirichlet, ghost pressure 0),
                 nothing     if n is solid or the face is a "wall" domain face (Neumann).

A is the discrete *negative* Laplacian (A p = -lap p): for a projection u <- u - dt/rho grad p
the rhs is -(rho/dt) div u* [Pa/m^2]. It is symmetric positive definite when a face is open, and
positive semi-definite (constants in its null space) in a closed box; there the solver makes the
right-hand side compatible by removing its mean over the fluid cells and keeps the solution's
mean at zero. A fluid cell walled in on all six faces (an empty row) is left out of the solve
and gets p = 0. Larger fluid pockets enclosed by solids, with no open face, are not detected: in
an open domain their rhs must have zero mean for the solve to converge.

Multigrid hierarchy (cell-centred): a coarse cell covers the 2x2x2 fine cells 2I, 2I+1 per axis
(fewer at the far end of an odd axis), so every grid size coarsens, ceil(n/2) per axis, until no
axis is longer than 4 cells. A coarse cell is active if any child is (solid only if all children
are); domain faces keep their type on every level, so open faces stay Dirichlet. Coarse operators
are the same stencil re-discretized with spacing 2^l dx. Prolongation is trilinear interpolation
between coarse cell centres (a coarse ghost cell beyond a domain face is folded back: mirrored at a
wall, odd-mirrored at an open face), restriction is its exact transpose scaled by 1/8. The fold
halves the iteration count against plain zero extension. The smoother is red-black
Gauss-Seidel, ordered red-black before the coarse correction and black-red after it; the coarsest
level gets a fixed number of such symmetric sweeps. The V-cycle is therefore a fixed symmetric
linear operator, as preconditioned CG requires. Two consequences of the colour order halve the
work of three kernels without changing that operator: the pre-smoothing ends with a black half
sweep, after which every black cell's equation holds, so the residual is computed (and restricted)
on the red cells only, the black ones taking 0 (their residual is rounding); and the
post-smoothing starts with a black half sweep, which recomputes every black cell from its red
neighbours, so the prolongation corrects the red cells only (bit for bit the same result). Below the finest level, the levels of at most
``SMALL_LEVEL_CELLS`` cells run in one launch of one block (``multigrid.vcycle_small``), the
same operations in the same order.

The whole solve runs on the device: dot products accumulate in float64 in kernels, and the
convergence test is a kernel that writes the loop condition of ``wp.capture_while``, so a solve
holds no host synchronisation and can be captured in a graph (CPU or CUDA). The test is on the
true residual ||b - A p||_2 / ||b||_2 of the stored float32 p, evaluated in float64, so the
reported residual is what a user recomputes.

Precision. p is float32, and its rounding alone sets a floor on that residual which grows like
R^2 (|p| ~ R^2 |b| for a smooth rhs, and A amplifies rounding noise): for the Poisson problem of
the benchmark (``firesim bench``) the correctly rounded exact solution has 7.4e-7 at 64^3, 2.9e-6 at 128^3 and 1.15e-5
at 256^3. Three measures let the solve reach that floor and go below it:

* residual replacement: each iteration the CG residual is the true residual (float64 stencil)
  instead of the recursive r - alpha A d, which drifts from it by the rounding of every update;
* a compensated solution: x + x_lo, with x_lo the float32 rounding error of x, is updated in
  float64 (``cg.update_solution``), so the CG iterate converges past the floor and
  x is its nearest float32; the loop stops there once the residual of x + x_lo is below
  FLOOR_RATIO x that of x (more iterations cannot help), or when it stagnates (no 10% decrease in
  STALL_LIMIT iterations), or at max_iterations;
* a rounding polish (``wp.capture_if``, only when the loop ended above the tolerance): a few sweeps
  of coordinate descent of ||b - A p||^2 over the float32 values of p, seven colours so that cells
  of one colour move independently (``cg.polish_colour``); it lowers the floor by
  about 15 % (256^3 problem: 1.15e-5 -> about 9.7e-6).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import warp as wp

from fluid.grid import BOUNDARY_KINDS, FACES
from fluid.pressure import cg, multigrid, stencil
from fluid.reduce import BLOCK_DIM, launch_reduce, reduction_blocks

BOUNDARY_FACES = FACES
"""Names of the six domain faces (``fluid.grid.FACES``): x_min, x_max, y_min, y_max, z_min, z_max."""

BOUNDARY_TYPES = BOUNDARY_KINDS
"""Face types (``fluid.grid.BOUNDARY_KINDS``): "open" is Dirichlet (p = 0 outside), "wall" is
Neumann (no flow through)."""

COARSEST_MAX_CELLS = 4
"""Coarsening stops once no axis of the grid is longer than this many cells."""

POLISH_SWEEPS = 2
"""Sweeps of the rounding polish run when the CG loop ends above the tolerance."""

SMALL_LEVEL_CELLS = 512
"""Levels of at most this many cells (8^3), from the first such level below the finest down to
the coarsest, run as one launch of one block (``multigrid.vcycle_small``) instead of
about ten launches per level. 512 was the fastest bound measured on a GPU; 4096 (16^3) is slower
than no fusion, because one block's threads then walk a level's cells in turn, which costs more
than the launches saved."""


SPLIT_FIRST_CELLS = 1 << 21
"""Levels of at least this many cells (128^3 and up) begin their pre-smoothing with two launches
(the red values, then a black half sweep) instead of ``smooth_first``'s one, whose black cells
each compute their six red neighbours again (0: never). See ``PressureSolver``. On a GPU the
split is slightly faster at 128^3 and 256^3; from 32^3 or 64^3 on, the extra launches cost what
the lighter passes save (docs/performance.md)."""


SMALL_LEVEL_BLOCK = BLOCK_DIM
"""Threads of the one block of ``vcycle_small`` on CUDA (the CPU runs it as one lane)."""


def grid_shifts(shape) -> wp.vec3i:
    """(log2 nz, log2 ny, log2 ceil(nz/2)) when ny and nz are powers of two (the stencil kernels
    then decode a flat index with shifts and masks), else (-1, -1, -1) (integer division)."""
    _, ny, nz = shape
    half = (nz + 1) // 2
    if all(m & (m - 1) == 0 for m in (ny, nz, half)):
        return wp.vec3i(nz.bit_length() - 1, ny.bit_length() - 1, half.bit_length() - 1)
    return wp.vec3i(-1, -1, -1)


@dataclass
class _Level:
    """Arrays of one multigrid level (all flat views of a C-ordered (nx, ny, nz) grid)."""

    shape: tuple[int, int, int]
    h: float  # cell size of this level [m]
    mask: wp.array  # 1 on active cells, 0 elsewhere
    diag: wp.array  # uint8 n_c (faces toward active cells or open faces) on active cells, 0 elsewhere
    x: wp.array  # correction (level 0: the preconditioned residual z)
    b: wp.array  # right-hand side (level 0: the CG residual r)
    tmp: wp.array  # residual b - A x, restricted to the next level
    shifts: wp.vec3i  # flat-index decode of this level's shape (``grid_shifts``)

    @property
    def count(self) -> int:
        return self.shape[0] * self.shape[1] * self.shape[2]

    @property
    def half_nz(self) -> int:
        return (self.shape[2] + 1) // 2


class PressureSolver:
    """MGPCG solver of A p = rhs on the fluid cells of a (nx, ny, nz) cell-centred grid.

    Args:
        shape: Grid size (nx, ny, nz) in cells, each >= 1.
        dx: Cell edge length [m], > 0.
        boundary: Maps each of "x_min", "x_max", "y_min", "y_max", "z_min", "z_max" to "open"
            (Dirichlet, ghost pressure 0) or "wall" (Neumann).
        device: Warp device ("cpu", "cuda:0", ...).
        tolerance: Relative residual ||b - A p||_2 / ||b||_2 at which the solve stops, in (0, 1).
        max_iterations: Upper bound on the CG iterations of one solve, >= 1.
        smoothing_sweeps: Red-black Gauss-Seidel sweeps before and after each coarse correction.
        coarse_sweeps: Symmetric sweep pairs on the coarsest level (at most 4^3 cells). Two give
            the iteration counts of eight on open, walled and mixed boxes with solids (64^3, 128^3),
            and each pair is four launches of a kernel too small to fill a GPU.
        small_level_cells: Levels below the finest with at most this many cells run in one
            launch (``SMALL_LEVEL_CELLS``); 0 launches every operation of every level on its own.
            Both give the same z = M^-1 r.
        split_first_cells: Levels of at least this many cells start their pre-smoothing with
            two light launches (``multigrid.first_red``, then a black half sweep) instead of
            the one ``smooth_first`` launch that recomputes each black cell's red neighbours
            (``SPLIT_FIRST_CELLS``); 0 never splits. Both give the same z = M^-1 r.

    Units: with ``rhs`` in [Pa/m^2] (e.g. -(rho/dt) div u*) the pressure comes out in [Pa]; the
    solver itself only assumes that ``dx`` is in [m].

    Attributes:
        iterations: CG iterations of the last solve, shape (1,), dtype int32, on the device.
        residual: Final relative residual ||b - A p||_2 / ||b||_2 of the last solve (the true
            residual, recomputed from p, with b the compatible rhs, see ``solve``), shape (1,),
            dtype float32, on the device. 0 for a zero rhs.
    """

    def __init__(
        self,
        shape,
        dx: float,
        boundary: dict,
        device="cpu",
        tolerance: float = 1e-5,
        max_iterations: int = 200,
        *,
        smoothing_sweeps: int = 2,
        coarse_sweeps: int = 2,
        small_level_cells: int = SMALL_LEVEL_CELLS,
        split_first_cells: int = SPLIT_FIRST_CELLS,
    ):
        shape = tuple(shape)
        if len(shape) != 3 or not all(isinstance(n, numbers.Integral) and n >= 1 for n in shape):
            raise ValueError(f"shape must be three integers >= 1, got {shape!r}")
        shape = tuple(int(n) for n in shape)
        if not dx > 0.0:
            raise ValueError(f"dx must be > 0 [m], got {dx!r}")
        if not isinstance(boundary, dict):
            raise ValueError(f"boundary must be a dict of the faces {BOUNDARY_FACES}, got {boundary!r}")
        unknown = set(boundary) - set(BOUNDARY_FACES)
        if unknown:
            raise ValueError(f"boundary has unknown faces {sorted(unknown)}; faces are {BOUNDARY_FACES}")
        for face in BOUNDARY_FACES:
            if face not in boundary:
                raise ValueError(f"boundary is missing face {face!r}")
            if boundary[face] not in BOUNDARY_TYPES:
                raise ValueError(f"boundary[{face!r}] must be one of {BOUNDARY_TYPES}, got {boundary[face]!r}")
        if not 0.0 < tolerance < 1.0:
            raise ValueError(f"tolerance must be in (0, 1), got {tolerance!r}")
        if not isinstance(max_iterations, numbers.Integral) or max_iterations < 1:
            raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
        if not isinstance(smoothing_sweeps, numbers.Integral) or smoothing_sweeps < 1:
            raise ValueError(f"smoothing_sweeps must be an integer >= 1, got {smoothing_sweeps!r}")
        if not isinstance(coarse_sweeps, numbers.Integral) or coarse_sweeps < 1:
            raise ValueError(f"coarse_sweeps must be an integer >= 1, got {coarse_sweeps!r}")
        if not isinstance(small_level_cells, numbers.Integral) or small_level_cells < 0:
            raise ValueError(f"small_level_cells must be an integer >= 0, got {small_level_cells!r}")
        if not isinstance(split_first_cells, numbers.Integral) or split_first_cells < 0:
            raise ValueError(f"split_first_cells must be an integer >= 0, got {split_first_cells!r}")

        self.shape = shape
        """Grid size (nx, ny, nz) [cells]."""
        self.dx = float(dx)
        """Cell edge length [m]."""
        self.boundary = dict(boundary)
        """Type of each domain face, "open" or "wall"."""
        self.tolerance = float(tolerance)
        """Relative residual tolerance (2-norm) [1]."""
        self.max_iterations = int(max_iterations)
        """Bound on the CG iterations of one solve."""
        self.smoothing_sweeps = int(smoothing_sweeps)
        """Red-black Gauss-Seidel sweeps before and after each coarse correction."""
        self.coarse_sweeps = int(coarse_sweeps)
        """Symmetric sweep pairs on the coarsest level."""
        self.split_first_cells = int(split_first_cells)
        """Levels of at least this many cells (when > 0) split their first sweep in two launches."""
        self.device = wp.get_device(device)
        """Warp device of all arrays."""

        b = self.boundary
        self._open_lo = wp.vec3i(*(int(b[f] == "open") for f in ("x_min", "y_min", "z_min")))
        self._open_hi = wp.vec3i(*(int(b[f] == "open") for f in ("x_max", "y_max", "z_max")))
        # ghost coarse cells beyond a face: +1 mirror (wall, Neumann), -1 odd mirror (open, Dirichlet)
        self._fold_lo = wp.vec3(*(1.0 if b[f] == "wall" else -1.0 for f in ("x_min", "y_min", "z_min")))
        self._fold_hi = wp.vec3(*(1.0 if b[f] == "wall" else -1.0 for f in ("x_max", "y_max", "z_max")))
        self.closed = not any(v == "open" for v in b.values())
        """True when no face is open: A is singular, rhs and solution are kept mean-free."""

        n = shape[0] * shape[1] * shape[2]
        self._n = n
        self._inv_h2_64 = wp.float64(1.0 / self.dx**2)
        # reduction kernels: tiled launches, one atomic per block (fluid/reduce.py)
        self._blocks = reduction_blocks(self.device, n)

        dev = self.device
        self.iterations = wp.zeros(1, dtype=wp.int32, device=dev)
        self.residual = wp.zeros(1, dtype=float, device=dev)
        self._cond = wp.zeros(1, dtype=wp.int32, device=dev)
        self._scalars = wp.zeros(cg.SCALAR_COUNT, dtype=wp.float64, device=dev)
        self._b = wp.zeros(n, dtype=float, device=dev)  # compatible rhs
        self._r = wp.zeros(n, dtype=float, device=dev)  # CG residual
        self._z = wp.zeros(n, dtype=float, device=dev)  # preconditioned residual
        self._d = wp.zeros(n, dtype=float, device=dev)  # search direction
        self._xlo = wp.zeros(n, dtype=float, device=dev)  # float32 rounding error of the solution
        self._polish_flag = wp.zeros(1, dtype=wp.int32, device=dev)

        shapes = [shape]
        while max(shapes[-1]) > COARSEST_MAX_CELLS:
            shapes.append(tuple((m + 1) // 2 for m in shapes[-1]))
        counts = [s[0] * s[1] * s[2] for s in shapes]
        # the small levels (one launch, ``vcycle_small``): the first level below the finest with at
        # most small_level_cells cells, and all below it; their arrays are slices of shared buffers
        small = next((lvl for lvl in range(1, len(shapes)) if counts[lvl] <= small_level_cells), None)
        self.small_level = small
        """Index of the first level of the one-launch V-cycle tail, or None (every level launched)."""
        if small is not None:
            offsets = [0]
            for m in counts[small:]:
                offsets.append(offsets[-1] + m)
            total = offsets[-1]
            bufs = {k: wp.zeros(total, dtype=float, device=dev) for k in ("x", "b", "tmp", "mask")}
            bufs["diag"] = wp.zeros(total, dtype=wp.uint8, device=dev)
            self._small_bufs = bufs
            meta = []
            for lvl in range(small, len(shapes)):
                sh = grid_shifts(shapes[lvl])
                meta.append([offsets[lvl - small], *shapes[lvl], (shapes[lvl][2] + 1) // 2, sh[0], sh[1], sh[2]])
            self._small_meta = wp.array(meta, dtype=wp.int32, device=dev)
            # h^2 and 1/h^2 per level exactly as the per-level launches get them (float64 -> float32)
            hs = [self.dx * 2.0**lvl for lvl in range(small, len(shapes))]
            self._small_h2 = wp.array([h * h for h in hs], dtype=float, device=dev)
            self._small_inv_h2 = wp.array([1.0 / (h * h) for h in hs], dtype=float, device=dev)
        self.levels: list[_Level] = []
        """The multigrid hierarchy, finest first."""
        for lvl, s in enumerate(shapes):
            m = counts[lvl]
            if small is not None and lvl >= small:
                o = offsets[lvl - small]
                view = {k: a[o:o + m] for k, a in bufs.items()}
                x, rhs, tmp, mask, diag = view["x"], view["b"], view["tmp"], view["mask"], view["diag"]
            else:
                if lvl == 0:
                    x, rhs = self._z, self._r
                else:
                    x = wp.zeros(m, dtype=float, device=dev)
                    rhs = wp.zeros(m, dtype=float, device=dev)
                tmp = wp.zeros(m, dtype=float, device=dev) if lvl < len(shapes) - 1 else None
                mask = wp.zeros(m, dtype=float, device=dev)
                diag = wp.zeros(m, dtype=wp.uint8, device=dev)
            self.levels.append(_Level(s, self.dx * 2.0**lvl, mask, diag, x, rhs, tmp, grid_shifts(s)))

    # ------------------------------------------------------------------------------------------
    # public API
    # ------------------------------------------------------------------------------------------

    def solve(self, rhs: wp.array, solid: wp.array, pressure: wp.array) -> None:
        """Solves A p = rhs on the fluid cells; no host synchronisation (graph-capturable).

        Args:
            rhs: Right-hand side, shape (nx, ny, nz), float32 (e.g. [Pa/m^2]). Values on solid
                cells are ignored. In a closed box its mean over the fluid cells is removed
                (compatibility); ``residual`` is measured against that compatible rhs.
            solid: Occupancy, shape (nx, ny, nz), float32: a cell with solid > 0.5 is solid.
            pressure: Warm start on input, solution on output, shape (nx, ny, nz), float32
                (e.g. [Pa]). Solid cells get 0, and so do fluid cells that are walled in on all
                six faces (their matrix row is empty; they are left out of the solve). In a closed
                box the solution has zero mean over the fluid cells. A zero rhs gives p = 0 at once.
        """
        rhs_f = self._flat(rhs, "rhs")
        solid_f = self._flat(solid, "solid")
        x = self._flat(pressure, "pressure")
        self._prepare(solid_f, rhs_f, x)
        wp.capture_while(self._cond, self._iteration, x=x)
        # ended above the tolerance (the float32 floor): shape the rounding of p, on the device
        wp.capture_if(self._polish_flag, self._polish, x=x)
        self._finish(x)

    def stats(self) -> dict:
        """Host read (once per frame) of the last solve: {"iterations": int, "residual": float}."""
        return {"iterations": int(self.iterations.numpy()[0]), "residual": float(self.residual.numpy()[0])}

    def apply_preconditioner(self, r: wp.array, z: wp.array, solid: wp.array) -> None:
        """z = M^-1 r: one V-cycle (the preconditioner) for the fluid cells of ``solid``.

        For tests and diagnostics; all arrays shape (nx, ny, nz), float32.
        """
        solid_f = self._flat(solid, "solid")
        self._build_masks(solid_f)
        self._launch_reduce(cg.masked_copy_sum, [self._flat(r, "r"), self.levels[0].mask, self._r, self._scalars])
        self._vcycle()
        wp.copy(self._flat(z, "z"), self._z)

    # ------------------------------------------------------------------------------------------
    # solve stages
    # ------------------------------------------------------------------------------------------

    def _flat(self, a: wp.array, name: str) -> wp.array:
        if not isinstance(a, wp.array):
            raise TypeError(f"{name} must be a wp.array")
        if tuple(a.shape) != self.shape or a.dtype != wp.float32:
            raise ValueError(f"{name} must be float32 of shape {self.shape}, got {a.dtype} {tuple(a.shape)}")
        if a.device != self.device:
            raise ValueError(f"{name} is on {a.device}, the solver on {self.device}")
        if not a.is_contiguous:
            raise ValueError(f"{name} must be contiguous")
        return a.flatten()

    def _launch_reduce(self, kernel, inputs):
        launch_reduce(kernel, self._n, inputs, self.device, self._blocks)

    def _launch_residual(self, x, store: int) -> None:
        """Accumulates ||b - A x||^2 into S_RNORM (and the compensated residual into S_RACC);
        ``store`` 1 writes r = b - A (x + x_lo), 2 writes r = b - A x, 0 writes nothing."""
        nx, ny, nz = self.shape
        wp.launch_tiled(
            cg.residual_norm,
            dim=[self._blocks],
            inputs=[x, self._xlo, self._b, self.levels[0].diag, self._r, nx, ny, nz, self.levels[0].shifts,
                    self._inv_h2_64,
                    self._scalars, cg.S_RNORM, store, self._n, self._blocks],
            block_dim=BLOCK_DIM,
            device=self.device,
        )

    def _build_masks(self, solid_f: wp.array) -> None:
        nx, ny, nz = self.shape
        lev0 = self.levels[0]
        wp.launch(
            stencil.build_fine_mask,
            dim=self._n,
            inputs=[solid_f, lev0.mask, nx, ny, nz, self._open_lo, self._open_hi],
            device=self.device,
        )
        for fine, coarse in zip(self.levels[:-1], self.levels[1:]):
            fx, fy, fz = fine.shape
            wp.launch(
                stencil.build_coarse_mask,
                dim=coarse.count,
                inputs=[fine.mask, coarse.mask, fx, fy, fz, coarse.shape[1], coarse.shape[2]],
                device=self.device,
            )
        for lev in self.levels:
            wp.launch(
                stencil.build_diag,
                dim=lev.count,
                inputs=[lev.mask, lev.diag, *lev.shape, self._open_lo, self._open_hi],
                device=self.device,
            )

    def _prepare(self, solid_f, rhs_f, x) -> None:
        """Masks, compatible rhs, warm start, initial residual and loop condition."""
        dev = self.device
        nx, ny, nz = self.shape
        mask = self.levels[0].mask
        closed = int(self.closed)
        self._build_masks(solid_f)
        wp.launch(cg.reset_scalars, dim=1, inputs=[self._scalars, self.iterations], device=dev)
        self._launch_reduce(cg.masked_copy_sum, [rhs_f, mask, self._b, self._scalars])
        self._launch_reduce(cg.subtract_mean_norm, [self._b, mask, self._scalars, cg.S_BSUM, closed, cg.S_BNORM])
        self._launch_reduce(cg.prepare_guess, [x, mask, self._scalars])
        self._xlo.zero_()
        if self.closed:
            self._launch_reduce(cg.subtract_mean_norm, [x, mask, self._scalars, cg.S_XSUM, 1, -1])
        self._launch_residual(x, 1)
        self._launch_condition(0)

    def _launch_condition(self, increment: int) -> None:
        wp.launch(
            cg.update_condition,
            dim=1,
            inputs=[self._scalars, self.iterations, self.residual, self._cond, self._polish_flag,
                    wp.float64(self.tolerance**2),
                    self.max_iterations, increment],
            device=self.device,
        )

    def _iteration(self, x: wp.array) -> None:
        """One preconditioned CG iteration followed by the device-side convergence test."""
        dev = self.device
        nx, ny, nz = self.shape
        mask = self.levels[0].mask
        inv_h2 = 1.0 / self.dx**2
        self._vcycle()  # z = M^-1 r
        if self.closed:
            self._launch_reduce(cg.masked_sum, [self._z, mask, self._scalars, cg.S_ZSUM])
        self._launch_reduce(cg.project_dot, [self._z, self._r, mask, self._scalars, int(self.closed)])
        wp.launch(cg.update_direction, dim=self._n, inputs=[self._d, self._z, self._scalars, self.iterations],
                  device=dev)
        wp.launch_tiled(
            cg.matvec_dot,
            dim=[self._blocks],
            inputs=[self._d, self.levels[0].diag, nx, ny, nz, self.levels[0].shifts, inv_h2, self._scalars, self._n,
                    self._blocks],
            block_dim=BLOCK_DIM,
            device=dev,
        )
        wp.launch(cg.update_solution, dim=self._n, inputs=[x, self._xlo, self._d, self._scalars], device=dev)
        # residual replacement: r becomes the true residual b - A (x + x_lo) of the compensated
        # solution (float64 arithmetic) instead of the recursive r - alpha A d, which drifts away
        # from the true one by about sqrt(iterations) x the float32 floor; the stop test is on the
        # residual of the float32 x alone, the one a user would recompute
        self._launch_residual(x, 1)
        self._launch_condition(1)

    def _polish(self, x: wp.array) -> None:
        """Rounding polish (``cg.polish_colour``): POLISH_SWEEPS sweeps of the seven
        colours of the float32 solution x."""
        nx, ny, nz = self.shape
        # r = b - A x of the float32 x (the loop left the residual of x + x_lo there)
        self._launch_residual(x, 2)
        n7 = (nz + cg.POLISH_COLOURS - 1) // cg.POLISH_COLOURS
        for _ in range(POLISH_SWEEPS):
            for colour in range(cg.POLISH_COLOURS):
                wp.launch(
                    cg.polish_colour,
                    dim=nx * ny * n7,
                    inputs=[x, self._r, self.levels[0].diag, nx, ny, nz, n7, self._open_lo, self._open_hi,
                            self._inv_h2_64, colour],
                    device=self.device,
                )

    def _finish(self, x: wp.array) -> None:
        """Closed box: pin the mean to zero; then the final true residual."""
        dev = self.device
        nx, ny, nz = self.shape
        mask = self.levels[0].mask
        if self.closed:
            wp.launch(cg.zero_slot, dim=1, inputs=[self._scalars, cg.S_XSUM], device=dev)
            self._launch_reduce(cg.masked_sum, [x, mask, self._scalars, cg.S_XSUM])
            self._launch_reduce(cg.subtract_mean_norm, [x, mask, self._scalars, cg.S_XSUM, 1, -1])
        wp.launch(cg.zero_slot, dim=1, inputs=[self._scalars, cg.S_RNORM], device=dev)
        self._launch_residual(x, 0)
        wp.launch(cg.finalize_residual, dim=1, inputs=[self._scalars, self.residual], device=dev)

    # ------------------------------------------------------------------------------------------
    # multigrid
    # ------------------------------------------------------------------------------------------

    def smooth(self, lev: _Level, colour: int) -> None:
        nx, ny, nz = lev.shape
        wp.launch(
            multigrid.smooth_colour,
            dim=nx * ny * lev.half_nz,
            inputs=[lev.x, lev.b, lev.diag, nx, ny, nz, lev.half_nz, lev.shifts, lev.h * lev.h, colour],
            device=self.device,
        )

    def _smooth_first(self, lev: _Level) -> None:
        """The first symmetric half (red, then black) of a sweep from x = 0: in one launch, or on
        levels of at least ``split_first_cells`` cells as the red values alone, then a black half
        sweep (the same result)."""
        nx, ny, nz = lev.shape
        if 0 < self.split_first_cells <= lev.count:
            wp.launch(
                multigrid.first_red,
                dim=nx * ny * lev.half_nz,
                inputs=[lev.x, lev.b, lev.diag, nz, ny, lev.half_nz, lev.shifts, lev.h * lev.h],
                device=self.device,
            )
            self.smooth(lev, 1)
            return
        wp.launch(
            multigrid.smooth_first,
            dim=nx * ny * lev.half_nz,
            inputs=[lev.x, lev.b, lev.diag, *lev.shape, lev.half_nz, lev.shifts, lev.h * lev.h],
            device=self.device,
        )

    def _vcycle(self) -> None:
        """z = M^-1 r by one V-cycle from a zero guess on every level (reads self._r, writes
        self._z). Pre-smoothing sweeps red then black, post-smoothing black then red, so the
        cycle is symmetric. The small levels (``small_level``) run in one launch."""
        levels = self.levels
        last = len(levels) - 1
        bottom = last if self.small_level is None else self.small_level
        for lvl in range(bottom):
            self._pre_smooth_restrict(lvl)
        if self.small_level is None:
            lev = levels[last]
            # coarsest level: symmetric Gauss-Seidel, forward (red, black) then backward (black, red)
            self._smooth_first(lev)
            for _ in range(self.coarse_sweeps - 1):
                self.smooth(lev, 0)
                self.smooth(lev, 1)
            for _ in range(self.coarse_sweeps):
                self.smooth(lev, 1)
                self.smooth(lev, 0)
        else:
            bufs = self._small_bufs
            wp.launch_tiled(
                multigrid.vcycle_small,
                dim=[1],
                inputs=[bufs["x"], bufs["b"], bufs["tmp"], bufs["diag"], self._small_meta, self._small_h2,
                        self._small_inv_h2, len(levels) - bottom, self.smoothing_sweeps, self.coarse_sweeps,
                        self._fold_lo, self._fold_hi],
                block_dim=SMALL_LEVEL_BLOCK,
                device=self.device,
            )
        for lvl in range(bottom - 1, -1, -1):
            self._prolong_post_smooth(lvl)

    def _pre_smooth_restrict(self, lvl: int) -> None:
        """Pre-smoothing of level ``lvl``, its residual, restricted to the rhs of level lvl + 1."""
        lev = self.levels[lvl]
        self._smooth_first(lev)
        for _ in range(self.smoothing_sweeps - 1):
            self.smooth(lev, 0)
            self.smooth(lev, 1)
        nx, ny, nz = lev.shape
        wp.launch(
            multigrid.residual,
            dim=nx * ny * lev.half_nz,
            inputs=[lev.x, lev.b, lev.diag, lev.tmp, nx, ny, nz, lev.half_nz, lev.shifts, 1.0 / (lev.h * lev.h)],
            device=self.device,
        )
        coarse = self.levels[lvl + 1]
        wp.launch(
            multigrid.restrict_residual,
            dim=coarse.count,
            inputs=[lev.tmp, coarse.diag, coarse.b, nx, ny, nz, coarse.shape[1], coarse.shape[2], coarse.shifts,
                    self._fold_lo, self._fold_hi],
            device=self.device,
        )

    def _prolong_post_smooth(self, lvl: int) -> None:
        """Level ``lvl`` += the prolonged correction of level lvl + 1, then post-smoothing."""
        lev = self.levels[lvl]
        coarse = self.levels[lvl + 1]
        cx, cy, cz = coarse.shape
        wp.launch(
            multigrid.prolong_add,
            dim=lev.shape[0] * lev.shape[1] * lev.half_nz,
            inputs=[coarse.x, lev.diag, lev.x, lev.shape[1], lev.shape[2], lev.half_nz, lev.shifts, cx, cy, cz,
                    self._fold_lo, self._fold_hi],
            device=self.device,
        )
        for _ in range(self.smoothing_sweeps):
            self.smooth(lev, 1)
            self.smooth(lev, 0)
