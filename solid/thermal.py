"""The material model of a burning solid on its local grid, SI units: the device copy of a
``SolidMaterial`` (``MaterialParams``), the pyrolysis rate law, heat conduction with the boundary
exchange, and the hot region of an igniter, each kernel beside the host function that launches it.

* Pyrolysis: the front area of a cell that is not yet char [m^2] (its exposed surface plus its faces
  with fully charred neighbours), the rate there [kg/(m^2 s)] from its temperature [K] by its
  material's law (``solid/params.py`` states it), and the outer surface's regression speed [m/s]
  (char oxidation, or a char-free material's charred cells giving way).
* Conduction: finite volumes; the face between two material cells has the aperture
  ``clamp(0.5 - (phi_i + phi_j) / (2 dx), 0, 1)`` and the harmonic mean of the cells' conductivities
  [W/(m K)], each mixing wood and char by the cell's char ``c``; the heat capacity of a cell is
  ``C(c) dx^3 max(f, F_FLOOR)`` [J/K] with ``C(c) = (1 - c) rho c_p + c C_char`` (the floor keeps thin
  partial cells from setting the time step). Surface cells exchange
  ``(h + h_rad)(T_gas - T) + F h_f (T_f - T)`` per exposed area, point-implicitly, where
  ``h_rad = eps sigma (T_gas^2 + T^2)(T_gas + T)``, sigma is the Stefan-Boltzmann constant
  [W/(m^2 K^4)] and ``F h_f (T_f - T)`` the sub-grid flame (``solid/flame.py``); the heat of
  pyrolysis [J/kg] is a sink at the front cells.

Cells, volume fractions and surface cells are those of ``solid/levelset.py``.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})

from scipy.constants import sigma as STEFAN_BOLTZMANN  # noqa: E402  [W/(m^2 K^4)]

from .levelset import cell_center, is_material, volume_fraction  # noqa: E402
from .params import PYROLYSIS_LAWS, SolidMaterial  # noqa: E402

SIGMA = wp.constant(STEFAN_BOLTZMANN)  # Stefan-Boltzmann [W/(m^2 K^4)], float32 on the device
F_FLOOR = wp.constant(0.25)  # least volume fraction counted in a cell's heat capacity


@wp.struct
class MaterialParams:
    """Device copy of a ``SolidMaterial``, SI units: density [kg/m^3], specific_heat [J/(kg K)],
    conductivity [W/(m K)], temperatures [K], law (index in ``PYROLYSIS_LAWS``: 0 linear,
    1 arrhenius), linear_coefficient [kg/(m^2 s K)], arrhenius_prefactor, max_rate and
    ignition_rate_floor [kg/(m^2 s)], fuel_yield and char_fraction [kg/kg], h (the heat transfer
    coefficient) [W/(m^2 K)], emissivity [-], heat_of_pyrolysis [J/kg], char_conductivity [W/(m K)],
    heat_capacity and char_heat_capacity (per volume, of the wood and of its char) [J/(m^3 K)],
    char_oxidation_rate [kg/(m^2 s)], surface_speed (the charred surface's regression speed:
    ``SolidMaterial.max_surface_speed``) [m/s], flame_h (the sub-grid flame's heat transfer
    coefficient) [W/(m^2 K)], flame_temperature [K], flame_reach (its attachment length) [m] and flame_alpha (the gas
    diffusivity that sets how an opposed flow shortens it) [m^2/s], flame_concurrent (the longest reach a
    concurrent flow lengthens it to, at least flame_reach) [m], flame_buoyant (the sub-grid flame's buoyant
    flow speed) [m/s], flame_under (the attachment's share on
    a surface facing down) [0..1]."""

    density: float
    specific_heat: float
    conductivity: float
    pyrolysis_temperature: float
    ignition_temperature: float
    law: int
    linear_coefficient: float
    arrhenius_prefactor: float
    activation_temperature: float
    max_rate: float
    ignition_rate_floor: float
    fuel_yield: wp.float64
    char_fraction: wp.float64
    h: float
    emissivity: float
    heat_of_pyrolysis: float
    char_conductivity: float
    heat_capacity: float
    char_heat_capacity: float
    char_oxidation_rate: float
    surface_speed: float
    flame_h: float
    flame_temperature: float
    flame_reach: float
    flame_alpha: float
    flame_concurrent: float
    flame_buoyant: float
    flame_under: float


def material_params(m: SolidMaterial) -> MaterialParams:
    """The device struct of a ``SolidMaterial`` (same SI units; the law as its index in
    ``PYROLYSIS_LAWS``)."""
    s = MaterialParams()
    s.density = m.density
    s.specific_heat = m.specific_heat
    s.conductivity = m.conductivity
    s.pyrolysis_temperature = m.pyrolysis_temperature
    s.ignition_temperature = m.ignition_temperature
    s.law = PYROLYSIS_LAWS.index(m.pyrolysis_law)
    s.linear_coefficient = m.linear_coefficient
    s.arrhenius_prefactor = m.arrhenius_prefactor
    s.activation_temperature = m.activation_temperature
    s.max_rate = m.max_pyrolysis_rate
    s.ignition_rate_floor = m.ignition_rate_floor
    s.fuel_yield = wp.float64(m.fuel_yield)
    s.char_fraction = wp.float64(m.char_fraction)
    s.h = m.heat_transfer_coefficient
    s.emissivity = m.emissivity
    s.heat_of_pyrolysis = m.heat_of_pyrolysis
    s.char_conductivity = m.char_conductivity
    s.heat_capacity = m.density * m.specific_heat
    s.char_heat_capacity = m.char_heat_capacity
    s.char_oxidation_rate = m.char_oxidation_rate
    s.surface_speed = m.max_surface_speed
    s.flame_h = m.flame_heat_transfer_coefficient
    s.flame_temperature = m.flame_temperature
    s.flame_reach = m.flame_attachment_length
    s.flame_alpha = m.flame_gas_diffusivity
    s.flame_concurrent = max(m.flame_concurrent_reach, m.flame_attachment_length)
    s.flame_buoyant = m.flame_buoyant_speed
    s.flame_under = m.flame_underside_share
    return s


def material_array(materials, device) -> wp.array:
    """The (len(materials),) device array of ``MaterialParams`` that the kernels index by
    ``material_id``."""
    return wp.array([material_params(m) for m in materials], dtype=MaterialParams, device=device)


def stable_conduction_step(materials, dx: float, safety: float) -> float:
    """``safety`` times the largest explicit conduction substep [s] of cells of edge ``dx`` [m] made
    of ``materials`` or their char, ``F_FLOOR C dx^2 / (6 k)`` over the least heat capacity per volume
    C and the largest conductivity k (see ``conduct``)."""
    cap = min(min(m.density * m.specific_heat, m.char_heat_capacity) for m in materials)
    k = max(max(m.conductivity, m.char_conductivity) for m in materials)
    return safety * F_FLOOR * cap * dx ** 2 / (6.0 * k)


@wp.func
def cell_conductivity(m: MaterialParams, c: float):
    """Conductivity [W/(m K)] of a cell charred by c: (1 - c) k + c k_char."""
    return (1.0 - c) * m.conductivity + c * m.char_conductivity


@wp.func
def cell_heat_capacity(m: MaterialParams, c: float):
    """Heat capacity per volume [J/(m^3 K)] of a cell charred by c: (1 - c) rho c_p + c C_char."""
    return (1.0 - c) * m.heat_capacity + c * m.char_heat_capacity


# ------------------------------------------------------------------------------------------------
# pyrolysis
# ------------------------------------------------------------------------------------------------
@wp.func
def rate_law(m: MaterialParams, T: float):
    r = float(0.0)
    if T > m.pyrolysis_temperature:
        if m.law == 0:
            r = m.linear_coefficient * (T - m.pyrolysis_temperature)
        else:
            r = m.arrhenius_prefactor * wp.exp(-m.activation_temperature / T)
        if T >= m.ignition_temperature:
            r = wp.max(r, m.ignition_rate_floor)
        r = wp.min(r, m.max_rate)
    return r


@wp.func
def charred_face(phi: wp.array3d[float], charred: wp.array3d[float], pi: float, i: int, j: int, k: int,
                 nx: int, ny: int, nz: int, dx: float):
    # area [m^2] of the face towards (i, j, k) if that cell is fully charred material, else 0
    if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz:
        return 0.0
    pj = phi[i, j, k]
    if not is_material(pj, dx) or charred[i, j, k] < 1.0:
        return 0.0
    return wp.clamp(0.5 - 0.5 * (pi + pj) / dx, 0.0, 1.0) * dx * dx


@wp.kernel
def pyrolysis(temperature: wp.array3d[float], phi: wp.array3d[float], area: wp.array3d[float],
              charred: wp.array3d[float], material_id: wp.array3d[wp.int32], materials: wp.array[MaterialParams],
              dx: float, nx: int, ny: int, nz: int, rate: wp.array3d[float], front_area: wp.array3d[float],
              speed: wp.array3d[float], any_burning: wp.array[wp.int32]):
    """Per cell: the pyrolysis front area [m^2] (a cell that is not yet char: its exposed surface
    plus its faces with fully charred neighbours, combined as the components of an area vector), the pyrolysis rate there [kg/(m^2 s)] (0 where
    the front area is 0), and the outer surface's regression speed [m/s] (a fully charred surface
    cell: char oxidation at or above the ignition temperature, or the char-free material's give-way
    speed). any_burning[0] (zeroed before) becomes 1 where some surface regresses."""
    i, j, k = wp.tid()
    r = float(0.0)
    s = float(0.0)
    af = float(0.0)
    p = phi[i, j, k]
    if is_material(p, dx):
        m = materials[material_id[i, j, k]]
        T = temperature[i, j, k]
        if charred[i, j, k] < 1.0:
            # the front's area: the exposed surface and, per axis, the faces shared with charred
            # neighbours, combined as the components of the front's area vector (a plane front
            # crossing the cells obliquely is counted right on average, an edge cell is not
            # consumed twice as fast as a face cell)
            cx = charred_face(phi, charred, p, i - 1, j, k, nx, ny, nz, dx) + charred_face(phi, charred, p, i + 1, j, k, nx, ny, nz, dx)
            cy = charred_face(phi, charred, p, i, j - 1, k, nx, ny, nz, dx) + charred_face(phi, charred, p, i, j + 1, k, nx, ny, nz, dx)
            cz = charred_face(phi, charred, p, i, j, k - 1, nx, ny, nz, dx) + charred_face(phi, charred, p, i, j, k + 1, nx, ny, nz, dx)
            a = area[i, j, k]
            af = wp.sqrt(a * a + cx * cx + cy * cy + cz * cz)
            if af > 0.0:
                r = rate_law(m, T)
        elif area[i, j, k] > 0.0:
            if m.char_fraction <= wp.float64(0.0) or T >= m.ignition_temperature:
                s = m.surface_speed
            if s > 0.0 and any_burning[0] == 0:
                wp.atomic_max(any_burning, 0, wp.int32(1))
    rate[i, j, k] = r
    front_area[i, j, k] = af
    speed[i, j, k] = s


def pyrolysis_rates(temperature, phi, area, charred, material_id, materials, dx: float, rate, front_area, speed,
                    any_burning, device) -> None:
    """Pyrolysis ``rate`` [kg/(m^2 s)] over each cell's ``front_area`` [m^2] from ``temperature`` [K],
    and the outer surface's regression ``speed`` [m/s]; ``any_burning`` (a (1,) int32 flag) is zeroed
    first and becomes 1 where some surface regresses. Launches only."""
    nx, ny, nz = temperature.shape
    any_burning.zero_()
    wp.launch(pyrolysis, temperature.shape, [temperature, phi, area, charred, material_id, materials, dx, nx, ny, nz,
                                             rate, front_area, speed, any_burning], device=device)


# ------------------------------------------------------------------------------------------------
# conduction
# ------------------------------------------------------------------------------------------------
@wp.func
def conductance(phi: wp.array3d[float], charred: wp.array3d[float], material_id: wp.array3d[wp.int32],
                materials: wp.array[MaterialParams], pi: float, ki: float, i: int, j: int, k: int, nx: int, ny: int,
                nz: int, dx: float):
    # k_face * aperture * dx (face area dx^2 over the centre distance dx) [W/K]
    if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz:
        return 0.0
    pj = phi[i, j, k]
    if not is_material(pj, dx):
        return 0.0
    kj = cell_conductivity(materials[material_id[i, j, k]], charred[i, j, k])
    aperture = wp.clamp(0.5 - 0.5 * (pi + pj) / dx, 0.0, 1.0)
    return 2.0 * ki * kj / (ki + kj) * aperture * dx


@wp.kernel
def conduct(t_in: wp.array3d[float], t_out: wp.array3d[float], phi: wp.array3d[float], area: wp.array3d[float],
            exposure: wp.array3d[float], gas_temperature: wp.array3d[float], flame_cover: wp.array3d[float],
            rate: wp.array3d[float], front_area: wp.array3d[float], charred: wp.array3d[float],
            material_id: wp.array3d[wp.int32], materials: wp.array[MaterialParams], dx: float, dt: float,
            nx: int, ny: int, nz: int):
    """One conduction substep: explicit face fluxes, point-implicit boundary exchange
    (1 - F)(h + h_rad)(T_gas - T) + F h_f (T_f - T) with h_rad = eps sigma (T_gas^2 + T^2)(T_gas + T) and F the
    sub-grid flame's cover, and the heat of pyrolysis as a sink over the front area. With
    dt <= F_FLOOR C dx^2 / (6 k) every new temperature is a convex combination of old temperatures, the
    gas and the flame temperature (maximum principle)."""
    i, j, k = wp.tid()
    T = t_in[i, j, k]
    p = phi[i, j, k]
    if not is_material(p, dx):
        t_out[i, j, k] = T
        return
    m = materials[material_id[i, j, k]]
    c = charred[i, j, k]
    f = volume_fraction(p, dx)
    cap = cell_heat_capacity(m, c) * dx * dx * dx * wp.max(f, F_FLOOR) / dt  # [W/K]
    ki = cell_conductivity(m, c)
    g0 = conductance(phi, charred, material_id, materials, p, ki, i - 1, j, k, nx, ny, nz, dx)
    g1 = conductance(phi, charred, material_id, materials, p, ki, i + 1, j, k, nx, ny, nz, dx)
    g2 = conductance(phi, charred, material_id, materials, p, ki, i, j - 1, k, nx, ny, nz, dx)
    g3 = conductance(phi, charred, material_id, materials, p, ki, i, j + 1, k, nx, ny, nz, dx)
    g4 = conductance(phi, charred, material_id, materials, p, ki, i, j, k - 1, nx, ny, nz, dx)
    g5 = conductance(phi, charred, material_id, materials, p, ki, i, j, k + 1, nx, ny, nz, dx)
    flux = float(0.0)
    if g0 > 0.0:
        flux += g0 * (t_in[i - 1, j, k] - T)
    if g1 > 0.0:
        flux += g1 * (t_in[i + 1, j, k] - T)
    if g2 > 0.0:
        flux += g2 * (t_in[i, j - 1, k] - T)
    if g3 > 0.0:
        flux += g3 * (t_in[i, j + 1, k] - T)
    if g4 > 0.0:
        flux += g4 * (t_in[i, j, k - 1] - T)
    if g5 > 0.0:
        flux += g5 * (t_in[i, j, k + 1] - T)
    num = cap * T + flux
    den = cap
    a = area[i, j, k] * exposure[i, j, k]
    if a > 0.0:
        # the sub-grid flame's cover F partitions the surface: the covered share exchanges with the
        # flame standing on it, the rest with the resolved gas next to it
        fc = wp.clamp(flame_cover[i, j, k], 0.0, 1.0)
        tg = gas_temperature[i, j, k]
        hr = m.emissivity * SIGMA * (tg * tg + T * T) * (tg + T)
        H = (m.h + hr) * a * (1.0 - fc)
        num += H * tg
        den += H
        Hf = m.flame_h * fc * a
        num += Hf * m.flame_temperature
        den += Hf
    sink = rate[i, j, k] * front_area[i, j, k] * m.heat_of_pyrolysis
    tn = (num - sink) / den
    if sink > 0.0:
        # the sink uses the rate of the step's start: never let it cool below the pyrolysis onset
        tn = wp.max(tn, wp.min(T, m.pyrolysis_temperature))
    t_out[i, j, k] = tn


def conduct_heat(temperature, tmp, phi, area, exposure, gas_temperature, flame_cover, rate, front_area, charred,
                 material_id, materials, dx: float, dt_sub: float, substeps: int, device) -> None:
    """``substeps`` explicit conduction substeps of ``dt_sub`` [s] on ``temperature`` [K] in place
    (ping-pong through the scratch array ``tmp``), with the boundary exchange from
    ``gas_temperature`` [K] and the sub-grid flame of cover ``flame_cover`` [0..1] over
    ``area * exposure`` [m^2], and the heat of pyrolysis of ``rate`` [kg/(m^2 s)] over ``front_area``
    [m^2] as a sink; conductivity and heat capacity mix wood and char by ``char``. Launches only."""
    nx, ny, nz = temperature.shape
    src, dst = temperature, tmp
    for _ in range(substeps):
        wp.launch(conduct, temperature.shape, [src, dst, phi, area, exposure, gas_temperature, flame_cover, rate,
                                               front_area, charred, material_id, materials, dx, dt_sub, nx, ny, nz],
                  device=device)
        src, dst = dst, src
    if src is not temperature:
        wp.copy(temperature, src)


# ------------------------------------------------------------------------------------------------
# ignition
# ------------------------------------------------------------------------------------------------
@wp.kernel
def hot_region(temperature: wp.array3d[float], phi: wp.array3d[float], origin: wp.vec3, dx: float,
               lo: wp.vec3, hi: wp.vec3, value: float):
    """Raises the temperature of material cells whose centre lies in the local box [lo, hi] to at
    least ``value`` [K]."""
    i, j, k = wp.tid()
    if not is_material(phi[i, j, k], dx):
        return
    x = cell_center(origin, dx, i, j, k)
    if x[0] >= lo[0] and x[1] >= lo[1] and x[2] >= lo[2] and x[0] <= hi[0] and x[1] <= hi[1] and x[2] <= hi[2]:
        temperature[i, j, k] = wp.max(temperature[i, j, k], value)


def apply_hot_region(temperature, phi, origin, dx: float, lo, hi, value: float, device) -> None:
    """Raises ``temperature`` [K] of the material cells whose centre lies in the local box [lo, hi]
    [m] to at least ``value`` [K]; ``origin`` [m] is the grid's lower corner."""
    wp.launch(hot_region, temperature.shape, [temperature, phi, wp.vec3(*[float(v) for v in origin]), dx,
                                              wp.vec3(*[float(v) for v in lo]), wp.vec3(*[float(v) for v in hi]),
                                              float(value)], device=device)
