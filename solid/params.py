"""Parameters of a burning solid: ``SolidMaterial`` (what it is made of) and ``ShapeSpec`` (its
geometry in its own local frame).

Every field carries ``metadata`` with ``unit``, ``doc`` and bounds (``gt``, ``ge``, ``lt``,
``le``) or ``choices``; sim's scene schema reads them, and ``__post_init__`` checks the same bounds
so that an object built from Python code is refused the same way (``ValueError`` naming the field).

Material model (the kernels in ``solid/thermal.py`` and ``solid/regression.py`` implement it):

* Conduction: ``rho c dT/dt = div(k grad T)`` inside the solid.
* Boundary heat flux into a surface cell, per area [W/m^2]:
  ``q = h (T_gas - T) + emissivity * sigma * (T_gas^4 - T^4) + F h_f (T_f - T)``. The radiative
  term is off with the default ``emissivity = 0`` (it treats the gas next to the surface as a
  black body at ``T_gas``, which overstates the radiation of thin flames). The last term is the
  sub-grid flame (below).
* Sub-grid flame heat flux. A laminar flame standing on a burning surface is about a millimetre
  thick and sits a millimetre or less from the surface (its stand-off), far thinner than the
  fluid's cells: the gas temperature the coupling reads one fluid cell away is a cell average well
  below the flame's. As fire codes do for near-wall heat transfer they cannot resolve (the FDS
  Technical Reference Guide, "convective heat transfer to solid surfaces": a heat transfer
  coefficient from a sub-grid model, not from the cell temperature), the flame's own heat flux is
  modelled: ``h_f (T_f - T)`` with ``flame_heat_transfer_coefficient`` h_f (the gas conductivity over
  the stand-off, k_g / delta ~ 0.1 W/(m K) / 2 mm = 50 W/(m^2 K)) and ``flame_temperature`` T_f,
  on the flame's cover F of the surface cell [0..1], whose share exchanges with the flame instead of
  the resolved gas (``thermal.conduct``: F h_f (T_f - T) + (1 - F) (h + h_rad) (T_g - T)); F = max(gas flame, attachment),
  where the gas flame is the fluid's flame intensity next to the cell (the coupling samples it:
  where the resolved flame or its plume lies against the surface, e.g. above a burning zone or
  along a stick whose head points down), and the attachment ``clamp(1 - d / flame_attachment_length,
  0, 1)`` falls linearly with the distance d [m] in the solid's local space from the nearest cell
  that pyrolyses at or above its ignition temperature with a gas flame of at least
  ``solid.flame.ANCHOR`` next to it (the flame's leading edge reaches over the unburnt surface
  next to the burning zone: the heated length of flame spread theory, de Ris 1969, Quintiere's
  "Fundamentals of Fire Phenomena" ch. 8). The flame spreads because this flux heats the unburnt
  surface next to a burning zone to ignition, which releases fuel the fluid burns; nothing moves
  a front. h_f = 0 (the default) turns the term off. The attachment is the flame's leading edge
  lying over the surface, and buoyancy decides which side it lies on: the flow it induces lifts the
  flame off a surface facing down and lays it over one facing up (flame spread along a floor is
  faster than along a ceiling). ``flame_underside_share`` is the share a surface facing straight down
  keeps (1, the default: no side preferred); the coupling supplies each cell's cosine between its
  outward normal in the world (through the FFD and the pose) and up (``SolidState.surface_up``).
* Pyrolysis rate of a pyrolysis front cell [kg/(m^2 s)], zero at or below
  ``pyrolysis_temperature``; above it

  - ``"linear"``:    ``r = linear_coefficient * (T - pyrolysis_temperature)``
  - ``"arrhenius"``: ``r = arrhenius_prefactor * exp(-activation_temperature / T)``

  and in both cases ``r = max(r, ignition_rate_floor)`` where ``T >= ignition_temperature``
  (an ignited surface burns at least at the steady burning flux of the material), then
  ``r = min(r, max_pyrolysis_rate)``.
* Ignition: the fluid burns the released fuel gas where the gas is hot enough (fluid/); on the
  solid side ``ignition_temperature`` sets the rate floor above and the ``burning`` flag of
  ``SolidBody.stats()`` (some front cell at or above it).
* Decomposition and char. Each cell keeps how far it has charred, ``char`` in [0, 1]: the fraction
  of its burnable mass (all but ``char_fraction`` of its initial mass) pyrolysed. A cell that is not
  yet char is a pyrolysis front cell where it touches the gas (its exposed surface) or a fully
  charred neighbour (the face between them); it loses burnable mass at ``r`` times that front area
  (the exposed area and, per axis, the charred faces, combined as the components of an area
  vector, so that an oblique front is counted right on average),
  ``fuel_yield`` of it as fuel gas (the rest water vapour and inert gas). The front thus moves into
  the solid at ``r / (density (1 - char_fraction))`` [m/s], and the char stays in place as a solid
  of density ``char_fraction * density`` with ``char_conductivity`` and ``char_specific_heat``
  (char insulates the wood beneath it); a partly charred cell mixes wood and char in proportion:
  conductivity ``(1 - c) k + c k_char``, heat capacity per volume
  ``density ((1 - c) specific_heat + c char_fraction char_specific_heat)``.
* Char oxidation: a fully charred surface cell at or above ``ignition_temperature`` burns away at
  ``char_oxidation_rate`` [kg/(m^2 s)] (0 by default: the char stays); the surface regresses at
  ``char_oxidation_rate / (char_fraction density)`` and the lost char leaves as inert gas (no fuel).
  The heat of the char's oxidation is not modelled. A material without char (``char_fraction`` 0)
  leaves nothing behind: its charred cells give way at the fastest pyrolysis regression,
  ``max_pyrolysis_rate / density``.
* ``heat_of_pyrolysis`` [J/kg] is the endothermic heat the decomposition draws from the front
  cell (0 by default; dry wood 0.1-1 MJ/kg).
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Optional

PYROLYSIS_LAWS = ("linear", "arrhenius")
SHAPE_KINDS = ("match", "sheet", "box", "cylinder", "sphere", "mesh")
MATCH_PROFILES = ("square", "round")


def _f(default, unit, doc, **bounds):
    return field(default=default, metadata={"unit": unit, "doc": doc, **bounds})


def _ftuple(default, unit, doc, **bounds):
    return field(default_factory=lambda: tuple(default), metadata={"unit": unit, "doc": doc, **bounds})


def check_fields(obj) -> None:
    """Checks every field of a dataclass against its metadata bounds and choices.

    Raises:
        ValueError: naming the first field whose value is out of bounds or not among its choices.
    """
    cls = type(obj).__name__
    for f in dataclasses.fields(obj):
        md = f.metadata
        v = getattr(obj, f.name)
        if v is None:
            continue
        if "choices" in md and v not in md["choices"]:
            raise ValueError(f"{cls}.{f.name} = {v!r} is not one of {list(md['choices'])}")
        values = v if isinstance(v, (tuple, list)) else (v,)
        for x in values:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                continue
            if not math.isfinite(x):
                raise ValueError(f"{cls}.{f.name} = {v!r} must be finite")
            for key, ok, word in (("gt", lambda a, b: a > b, ">"), ("ge", lambda a, b: a >= b, ">="),
                                  ("lt", lambda a, b: a < b, "<"), ("le", lambda a, b: a <= b, "<=")):
                if key in md and not ok(x, md[key]):
                    raise ValueError(f"{cls}.{f.name} = {v!r} must be {word} {md[key]} [{md.get('unit', '')}]")


@dataclass
class SolidMaterial:
    """A burning material, SI units. Defaults: the pine/aspen wood of a match stick.

    See the module docstring for the model each field enters.
    """

    density: float = _f(450.0, "kg/m^3", "initial density of the solid (match wood ~ 400-500)", gt=0.0)
    """Initial density [kg/m^3]."""
    specific_heat: float = _f(1700.0, "J/(kg K)", "specific heat capacity (dry wood ~ 1200-2300)", gt=0.0)
    """Specific heat capacity [J/(kg K)]."""
    conductivity: float = _f(0.12, "W/(m K)", "thermal conductivity (wood across the grain ~ 0.1-0.2)", gt=0.0)
    """Thermal conductivity [W/(m K)]."""
    pyrolysis_temperature: float = _f(573.15, "K", "surface temperature above which the solid decomposes "
                                      "(wood ~ 550-600 K); no mass is lost at or below it", gt=0.0)
    """Pyrolysis onset temperature [K]."""
    ignition_temperature: float = _f(623.15, "K", "surface temperature at and above which the surface counts as "
                                     "ignited: the pyrolysis rate is at least ignition_rate_floor and stats() "
                                     "reports burning; must be >= pyrolysis_temperature (wood ~ 600-650 K)", gt=0.0)
    """Ignition temperature of the surface [K]."""
    pyrolysis_law: str = _f("linear", "", "rate law above the pyrolysis temperature: linear: "
                            "r = linear_coefficient * (T - pyrolysis_temperature); arrhenius: "
                            "r = arrhenius_prefactor * exp(-activation_temperature / T); capped at "
                            "max_pyrolysis_rate", choices=list(PYROLYSIS_LAWS))
    """Pyrolysis rate law, ``"linear"`` or ``"arrhenius"``."""
    linear_coefficient: float = _f(1.0e-4, "kg/(m^2 s K)", "slope of the linear pyrolysis law", ge=0.0)
    """Slope of the linear law [kg/(m^2 s K)]."""
    arrhenius_prefactor: float = _f(2.8e6, "kg/(m^2 s)", "pre-exponential factor of the Arrhenius law "
                                    "(default: ~0.02 kg/(m^2 s) at 800 K)", ge=0.0)
    """Pre-exponential factor of the Arrhenius law [kg/(m^2 s)]."""
    activation_temperature: float = _f(15000.0, "K", "activation temperature E/R of the Arrhenius law "
                                       "(wood E ~ 125 kJ/mol)", ge=0.0)
    """Activation temperature E/R of the Arrhenius law [K]."""
    max_pyrolysis_rate: float = _f(0.05, "kg/(m^2 s)", "cap of the pyrolysis mass flux", gt=0.0)
    """Cap of the pyrolysis rate [kg/(m^2 s)]."""
    ignition_rate_floor: float = _f(0.005, "kg/(m^2 s)", "least pyrolysis rate of a surface at or above the "
                                    "ignition temperature (steady burning flux; wood ~ 0.005-0.015)", ge=0.0)
    """Pyrolysis rate floor of an ignited surface [kg/(m^2 s)]."""
    fuel_yield: float = _f(0.7, "kg/kg", "fraction of the lost mass released as combustible fuel gas", ge=0.0, le=1.0)
    """Fuel gas released per mass lost [kg/kg]."""
    char_fraction: float = _f(0.2, "kg/kg", "fraction of the initial density that never burns: a burnt-out "
                              "cell keeps it as char (wood ~ 0.15-0.3)", ge=0.0, lt=1.0)
    """Char residue fraction of the initial density [kg/kg]."""
    heat_transfer_coefficient: float = _f(25.0, "W/(m^2 K)", "convective heat transfer coefficient h between "
                                          "the gas and the surface: q = h (T_gas - T)", ge=0.0)
    """Convective heat transfer coefficient [W/(m^2 K)]."""
    emissivity: float = _f(0.0, "", "surface emissivity of the optional radiative exchange "
                           "q = emissivity sigma (T_gas^4 - T^4); 0 turns it off", ge=0.0, le=1.0)
    """Surface emissivity of the radiative term [dimensionless]."""
    volatile_heating_time: float = _f(0.0, "s", "time constant tau with which volatiles leaving a surface at "
                                      "or above ignition_temperature heat the gas cells they enter toward the "
                                      "surface temperature, by the fraction 1 - exp(-dt/tau) per substep (coupling); "
                                      "0: at once, a hold applied every substep, whose effect grows as the step "
                                      "shrinks (docs/convergence.md)", ge=0.0)
    """Time constant of the lit volatiles' heating of the gas [s]."""
    heat_of_pyrolysis: float = _f(0.0, "J/kg", "endothermic heat drawn from the surface per mass "
                                  "decomposed (dry wood ~ 1e5-1e6)", ge=0.0)
    """Heat of pyrolysis [J/kg]."""
    char_conductivity: float = _f(0.08, "W/(m K)", "thermal conductivity of the char a pyrolysed cell leaves "
                                  "(wood char ~ 0.05-0.1)", gt=0.0)
    """Char conductivity [W/(m K)]."""
    char_specific_heat: float = _f(1100.0, "J/(kg K)", "specific heat of the char (wood char ~ 700-1300); its "
                                   "density is char_fraction * density", gt=0.0)
    """Char specific heat [J/(kg K)]."""
    char_oxidation_rate: float = _f(0.0, "kg/(m^2 s)", "mass flux at which a fully charred surface at or above "
                                    "ignition_temperature burns away (0: the char stays; glowing wood char "
                                    "~ 1e-4-1e-3)", ge=0.0)
    """Char oxidation mass flux [kg/(m^2 s)]."""
    flame_heat_transfer_coefficient: float = _f(0.0, "W/(m^2 K)", "h_f of the sub-grid flame heat flux "
                                                "F h_f (flame_temperature - T) into the share F of a surface cell "
                                                "a flame covers, which then exchanges no heat with the resolved "
                                                "gas (the gas conductivity over the flame's stand-off, "
                                                "~ 0.1 W/(m K) / 1-3 mm = 30-100); 0 turns it off", ge=0.0)
    """Sub-grid flame heat transfer coefficient [W/(m^2 K)]."""
    flame_temperature: float = _f(1800.0, "K", "temperature of the sub-grid flame sheet (a laminar wood or "
                                  "paper flame: 1400-1900)", gt=0.0)
    """Sub-grid flame temperature [K]."""
    flame_attachment_length: float = _f(0.003, "m", "reach of the sub-grid flame over the surface beyond a "
                                        "burning cell: its cover falls linearly from 1 there to 0 at this "
                                        "distance (a small laminar flame's heated length: ~ 1-5 mm); 0: the "
                                        "gas flame alone covers the surface", ge=0.0)
    """Reach of the sub-grid flame beyond a burning cell [m]."""
    flame_gas_diffusivity: float = _f(2.0e-4, "m^2/s", "thermal diffusivity alpha of the gas at the flame's "
                                      "leading edge (air at 1000-1200 K: 1.7e-4-2.3e-4): gas flowing toward the "
                                      "burning zone at u (an opposed flow) shortens the attachment length L to "
                                      "L / (1 + u L / alpha), the heated length alpha / u of opposed-flow flame "
                                      "spread; 0: the reach does not depend on the flow", ge=0.0)
    """Gas diffusivity that sets how an opposed flow shortens the flame's reach [m^2/s]."""
    flame_buoyant_speed: float = _f(0.0, "m/s", "speed of the sub-grid flame's own buoyant flow, up along the "
                                    "surface (a small laminar flame: ~ sqrt(g L_f (T_f - T_a) / T_a) ~ 0.2-0.6); "
                                    "its part along the spread, u_b (up . s) for a spread direction s, lengthens "
                                    "the attachment where the spread climbs (up to flame_concurrent_reach) and "
                                    "shortens it where it descends; 0: no such flow", ge=0.0)
    """Speed of the sub-grid flame's buoyant flow along the surface [m/s] (0: off)."""
    flame_concurrent_reach: float = _f(0.0, "m", "longest reach of the sub-grid flame that a flow along the "
                                       "spread (concurrent: away from the burning zone at u) can lay over the "
                                       "surface: it lengthens the attachment length L to "
                                       "min(L (1 + u L / alpha), this), the flame's leading edge carried "
                                       "downstream over the time L^2 / alpha heat takes to cross it (a small "
                                       "laminar flame's length along a surface: ~ 5-20 mm); 0 or at most L: "
                                       "no lengthening", ge=0.0)
    """Longest flame reach a concurrent flow can give [m] (0: off)."""
    flame_underside_share: float = _f(1.0, "", "share of the sub-grid flame's attachment that a surface facing "
                                      "straight down receives (the buoyant flow lifts a flame off the underside "
                                      "of a burning surface and lays it over the upper side): a surface whose "
                                      "outward normal makes the cosine c with up gets 1 - (1 - share) max(0, -c) of "
                                      "it; 1: all faces alike", ge=0.0, le=1.0)
    """Share of the attachment on a downward-facing surface [0..1]."""

    def __post_init__(self):
        check_fields(self)
        if self.ignition_temperature < self.pyrolysis_temperature:
            raise ValueError(f"SolidMaterial.ignition_temperature = {self.ignition_temperature} K is below "
                             f"pyrolysis_temperature = {self.pyrolysis_temperature} K: a surface must "
                             "decompose before it can burn")
        if self.ignition_rate_floor > self.max_pyrolysis_rate:
            raise ValueError(f"SolidMaterial.ignition_rate_floor = {self.ignition_rate_floor} exceeds "
                             f"max_pyrolysis_rate = {self.max_pyrolysis_rate} [kg/(m^2 s)]")

    @property
    def diffusivity(self) -> float:
        """Thermal diffusivity k / (rho c) [m^2/s]."""
        return self.conductivity / (self.density * self.specific_heat)

    @property
    def max_regression_speed(self) -> float:
        """Fastest move of the pyrolysis front into the solid, max_pyrolysis_rate / (density (1 - char))
        [m/s]."""
        return self.max_pyrolysis_rate / (self.density * (1.0 - self.char_fraction))

    @property
    def max_surface_speed(self) -> float:
        """Fastest regression of the outer surface [m/s]: char oxidation,
        char_oxidation_rate / (char_fraction density), or for a char-free material the fastest
        pyrolysis regression max_pyrolysis_rate / density."""
        if self.char_fraction <= 0.0:
            return self.max_pyrolysis_rate / self.density
        return self.char_oxidation_rate / (self.char_fraction * self.density)

    @property
    def char_heat_capacity(self) -> float:
        """Heat capacity per volume of the char [J/(m^3 K)], char_fraction density char_specific_heat
        (that of the wood for a char-free material, whose char cells give way at once)."""
        if self.char_fraction <= 0.0:
            return self.density * self.specific_heat
        return self.char_fraction * self.density * self.char_specific_heat

    @classmethod
    def wood(cls, **overrides) -> "SolidMaterial":
        """Match-stick wood (the defaults)."""
        return cls(**overrides)

    @classmethod
    def match_head(cls, **overrides) -> "SolidMaterial":
        """A safety-match head (potassium chlorate, sulfur, glue, glass powder): denser, ignites and
        decomposes at lower temperature and faster than the wood, little char."""
        p = dict(density=1300.0, specific_heat=1000.0, conductivity=0.25, pyrolysis_temperature=450.0,
                 ignition_temperature=480.0, linear_coefficient=5.0e-4, max_pyrolysis_rate=0.1,
                 ignition_rate_floor=0.02, fuel_yield=0.9, char_fraction=0.3)
        p.update(overrides)
        return cls(**p)

    @classmethod
    def paper(cls, **overrides) -> "SolidMaterial":
        """Office paper (cellulose): ~ 80 g/m^2 at 0.1 mm."""
        p = dict(density=800.0, specific_heat=1340.0, conductivity=0.06, pyrolysis_temperature=500.0,
                 ignition_temperature=533.0, linear_coefficient=1.5e-4, max_pyrolysis_rate=0.05,
                 ignition_rate_floor=0.005, fuel_yield=0.75, char_fraction=0.1)
        p.update(overrides)
        return cls(**p)


