"""Parameters of the simulation-guided FFD (Melek & Keyser, sections 3-5).

Every field carries ``metadata`` with ``unit``, ``doc`` and bounds (``gt``, ``ge``, ``lt``,
``le``) or ``choices`` so that sim's scene schema can validate and document it. The choices the
paper leaves open are explained in docs/ffd.md.
"""
from __future__ import annotations

import dataclasses
import math

LATTICE_KINDS = ("auto", "stick", "sheet", "box")
ANCHORS = ("none", "tail", "head")
FOLD_SIDES = ("both", "edge")


@dataclasses.dataclass
class FFDParams:
    """User parameters of the proxy lattice and its deformation.

    alpha and beta keep the meaning of paper eq. 3: they weigh the temperature difference and
    the pyrolysis-rate difference of two opposing proxy faces. Because the rotation is integrated
    over time (docs/ffd.md, "Eq. 1-3 as implemented"), they are rates: alpha in rad per kelvin per
    second, beta in rad per (kg/(m^2 s)) per second.
    """

    enabled: bool = dataclasses.field(
        default=True, metadata={"unit": "", "doc": "Deform the proxy lattice at all."})
    kind: str = dataclasses.field(
        default="auto", metadata={"unit": "", "choices": list(LATTICE_KINDS),
                                  "doc": "Proxy lattice: 1x1xN stick (paper 4), NxMx1 sheet "
                                         "(paper 5), general NxMxK box (paper 3.3), or chosen "
                                         "from the shape's proportions."})
    segments: int = dataclasses.field(
        default=20, metadata={"unit": "", "ge": 1,
                              "doc": "Number N of stick segments along the long axis."})
    sheet_dims: tuple = dataclasses.field(
        default=(8, 8), metadata={"unit": "", "ge": 1,
                                  "doc": "Sheet lattice cells (N, M) along the two in-plane axes "
                                         "(in increasing local axis order)."})
    box_dims: tuple = dataclasses.field(
        default=(4, 4, 4), metadata={"unit": "", "ge": 1,
                                     "doc": "Box lattice cells (nx, ny, nz) along local x, y, z."})
    padding: float = dataclasses.field(
        default=0.0, metadata={"unit": "m", "ge": 0.0,
                               "doc": "Margin added on every side of the local bounds."})
    anchor: str = dataclasses.field(
        default="none", metadata={"unit": "", "choices": list(ANCHORS),
                                  "doc": "Stick end held fixed (fig. 5): none (both sides rotate "
                                         "about the active cell), tail (x=0 end) or head."})
    alpha: float = dataclasses.field(
        default=1.0e-4, metadata={"unit": "rad/(K s)", "ge": 0.0,
                                  "doc": "Eq. 3 weight of the face temperature difference: "
                                         "rotation rate per kelvin of difference. Box lattice: "
                                         "contraction strain rate per kelvin above T_thresh."})
    beta: float = dataclasses.field(
        default=2.0, metadata={"unit": "rad m^2/kg", "ge": 0.0,
                               "doc": "Eq. 3 weight of the face pyrolysis-rate difference: "
                                      "rotation rate per kg/(m^2 s) of difference. Box lattice: "
                                      "contraction strain per kg/m^2 of pyrolysed mass."})
    temperature_threshold: float = dataclasses.field(
        default=450.0, metadata={"unit": "K", "ge": 0.0,
                                 "doc": "T_thresh of eq. 3: both opposing faces must be at least "
                                        "this hot for the cell to deform."})
    pyrolysis_threshold: float = dataclasses.field(
        default=0.0, metadata={"unit": "kg/(m^2 s)", "ge": 0.0,
                               "doc": "P_thresh of eq. 3: both opposing faces must pyrolyse at "
                                      "least this fast for the cell to deform."})
    max_rotation_rate: float = dataclasses.field(
        default=0.5, metadata={"unit": "rad/s", "gt": 0.0,
                               "doc": "Saturation of the rotation rate of one cell."})
    max_cell_angle: float = dataclasses.field(
        default=math.pi / 4.0, metadata={"unit": "rad", "gt": 0.0, "le": math.pi / 2.0,
                                         "doc": "Largest accumulated bend of one stick segment or "
                                                "fold amount D_i of one sheet cell (also limited "
                                                "so no stick cell inverts, docs/ffd.md)."})
    fold_gain: float = dataclasses.field(
        default=1.0, metadata={"unit": "", "ge": 0.0,
                               "doc": "Sheet eq. 5 alpha: normal displacement per unit of "
                                      "D_i * dist_u on the fold axis."})
    pull_gain: float = dataclasses.field(
        default=0.3, metadata={"unit": "", "ge": 0.0,
                               "doc": "Sheet eq. 6 beta: in-plane pull toward the fold axis per "
                                      "unit of D_i * dist_u * dist_v."})
    falloff_cells: float = dataclasses.field(
        default=1.5, metadata={"unit": "cells", "gt": 0.0,
                               "doc": "Sheet fall-off radius R in lattice cells: dist_v is scaled "
                                      "by pi/(2R), so the cosine of eq. 5 reaches 0 at R."})
    fold_side: str = dataclasses.field(
        default="both", metadata={"unit": "", "choices": list(FOLD_SIDES),
                                  "doc": "Which part of a sheet cell's strip its fold moves: both "
                                         "(eq. 4 as the paper writes it: dist_u on either side, "
                                         "both ends of the strip rise) or edge (only the part "
                                         "between the cell and the sheet's nearer edge along the "
                                         "fold axis, by the distance past the cell: the larger "
                                         "part stays, the burnt margin curls, and the curl grows "
                                         "with the burnt width; docs/ffd.md)."})
    relax_iterations: int = dataclasses.field(
        default=16, metadata={"unit": "", "ge": 0,
                              "doc": "Sheet spring relaxation iterations per update (fig. 9)."})
    max_stretch: float = dataclasses.field(
        default=0.1, metadata={"unit": "", "ge": 0.0,
                               "doc": "Sheet relaxation acts on springs stretched beyond "
                                      "(1 + max_stretch) of their initial length."})
    box_iterations: int = dataclasses.field(
        default=40, metadata={"unit": "", "ge": 1,
                              "doc": "Box lattice spring projection iterations per update."})
    max_contraction: float = dataclasses.field(
        default=0.5, metadata={"unit": "", "gt": 0.0, "lt": 1.0,
                               "doc": "Cap of the box lattice's permanent edge contraction "
                                      "strain."})

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            meta = f.metadata
            if "choices" in meta and value not in meta["choices"]:
                raise ValueError(f"FFDParams.{f.name} must be one of {meta['choices']}, "
                                 f"got {value!r}")
            values = value if isinstance(value, (tuple, list)) else (value,)
            if isinstance(value, (tuple, list)):
                want = 3 if f.name == "box_dims" else 2
                if len(value) != want:
                    raise ValueError(f"FFDParams.{f.name} must have {want} entries, "
                                     f"got {value!r}")
                if any(int(v) != v for v in value):
                    raise ValueError(f"FFDParams.{f.name} must be integers, got {value!r}")
            for v in values:
                if isinstance(v, bool) or isinstance(v, str):
                    continue
                if not math.isfinite(v):
                    raise ValueError(f"FFDParams.{f.name} must be finite, got {v!r}")
                for key, ok, word in (("gt", lambda a, b: a > b, ">"),
                                      ("ge", lambda a, b: a >= b, ">="),
                                      ("lt", lambda a, b: a < b, "<"),
                                      ("le", lambda a, b: a <= b, "<=")):
                    if key in meta and not ok(v, meta[key]):
                        raise ValueError(f"FFDParams.{f.name} must be {word} {meta[key]}, "
                                         f"got {v!r}")
        if int(self.segments) != self.segments:
            raise ValueError(f"FFDParams.segments must be an integer, got {self.segments!r}")
