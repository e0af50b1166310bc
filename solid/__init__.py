"""Burning solids as level sets in their own local (rest) space. Units SI (m, s, K, kg, W).

    from solid import SolidMaterial, ShapeSpec, SolidBody, Pose, MeshError

Modules, by concept (each Warp kernel sits beside the host code that launches it):

* ``params``: ``SolidMaterial``, ``ShapeSpec`` and the sheet rule, plain dataclasses (no Warp).
* ``pose``: ``Pose``, the rigid placement of the local frame in the world.
* ``shapes``: bounding boxes, the local grid layout, mesh files (``load_mesh``, ``MeshError``) and
  the signed-distance kernels that build the initial level set (``build_level_set``).
* ``levelset``: the shared discretisation (cell centres, volume fraction, material cells), the
  surface area of the surface cells and the reinitialisation of phi.
* ``thermal``: the device material struct, the pyrolysis rate law, conduction with the boundary
  exchange, the igniter's hot region.
* ``regression``: the initial mass, the extension of the regression speed and the move of the
  surface with its mass books.
* ``state``: ``SolidState`` (what defines a run) and ``SolidScratch`` (work arrays).
* ``mesh``: the surface as a triangle mesh (marching cubes, host).
* ``body``: ``SolidBody``, which owns the state and orchestrates the step.

Importing ``solid`` for its dataclasses imports no Warp kernels: ``SolidBody``, ``SolidState``,
``SolidScratch`` and ``MeshError`` are loaded on first use.
"""
from .params import ShapeSpec, SolidMaterial, sheet_cell_size, sheet_cells_across
from .pose import Pose

__all__ = ["SolidMaterial", "ShapeSpec", "SolidBody", "SolidState", "SolidScratch", "Pose", "MeshError",
           "sheet_cell_size", "sheet_cells_across"]


def __getattr__(name):  # lazy: importing solid for its dataclasses must not compile kernels
    if name == "SolidBody":
        from .body import SolidBody

        return SolidBody
    if name in ("SolidState", "SolidScratch"):
        from . import state

        return getattr(state, name)
    if name == "MeshError":
        from .shapes import MeshError

        return MeshError
    raise AttributeError(name)