def sheet_cells_across(thickness: float, cell_size: float, min_cells_across: int = 3) -> int:
    """Number of local cells through a sheet's thickness.

    The sheet rule: a sheet is resolved by a whole number of cells through its thickness, at least
    ``min_cells_across`` and at least as many as the requested ``cell_size`` gives:
    ``n = max(min_cells_across, ceil(thickness / cell_size))``.

    Args:
        thickness: sheet thickness [m].
        cell_size: requested local cell edge [m].
        min_cells_across: fewest cells through the thickness.
    """
    if thickness <= 0 or cell_size <= 0:
        raise ValueError(f"thickness ({thickness} m) and cell_size ({cell_size} m) must be > 0")
    return max(int(min_cells_across), int(math.ceil(thickness / cell_size - 1e-9)))


def sheet_cell_size(thickness: float, cell_size: float, min_cells_across: int = 3) -> float:
    """The local cell edge [m] a sheet actually gets: ``thickness / sheet_cells_across(...)``.

    This is never larger than the requested ``cell_size``, and the sheet is exactly
    ``sheet_cells_across(...)`` cells thick (its faces lie on cell faces).
    """
    return thickness / sheet_cells_across(thickness, cell_size, min_cells_across)


@dataclass
class ShapeSpec:
    """Geometry of a solid in its canonical local frame [m].

    Local frames:
      * ``match``, ``cylinder``: a stick along local +x from x = 0 (tail) to x = ``length`` (head
        end), centred on the x axis.
      * ``match``: square profile (edge ``width``) or round profile (``radius``); when
        ``head_radius > 0`` a capsule head of radius ``head_radius`` fills
        ``length - head_length <= x <= length`` (needs ``head_length >= 2 head_radius``); the head
        gets ``SolidBody``'s ``head_material`` (the stick's material when that is None).
      * ``sheet``: the x-y plane from (0, 0) to (``size_x``, ``size_y``), thickness along z centred
        at z = 0. The local cells are refined so that the thickness is at least
        ``min_cells_across`` cells (see ``sheet_cells_across``).
      * ``box`` (edges ``size``) and ``sphere`` (``radius``): centred at the origin.
      * ``mesh``: a closed triangle mesh file (OBJ, PLY, STL, or anything pyvista reads) in its
        own coordinates, times ``mesh_scale``.
    """

    kind: str = _f("match", "", "shape primitive or mesh", choices=list(SHAPE_KINDS))
    """Shape kind."""
    length: float = _f(0.04, "m", "match/cylinder: length along local x (tail at x = 0)", gt=0.0)
    """Stick length [m]."""
    profile: str = _f("square", "", "match: cross-section of the stick", choices=list(MATCH_PROFILES))
    """Match stick cross-section."""
    width: float = _f(0.002, "m", "match (square profile): edge of the square cross-section", gt=0.0)
    """Square stick edge [m]."""
    radius: float = _f(0.001, "m", "match (round profile), cylinder, sphere: radius", gt=0.0)
    """Radius [m]."""
    head_radius: float = _f(0.0015, "m", "match: radius of the capsule head (0: no head)", ge=0.0)
    """Match head radius [m]."""
    head_length: float = _f(0.004, "m", "match: length of the head along x, ending at x = length "
                            "(>= 2 head_radius)", ge=0.0)
    """Match head length [m]."""
    size_x: float = _f(0.05, "m", "sheet: extent along local x", gt=0.0)
    """Sheet extent along x [m]."""
    size_y: float = _f(0.05, "m", "sheet: extent along local y", gt=0.0)
    """Sheet extent along y [m]."""
    thickness: float = _f(1.0e-4, "m", "sheet: thickness along local z", gt=0.0)
    """Sheet thickness [m]."""
    min_cells_across: int = _f(3, "", "sheet: fewest local cells through the thickness", ge=1, le=64)
    """Fewest cells through a sheet's thickness."""
    size: tuple = _ftuple((0.01, 0.01, 0.01), "m", "box: edges along local x, y, z", gt=0.0)
    """Box edges [m]."""
    path: str = _f("", "", "mesh: path of a closed triangle mesh (OBJ, PLY, STL)")
    """Mesh file path."""
    mesh_scale: float = _f(1.0, "m", "mesh: metres per file unit (0.001 for a file in mm)", gt=0.0)
    """Metres per mesh file unit."""

    def __post_init__(self):
        if isinstance(self.size, list):
            self.size = tuple(self.size)
        check_fields(self)
        if len(self.size) != 3:
            raise ValueError(f"ShapeSpec.size = {self.size!r} must have 3 components [m]")
        if self.kind == "match" and self.head_radius > 0.0:
            if self.head_length < 2.0 * self.head_radius:
                raise ValueError(f"ShapeSpec.head_length = {self.head_length} m is shorter than the head's "
                                 f"diameter 2 * head_radius = {2 * self.head_radius} m")
            if self.head_length > self.length:
                raise ValueError(f"ShapeSpec.head_length = {self.head_length} m exceeds length = {self.length} m")
        if self.kind == "mesh" and not self.path:
            raise ValueError("ShapeSpec.path: a mesh shape needs the path of a mesh file")

    def resolved(self, base_dir: str) -> "ShapeSpec":
        """A copy whose relative mesh ``path`` is made absolute against ``base_dir``."""
        if self.kind != "mesh" or not self.path or os.path.isabs(self.path):
            return self
        return dataclasses.replace(self, path=os.path.join(base_dir, self.path))

    def effective_cell_size(self, cell_size: float) -> float:
        """The local cell edge [m] this shape is simulated at, given the requested ``cell_size``:
        the sheet rule (``sheet_cell_size``) for a sheet, ``cell_size`` otherwise."""
        if cell_size <= 0:
            raise ValueError(f"cell_size = {cell_size} m must be > 0")
        if self.kind == "sheet":
            return sheet_cell_size(self.thickness, cell_size, self.min_cells_across)
        return float(cell_size)


