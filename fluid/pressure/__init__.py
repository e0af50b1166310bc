"""The pressure Poisson solve of the projection: MGPCG (McAdams, Sifakis & Teran 2010).

``solver.py`` holds ``PressureSolver`` (the host side: levels, buffers, the launch sequence of a
solve), ``stencil.py`` the Poisson stencil and the masks built from the geometry, ``cg.py`` the
conjugate gradient's kernels, ``multigrid.py`` the V-cycle preconditioner's kernels.
"""
from .solver import BOUNDARY_FACES, BOUNDARY_TYPES, PressureSolver, grid_shifts

__all__ = ["PressureSolver", "BOUNDARY_FACES", "BOUNDARY_TYPES", "grid_shifts"]
