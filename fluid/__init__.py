"""fluid: the world-space fire (gas) simulation on a MAC grid.

``FluidGrid`` describes the box of cubic cells, ``FluidParams`` the fire parameters (with units
and bounds), ``FluidSolver`` advances velocity, temperature, fuel, smoke and flame one substep
at a time; its ``state`` (``FluidState``) is what defines a run and its ``port`` (``FluidPort``)
is all that coupling sees. The pure operators ``advect_scalar``, ``advect_velocity``,
``divergence`` and ``project`` run the solver's kernels on arrays a caller hands in.
"""
from .grid import BOUNDARY_KINDS, FACES, FluidGrid
from .params import DEFAULT_AMBIENT_TEMPERATURE, DEFAULT_GRAVITY, FluidParams

__all__ = ["FluidGrid", "FluidParams", "FluidSolver", "FluidState", "FluidScratch", "FluidPort", "FACES",
           "BOUNDARY_KINDS", "DEFAULT_GRAVITY", "DEFAULT_AMBIENT_TEMPERATURE", "advect_scalar", "advect_velocity",
           "divergence", "project"]

_LAZY = {"FluidSolver": "solver", "advect_scalar": "advection", "advect_velocity": "advection",
         "divergence": "projection", "project": "projection", "FluidState": "state", "FluidScratch": "state",
         "FluidPort": "state"}


def __getattr__(name):  # lazy: importing fluid for its dataclasses must not import Warp kernels
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(name)
