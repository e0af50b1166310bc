"""Fire parameters of the world-space fluid solver (``FluidParams``).

Every field carries ``metadata`` with ``unit``, ``doc`` and bounds (``gt``, ``ge``, ``lt``,
``le``) or ``choices``; sim's scene schema reads them, and ``FluidParams.__post_init__`` checks
the same bounds so that a solver built from Python code is refused the same way.

Model summary (the kernels of ``fluid/combustion.py`` and ``fluid/forces.py`` implement it):

* Combustion (first-order in fuel, oxygen-limited): where the gas temperature exceeds
  ``ignition_temperature`` a fraction ``1 - exp(-burn_rate * dt)`` of the local fuel burns. The
  heat of combustion raises the temperature by ``burnt * heat_of_combustion / (air_density *
  specific_heat)`` [K] (constant-density heat capacity of the air in the cell). The fuel is not
  mixed with oxygen explicitly; instead the reaction stops where the gas has reached
  ``adiabatic_flame_temperature`` (the cell's oxygen is used up), so the unburnt fuel waits for
  mixing with cooler, fresh air. This closure keeps the flame temperature physical without a
  clamp on the temperature itself and without losing energy.
* Expansion (Nguyen, Fedkiw & Jensen 2002): the heat release expands the gas. For an ideal gas
  at constant pressure ``div u = (1/T) DT/Dt``, so the combustion heating enters the projection
  as the divergence source ``S = expansion * (dT_comb/dt) / T`` [1/s].
* Buoyancy (ideal gas at constant pressure, rho/rho_amb = T_amb/T): acceleration
  ``-g * buoyancy_thermal * (T - T_amb) / T_amb + g * buoyancy_smoke * smoke / air_density``
  against the scene's gravity vector ``g``.
* Vorticity confinement (Fedkiw, Stam & Jensen 2001): ``f = epsilon * dx * (N x omega)``.
* Diffusion (fluid/diffusion.py): heat, fuel and smoke diffuse with ``gas_diffusivity``
  (D_amb (T/T_amb)^n), the velocity with the viscosity ``gas_prandtl_number`` times it: the
  molecular mixing and drag of a laminar flame.
* Cooling: Newtonian ``dT/dt = -cooling_rate (T - T_amb)`` and optional optically thin
  radiation ``dT/dt = -4 kappa sigma (T^4 - T_amb^4) / (air_density * specific_heat)``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

ADVECTION_SCHEMES = ("semi_lagrangian", "maccormack")

DEFAULT_GRAVITY = (0.0, -9.81, 0.0)
"""Gravitational acceleration [m/s^2] where a scene or caller gives none: 9.81 m/s^2 along -y.
Nothing in firesim assumes an up axis; this is only the default of the vector."""

DEFAULT_AMBIENT_TEMPERATURE = 293.15
"""Ambient air temperature [K] where a scene or caller gives none."""


def _f(default, unit, doc, **bounds):
    return field(default=default, metadata={"unit": unit, "doc": doc, **bounds})


@dataclass
class FluidParams:
    """Parameters of the fire (gas) simulation, SI units. Defaults give a small match flame.

    Fields are validated on construction; an invalid value raises ``ValueError`` naming the
    field.
    """

    # --- the air -------------------------------------------------------------------------------
    air_density: float = _f(1.2, "kg/m^3", "density of the ambient air (constant-density "
                            "incompressible model; enters the projection and the heat capacity)", gt=0.0)
    """Density of the ambient air [kg/m^3]."""
    specific_heat: float = _f(1005.0, "J/(kg K)", "specific heat of the gas at constant pressure "
                              "(air); heat capacity per volume is air_density * specific_heat", gt=0.0)
    """Specific heat of the gas at constant pressure [J/(kg K)]."""

    # --- combustion ----------------------------------------------------------------------------
    ignition_temperature: float = _f(600.0, "K", "gas temperature above which fuel gas burns "
                                     "(wood pyrolysis volatiles ignite around 550-650 K)", gt=0.0)
    """Gas temperature above which fuel burns [K]."""
    burn_rate: float = _f(30.0, "1/s", "first-order reaction rate: the fraction 1 - exp(-burn_rate*dt) "
                          "of the fuel in a burning cell is consumed per substep", ge=0.0)
    """First-order burn rate of the fuel gas [1/s]."""
    heat_of_combustion: float = _f(1.5e7, "J/kg", "heat released per kg of fuel gas burnt "
                                   "(wood volatiles ~ 12-16 MJ/kg); raises the temperature by "
                                   "burnt * heat_of_combustion / (air_density * specific_heat)", ge=0.0)
    """Heat released per kg of fuel burnt [J/kg]."""
    adiabatic_flame_temperature: float = _f(1800.0, "K", "oxygen-limited ceiling of the heat release: "
                                            "fuel does not burn in gas already at this temperature "
                                            "(its oxygen is used up); must exceed ignition_temperature",
                                            gt=0.0)
    """Temperature at which a cell's reaction stops for lack of oxygen [K]."""
    smoke_yield: float = _f(0.02, "kg/kg", "smoke (soot) mass produced per kg of fuel burnt "
                            "(wood ~ 0.01-0.02)", ge=0.0, le=1.0)
    """Smoke mass produced per fuel mass burnt [kg/kg]."""
    flame_reference_rate: float = _f(3.0, "kg/(m^3 s)", "reaction rate (fuel burnt per volume and "
                                     "time) that shows as a full flame (flame = 1)", gt=0.0)
    """Reaction rate mapped to flame = 1 [kg/(m^3 s)]."""
    expansion: float = _f(1.0, "1", "scale of the gas expansion of the reaction (Nguyen, Fedkiw & "
                          "Jensen 2002); 1 = ideal-gas isobaric expansion S = (dT/dt)/T", ge=0.0)
    """Scale of the ideal-gas expansion source [dimensionless]."""

    # --- forces --------------------------------------------------------------------------------
    buoyancy_thermal: float = _f(1.0, "1", "scale of the ideal-gas thermal buoyancy "
                                 "-g (T - T_amb)/T_amb; 1 is physical", ge=0.0)
    """Scale of the thermal buoyancy [dimensionless]."""
    buoyancy_smoke: float = _f(1.0, "1", "scale of the smoke weight g * smoke / air_density; 1 is "
                               "physical", ge=0.0)
    """Scale of the smoke weight [dimensionless]."""
    vorticity_confinement: float = _f(0.0, "1/s", "epsilon of vorticity confinement "
                                      "f = epsilon * dx * (N x omega) (Fedkiw, Stam & Jensen 2001); 0 (off) by "
                                      "default: a match or paper flame is laminar, and the confinement, which "
                                      "restores the swirl a coarse grid loses in a turbulent fire, makes such a "
                                      "flow chaotic (a coupled run then no longer converges as dt shrinks); "
                                      "5-20 for the look of a large, turbulent fire", ge=0.0)
    """Vorticity confinement strength epsilon [1/s]."""

    # --- cooling and dissipation ---------------------------------------------------------------
    cooling_rate: float = _f(2.0, "1/s", "Newtonian cooling dT/dt = -cooling_rate (T - T_amb)", ge=0.0)
    """Newtonian cooling rate [1/s]."""
    radiative_absorption: float = _f(0.0, "1/m", "absorption coefficient kappa of optically thin "
                                     "radiative cooling dT/dt = -4 kappa sigma (T^4 - T_amb^4)/(rho c_p); "
                                     "0 disables it", ge=0.0)
    """Absorption coefficient of the radiative T^4 cooling [1/m]."""
    gas_diffusivity: float = _f(0.0, "m^2/s", "molecular diffusivity of heat, fuel and smoke in the gas "
                                "at the ambient temperature (air: 2.1e-5; Lewis number 1), rising as "
                                "(T/T_amb)^gas_diffusivity_exponent; it mixes a laminar flame's fuel with "
                                "the air and cools its plume (fluid/diffusion.py). 0 (off) by default: "
                                "on cells much wider than a laminar flame the grid's own mixing and the "
                                "calibrated burn_rate stand for it (the burner's Heskestad check is "
                                "calibrated without it, and air's value halves its flame there, as heat "
                                "reaching the unmixed fuel core ignites it); the match scenes set air's "
                                "value", ge=0.0)
    """Gas diffusivity at ambient temperature [m^2/s]."""
    gas_diffusivity_exponent: float = _f(1.75, "1", "exponent n of the diffusivity's temperature law "
                                         "D = gas_diffusivity (T/T_amb)^n (air: ~1.75 over 300-2000 K)",
                                         ge=0.0, le=3.0)
    """Temperature exponent of the gas diffusivity [dimensionless]."""
    gas_prandtl_number: float = _f(0.7, "1", "Prandtl number nu / D of the gas: its kinematic viscosity "
                                   "is gas_prandtl_number * gas_diffusivity (T/T_amb)^n (air: 0.7); 0 leaves the "
                                   "velocity undiffused", ge=0.0, le=10.0)
    """Prandtl number of the gas [dimensionless]."""
    smoke_dissipation: float = _f(0.1, "1/s", "exponential decay rate of the smoke density", ge=0.0)
    """Decay rate of smoke [1/s]."""
    flame_dissipation: float = _f(30.0, "1/s", "exponential decay rate of the flame field once the "
                                  "reaction stops (flame lifetime 1/rate)", ge=0.0)
    """Decay rate of the flame field [1/s]."""
    velocity_dissipation: float = _f(0.0, "1/s", "exponential damping rate of the velocity", ge=0.0)
    """Damping rate of the velocity [1/s]."""

    # --- advection -----------------------------------------------------------------------------
    velocity_advection: str = _f("semi_lagrangian", "", "advection scheme of the velocity; semi-Lagrangian "
                                 "by default: in a burning scene whose substeps are capped below the CFL count, "
                                 "MacCormack velocity advection fed spurious 10-40 m/s spikes near the flame, "
                                 "while vorticity confinement restores the detail semi-Lagrangian smooths away",
                                 choices=list(ADVECTION_SCHEMES))
    """Advection scheme of the velocity."""
    temperature_advection: str = _f("maccormack", "", "advection scheme of the temperature",
                                    choices=list(ADVECTION_SCHEMES))
    """Advection scheme of the temperature."""
    fuel_advection: str = _f("maccormack", "", "advection scheme of the fuel", choices=list(ADVECTION_SCHEMES))
    """Advection scheme of the fuel."""
    density_advection: str = _f("maccormack", "", "advection scheme of the smoke density",
                                choices=list(ADVECTION_SCHEMES))
    """Advection scheme of the smoke density."""
    flame_advection: str = _f("semi_lagrangian", "", "advection scheme of the flame field",
                              choices=list(ADVECTION_SCHEMES))
    """Advection scheme of the flame field."""
    conserve_fuel: bool = _f(True, "", "rescale the advected fuel so that its total equals the total "
                             "before advection minus what left through open faces (semi-Lagrangian "
                             "advection alone is not conservative)", choices=[True, False])
    """Global conservative correction of the fuel advection."""

    # --- pressure ------------------------------------------------------------------------------
    pressure_tolerance: float = _f(1e-5, "1", "relative residual tolerance of the pressure solver", gt=0.0, lt=1.0)
    """Relative residual tolerance of the pressure solve [dimensionless]."""
    pressure_max_iterations: int = _f(200, "1", "iteration limit of the pressure solver", ge=1)
    """Iteration limit of the pressure solve."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            meta = f.metadata
            if f.type in ("bool", bool):
                if not isinstance(value, bool):
                    raise ValueError(f"FluidParams.{f.name}: expected a boolean, got {value!r}")
                continue
            if "choices" in meta:
                if value not in meta["choices"]:
                    raise ValueError(f"FluidParams.{f.name}: {value!r} is not one of {meta['choices']}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"FluidParams.{f.name}: expected a number, got {value!r}")
            if f.type in ("int", int) and int(value) != value:
                raise ValueError(f"FluidParams.{f.name}: expected an integer, got {value!r}")
            if value != value:  # NaN
                raise ValueError(f"FluidParams.{f.name}: NaN is not allowed")
            for key, ok, op in (("gt", lambda a, b: a > b, ">"), ("ge", lambda a, b: a >= b, ">="),
                                ("lt", lambda a, b: a < b, "<"), ("le", lambda a, b: a <= b, "<=")):
                if key in meta and not ok(value, meta[key]):
                    raise ValueError(f"FluidParams.{f.name} = {value!r} [{meta['unit']}] must be "
                                     f"{op} {meta[key]}")
        if self.adiabatic_flame_temperature <= self.ignition_temperature:
            raise ValueError(f"FluidParams.adiabatic_flame_temperature = {self.adiabatic_flame_temperature} K "
                             f"must exceed ignition_temperature = {self.ignition_temperature} K")

    def schemes(self) -> dict:
        """Advection scheme per field: ``{"velocity", "temperature", "fuel", "density", "flame"}``."""
        return {"velocity": self.velocity_advection, "temperature": self.temperature_advection,
                "fuel": self.fuel_advection, "density": self.density_advection,
                "flame": self.flame_advection}