@dataclass
class RigidParams:
    """Contact and forcing of the solids whose pose is ``free`` (the rigid-body part of the solid
    module, ``solid.rigid``); a scene without free solids ignores them.

    A free solid is a rigid body whose mass, centre of mass and inertia come from its remaining mass
    at every substep (so they change as it burns). Gravity is the scene's vector. The gas pushes it
    by the pressure on the fluid faces around its resolved cells and by a sub-grid normal drag on
    each windward surface cell (one the gas flows into, u_rel . n < 0), ``0.5 rho_air C_d (u_rel .
    n)^2 A`` pushing into it (``drag_coefficient`` C_d: a thin plate broadside to the flow gets C_d on
    its frontal area, about 1.2 measured). Leeward faces get nothing: a sheet lying on the table is
    not lifted by the flame rising off its top. Contacts
    (Newton's collision pipeline and XPBD solver) are against the ground plane, the domain's walls
    and the other free solids, each solid's collision shape being one box per FFD lattice cell that
    follows the lattice's deformation. ``min_part_mass`` applies to every solid (decomposition)."""

    ground_height: Optional[float] = _f(None, "m", "height of the ground plane along up (against gravity) "
                                        "from the world origin: the plane {x : x . up = ground_height}; null: no "
                                        "ground")
    walls: bool = _f(True, "", "the six faces of the fluid domain are walls for the free solids (they stay "
                     "inside the simulated gas)")
    friction: float = _f(0.5, "1", "Coulomb friction coefficient of every contact (wood on wood about 0.4-0.5)",
                         ge=0.0, le=10.0)
    restitution: float = _f(0.1, "1", "coefficient of restitution of every contact (0: no bounce)", ge=0.0, le=1.0)
    drag_coefficient: float = _f(1.2, "1", "sub-grid normal drag coefficient of the windward faces (a flat "
                                 "plate broadside: about 1.2; 0: only the resolved pressure force of the gas)",
                                 ge=0.0, le=100.0)
    gas_force: bool = _f(True, "", "the gas pushes the free solids (pressure and drag); false: only gravity "
                         "and contacts move them")
    substeps: int = _f(4, "", "rigid-body steps per coupled substep", ge=1, le=1000)
    iterations: int = _f(8, "", "XPBD constraint iterations per rigid-body step", ge=1, le=1000)
    contact_gap: float = _f(5.0e-4, "m", "contact detection gap of each shape: two shapes closer than the sum of their gaps, twice this, make contacts",
                            gt=0.0, le=1.0)
    min_part_mass: float = _f(1.0e-6, "kg", "decomposition, for every solid: once per frame, each part of a "
                              "solid's material that has come apart from its heaviest part and is lighter than "
                              "this is released to the gas (its fuel gas as fuel, the rest as smoke); heavier "
                              "parts stay with the solid", ge=0.0)
    min_mass: float = _f(1.0e-9, "kg", "floor of a free solid's mass and the scale of its inertia's floor, so "
                         "a solid that has burnt (almost) away stays a well-posed body", gt=0.0)

    def __post_init__(self):
        check_fields(self)
