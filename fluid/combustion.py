"""Combustion, cooling and the fuel's books: the kernels of the fluid's combustion stage.

``release_solid_fuel`` moves fuel splatted into solid cells out to the gas; ``fuel_budget`` /
``fuel_sum`` / ``fuel_correction`` make the optional global conservative correction of the
advected fuel; ``react_and_cool`` burns fuel above the ignition temperature (heat release,
smoke, flame, the expansion source S [1/s]) and applies cooling and dissipation (see
``fluid.params.FluidParams`` for the laws and units); ``hot_region`` is the igniter's heat source.
``FluidSolver.step`` launches them (one launch each).
"""
from __future__ import annotations

import warp as wp
from fluid.sampling import axis_unit, decode
from fluid.reduce import block_sum, grid_stride

wp.set_module_options({"enable_backward": False})


@wp.kernel
def release_solid_fuel(fuel: wp.array3d(dtype=float), solid: wp.array3d(dtype=float)):
    """Fuel found in a solid cell (pyrolysis splatted onto the surface) moves, mass-conserving,
    to the cell's fluid face neighbours in equal shares; without fluid neighbours it stays."""
    tid = wp.tid()
    nx = fuel.shape[0]
    ny = fuel.shape[1]
    nz = fuel.shape[2]
    c = decode(tid, ny, nz)
    i = c[0]
    j = c[1]
    k = c[2]
    if solid[i, j, k] <= 0.5:
        return
    m = fuel[i, j, k]
    if m == 0.0:
        return
    count = int(0)
    for n in range(6):
        d = axis_unit(n // 2)
        if n % 2 == 0:
            d = -d
        q = c + d
        if q[0] >= 0 and q[0] < nx and q[1] >= 0 and q[1] < ny and q[2] >= 0 and q[2] < nz:
            if solid[q[0], q[1], q[2]] <= 0.5:
                count += 1
    if count == 0:
        return
    share = m / float(count)
    for n in range(6):
        d = axis_unit(n // 2)
        if n % 2 == 0:
            d = -d
        q = c + d
        if q[0] >= 0 and q[0] < nx and q[1] >= 0 and q[1] < ny and q[2] >= 0 and q[2] < nz:
            if solid[q[0], q[1], q[2]] <= 0.5:
                wp.atomic_add(fuel, q[0], q[1], q[2], share)
    fuel[i, j, k] = 0.0


@wp.kernel
def fuel_budget(fuel: wp.array3d(dtype=float), solid: wp.array3d(dtype=float),
                u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float),
                open_lo: wp.vec3i, open_hi: wp.vec3i, cell_volume: float, face_dt: float,
                acc: wp.array(dtype=wp.float64), n: int, blocks: int):
    """Before advection: acc[0] += fuel mass of the fluid cells [kg]; acc[1] += fuel that the
    outflow through open domain faces carries away in this substep [kg] (upwind estimate;
    ``face_dt = dx^2 * dt``). Inflow through open faces is ambient air without fuel. A reduction
    (``launch_reduce``)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    nx = fuel.shape[0]
    ny = fuel.shape[1]
    nz = fuel.shape[2]
    mass = wp.float64(0.0)
    gone = wp.float64(0.0)
    for tid in range(gs[0], n, gs[1]):
        c = decode(tid, ny, nz)
        i = c[0]
        j = c[1]
        k = c[2]
        f = fuel[i, j, k]
        if f == 0.0 or solid[i, j, k] > 0.5:
            continue
        mass += wp.float64(f * cell_volume)
        out = float(0.0)
        if i == 0 and open_lo[0] == 1:
            out += wp.max(-u[0, j, k], 0.0)
        if i == nx - 1 and open_hi[0] == 1:
            out += wp.max(u[nx, j, k], 0.0)
        if j == 0 and open_lo[1] == 1:
            out += wp.max(-v[i, 0, k], 0.0)
        if j == ny - 1 and open_hi[1] == 1:
            out += wp.max(v[i, ny, k], 0.0)
        if k == 0 and open_lo[2] == 1:
            out += wp.max(-w[i, j, 0], 0.0)
        if k == nz - 1 and open_hi[2] == 1:
            out += wp.max(w[i, j, nz], 0.0)
        gone += wp.float64(f * out * face_dt)
    block_sum(acc, 0, mass)
    block_sum(acc, 1, gone)


@wp.kernel
def fuel_sum(fuel: wp.array3d(dtype=float), solid: wp.array3d(dtype=float), cell_volume: float,
             acc: wp.array(dtype=wp.float64), slot: int, n: int, blocks: int):
    """acc[slot] += fuel mass of the fluid cells [kg]. A reduction (``launch_reduce``)."""
    blk, lane = wp.tid()
    gs = grid_stride(blk, lane, blocks)
    mass = wp.float64(0.0)
    for tid in range(gs[0], n, gs[1]):
        c = decode(tid, fuel.shape[1], fuel.shape[2])
        if solid[c[0], c[1], c[2]] <= 0.5:
            mass += wp.float64(fuel[c[0], c[1], c[2]] * cell_volume)
    block_sum(acc, slot, mass)


@wp.func
def fuel_correction(acc: wp.array(dtype=wp.float64)) -> float:
    """Scale of the advected fuel that restores (mass before) - (outflow); 1 without fuel.
    Bounded to [0.5, 2] so that a degenerate case (nearly all fuel leaving) cannot blow up."""
    after = acc[2]
    if after <= wp.float64(1.0e-30):
        return 1.0
    target = wp.max(acc[0] - acc[1], wp.float64(0.0))
    return wp.clamp(float(target / after), 0.5, 2.0)


@wp.kernel
def react_and_cool(t_in: wp.array3d(dtype=float), f_in: wp.array3d(dtype=float),
                   d_in: wp.array3d(dtype=float), l_in: wp.array3d(dtype=float),
                   t_out: wp.array3d(dtype=float), f_out: wp.array3d(dtype=float),
                   d_out: wp.array3d(dtype=float), l_out: wp.array3d(dtype=float),
                   source: wp.array3d(dtype=float), solid: wp.array3d(dtype=float),
                   acc: wp.array(dtype=wp.float64), conserve: int, dt: float, t_amb: float,
                   t_ign: float, t_ad: float, burn_rate: float, heat_per_fuel: float,
                   smoke_yield: float, flame_rate_inv: float, expansion: float,
                   smoke_decay: float, flame_decay: float, cooling_rate: float, rad_coeff: float):
    """Combustion, smoke and flame production, expansion source, then cooling.

    ``heat_per_fuel`` = heat_of_combustion / (air_density * specific_heat) [K m^3/kg];
    ``rad_coeff`` = 4 kappa sigma / (air_density * specific_heat) [1/(K^3 s)];
    ``flame_rate_inv`` = 1 / flame_reference_rate [(m^3 s)/kg]. ``source`` receives the
    divergence source S = expansion * (dT_comb/dt) / T [1/s].
    """
    tid = wp.tid()
    c = decode(tid, t_in.shape[1], t_in.shape[2])
    i = c[0]
    j = c[1]
    k = c[2]
    # every load issued before the solid test (see apply_face_force); a solid cell keeps its
    # temperature and fuel and has no smoke, flame or source
    in_solid = solid[i, j, k] > 0.5
    t0 = t_in[i, j, k]
    f0 = f_in[i, j, k]
    d0 = d_in[i, j, k]
    l0 = l_in[i, j, k]
    temp = t0
    fuel = f0
    if conserve == 1:
        fuel = fuel * fuel_correction(acc)
    burnt = float(0.0)
    if temp > t_ign and fuel > 0.0 and burn_rate > 0.0:
        burnt = fuel * (1.0 - wp.exp(-burn_rate * dt))
        if heat_per_fuel > 0.0:
            # oxygen-limited: the reaction cannot heat the cell above the adiabatic flame temperature
            burnt = wp.min(burnt, wp.max(t_ad - temp, 0.0) / heat_per_fuel)
    rise = burnt * heat_per_fuel
    s = float(0.0)
    if rise > 0.0:
        s = expansion * rise / (dt * (temp + 0.5 * rise))
    temp = temp + rise
    fuel = fuel - burnt
    smoke = d0 * wp.exp(-smoke_decay * dt) + smoke_yield * burnt
    flame = wp.max(l0 * wp.exp(-flame_decay * dt), wp.min(burnt * flame_rate_inv / dt, 1.0))
    # Newtonian cooling, exact for the linear law
    temp = t_amb + (temp - t_amb) * wp.exp(-cooling_rate * dt)
    # optically thin radiation, linearised implicit step (stable for any dt), never below ambient
    if rad_coeff > 0.0 and temp > t_amb:
        t3 = temp * temp * temp
        r = rad_coeff * (t3 * temp - t_amb * t_amb * t_amb * t_amb)
        temp = wp.max(t_amb, temp - dt * r / (1.0 + dt * 4.0 * rad_coeff * t3))
    t_out[i, j, k] = wp.where(in_solid, t0, temp)
    f_out[i, j, k] = wp.where(in_solid, f0, wp.max(fuel, 0.0))
    d_out[i, j, k] = wp.where(in_solid, 0.0, smoke)
    l_out[i, j, k] = wp.where(in_solid, 0.0, flame)
    source[i, j, k] = wp.where(in_solid, 0.0, s)


@wp.kernel
def hot_region(temperature: wp.array3d(dtype=float), lo: wp.vec3, hi: wp.vec3, t_hot: float):
    """Raise the temperature to at least ``t_hot`` in cells whose centre lies in the box [lo, hi]
    (cell-index coordinates), or that contain the box centre (a box smaller than a cell)."""
    tid = wp.tid()
    c = decode(tid, temperature.shape[1], temperature.shape[2])
    p = wp.vec3(float(c[0]) + 0.5, float(c[1]) + 0.5, float(c[2]) + 0.5)
    inside = p[0] >= lo[0] and p[0] <= hi[0] and p[1] >= lo[1] and p[1] <= hi[1] and p[2] >= lo[2] and p[2] <= hi[2]
    m = 0.5 * (lo + hi)
    contains = (m[0] >= float(c[0]) and m[0] < float(c[0] + 1) and m[1] >= float(c[1])
                and m[1] < float(c[1] + 1) and m[2] >= float(c[2]) and m[2] < float(c[2] + 1))
    if inside or contains:
        temperature[c[0], c[1], c[2]] = wp.max(temperature[c[0], c[1], c[2]], t_hot)
