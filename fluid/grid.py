"""The world-space fluid grid (``FluidGrid``): cubic cells, origin, boundary kind per domain face."""
from __future__ import annotations

import numpy as np

FACES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
BOUNDARY_KINDS = ("open", "wall")
MIN_CELLS = 4


class FluidGrid:
    """A box of ``nx * ny * nz`` cubic cells of edge ``dx``.

    Cell (i, j, k) has its centre at ``origin + (i + 0.5, j + 0.5, k + 0.5) * dx``. The MAC
    velocity components live on the cell faces: ``u`` at ``origin + (i, j + 0.5, k + 0.5) * dx``
    with shape (nx + 1, ny, nz), and likewise ``v`` and ``w``.

    Args:
        shape: cells per axis (nx, ny, nz), each at least 4.
        dx: cell edge [m], > 0.
        origin: world position of the lower domain corner [m].
        boundary: the six faces ``x_min, x_max, y_min, y_max, z_min, z_max`` mapped to
            ``"open"`` (ambient air flows in and out, pressure 0 outside) or ``"wall"`` (no flow
            through it). Faces that are not named are open.

    Raises:
        ValueError: for a shape below 4 cells on an axis, dx <= 0, an unknown face or kind.
    """

    def __init__(self, shape=(32, 32, 32), dx: float = 0.01, origin=(0.0, 0.0, 0.0), boundary=None):
        shape = tuple(shape)
        if len(shape) != 3:
            raise ValueError(f"FluidGrid.shape must have three entries (nx, ny, nz), got {shape!r}")
        for n in shape:
            if isinstance(n, bool) or int(n) != n:
                raise ValueError(f"FluidGrid.shape entries must be integers, got {shape!r}")
            if n < MIN_CELLS:
                raise ValueError(f"FluidGrid.shape = {shape!r}: each axis needs at least {MIN_CELLS} cells")
        dx = float(dx)
        if not dx > 0.0 or not np.isfinite(dx):
            raise ValueError(f"FluidGrid.dx = {dx!r} [m] must be > 0")
        origin = tuple(float(o) for o in origin)
        if len(origin) != 3 or not all(np.isfinite(origin)):
            raise ValueError(f"FluidGrid.origin must be three finite numbers [m], got {origin!r}")
        bc = {f: "open" for f in FACES}
        for face, kind in dict(boundary or {}).items():
            if face not in FACES:
                raise ValueError(f"FluidGrid.boundary: unknown face {face!r}; faces are {list(FACES)}")
            if kind not in BOUNDARY_KINDS:
                raise ValueError(f"FluidGrid.boundary[{face!r}] = {kind!r} must be one of {list(BOUNDARY_KINDS)}")
            bc[face] = kind
        self.shape = tuple(int(n) for n in shape)
        """Cells per axis (nx, ny, nz)."""
        self.dx = dx
        """Cell edge [m]."""
        self.origin = origin
        """World position of the lower domain corner [m]."""
        self.boundary = bc
        """Face name -> ``"open"`` or ``"wall"``."""

    # -- sizes ------------------------------------------------------------------------------------
    @property
    def nx(self) -> int:
        return self.shape[0]

    @property
    def ny(self) -> int:
        return self.shape[1]

    @property
    def nz(self) -> int:
        return self.shape[2]

    @property
    def cell_count(self) -> int:
        return self.shape[0] * self.shape[1] * self.shape[2]

    @property
    def cell_volume(self) -> float:
        """Volume of one cell [m^3]."""
        return self.dx ** 3

    @property
    def lower(self) -> np.ndarray:
        """Lower domain corner [m], shape (3,)."""
        return np.asarray(self.origin, dtype=float)

    @property
    def upper(self) -> np.ndarray:
        """Upper domain corner [m], shape (3,)."""
        return self.lower + np.asarray(self.shape, dtype=float) * self.dx

    def is_open(self, face: str) -> bool:
        return self.boundary[face] == "open"

    def open_flags(self):
        """((x_min, y_min, z_min), (x_max, y_max, z_max)) as 1 for open, 0 for wall."""
        lo = tuple(int(self.is_open(f)) for f in ("x_min", "y_min", "z_min"))
        hi = tuple(int(self.is_open(f)) for f in ("x_max", "y_max", "z_max"))
        return lo, hi

    @property
    def closed(self) -> bool:
        """True when every domain face is a wall."""
        return all(k == "wall" for k in self.boundary.values())

    # -- positions --------------------------------------------------------------------------------
    def cell_centers(self) -> np.ndarray:
        """World positions of all cell centres [m], shape (nx, ny, nz, 3)."""
        idx = [np.arange(n) + 0.5 for n in self.shape]
        gi, gj, gk = np.meshgrid(*idx, indexing="ij")
        return self.lower + np.stack([gi, gj, gk], axis=-1) * self.dx

    def cell_center(self, i: int, j: int, k: int) -> np.ndarray:
        """World position of the centre of cell (i, j, k) [m]."""
        return self.lower + (np.array([i, j, k], dtype=float) + 0.5) * self.dx

    def world_to_index(self, x) -> np.ndarray:
        """Continuous cell-index coordinates of world points ``x`` [m] (cell i spans [i, i+1))."""
        return (np.asarray(x, dtype=float) - self.lower) / self.dx

    def __repr__(self) -> str:
        return f"FluidGrid(shape={self.shape}, dx={self.dx}, origin={self.origin}, boundary={self.boundary})"


def face_shapes(shape):
    """Shapes of the MAC velocity arrays (u, v, w) of a grid of ``shape`` cells."""
    nx, ny, nz = shape
    return ((nx + 1, ny, nz), (nx, ny + 1, nz), (nx, ny, nz + 1))


def zeros_like_grid(grid: FluidGrid, device, dtype=float):
    """A zero cell-centred Warp array (nx, ny, nz) of ``dtype`` on ``device``."""
    import warp as wp

    return wp.zeros(grid.shape, dtype=dtype, device=device)
