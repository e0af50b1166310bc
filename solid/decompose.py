"""Decomposition: the connected parts of a solid's material, and the release of the parts too light
to stand on their own.

A burning solid can come apart: a sheet burns through, a match's head burns loose. Once per frame
``find_parts`` labels the material cells (those with mass) by their 6-connected part, on the device
(min-label propagation with pointer jumping, a change flag read once per sweep, at most the grid's
cell count sweeps), and sums each part's mass. ``release_cells`` then gives up the whole remaining
mass of the cells of the parts it is told to release: their burnable share ``fuel_yield`` of it as
fuel gas (booked in ``fuel_released``, which the coupling injects into the gas), the rest as residue
(``residue``, which the coupling adds to the gas's smoke), all booked as lost
(``mass_lost_cell_total``), so ``mass + mass_lost_total == mass_initial`` and
``fuel_released_total == sum(fuel_yield * burnable lost)`` still hold to round-off; their phi is
set outside the surface (``remove_parts``) and the level set reinitialised. Units SI.
"""
from __future__ import annotations

import numpy as np
import warp as wp

from .regression import book, burnable_share
from .thermal import MaterialParams

wp.set_module_options({"enable_backward": False})


@wp.kernel
def label_init(mass: wp.array3d(dtype=wp.float64), labels: wp.array3d(dtype=wp.int32)):
    i, j, k = wp.tid()
    sy = mass.shape[1]
    sz = mass.shape[2]
    if mass[i, j, k] > wp.float64(0.0):
        labels[i, j, k] = (i * sy + j) * sz + k
    else:
        labels[i, j, k] = -1


@wp.func
def label_at(labels: wp.array3d(dtype=wp.int32), c: int):
    sy = labels.shape[1]
    sz = labels.shape[2]
    return labels[c // (sy * sz), (c // sz) % sy, c % sz]


@wp.kernel
def label_sweep(labels: wp.array3d(dtype=wp.int32), changed: wp.array(dtype=wp.int32)):
    """Each material cell takes the smallest label among itself, its 6 material neighbours and the
    cell its label names (pointer jumping). Labels only decrease and always name a cell of the same
    part, so the sweeps converge to one label per part: its smallest cell index."""
    i, j, k = wp.tid()
    own = labels[i, j, k]
    if own < 0:
        return
    sx = labels.shape[0]
    sy = labels.shape[1]
    sz = labels.shape[2]
    m = own
    if i > 0:
        n = labels[i - 1, j, k]
        if n >= 0:
            m = wp.min(m, n)
    if i < sx - 1:
        n = labels[i + 1, j, k]
        if n >= 0:
            m = wp.min(m, n)
    if j > 0:
        n = labels[i, j - 1, k]
        if n >= 0:
            m = wp.min(m, n)
    if j < sy - 1:
        n = labels[i, j + 1, k]
        if n >= 0:
            m = wp.min(m, n)
    if k > 0:
        n = labels[i, j, k - 1]
        if n >= 0:
            m = wp.min(m, n)
    if k < sz - 1:
        n = labels[i, j, k + 1]
        if n >= 0:
            m = wp.min(m, n)
    m = wp.min(m, label_at(labels, m))
    if m < own:
        labels[i, j, k] = m
        changed[0] = 1


@wp.kernel
def part_mass(labels: wp.array3d(dtype=wp.int32), mass: wp.array3d(dtype=wp.float64),
              out: wp.array(dtype=wp.float64)):
    i, j, k = wp.tid()
    lab = labels[i, j, k]
    if lab >= 0:
        wp.atomic_add(out, lab, mass[i, j, k])


@wp.kernel
def release_cells(labels: wp.array3d(dtype=wp.int32), release: wp.array(dtype=wp.int32),
                  mass: wp.array3d(dtype=wp.float64), charred: wp.array3d(dtype=float),
                  material_id: wp.array3d(dtype=wp.int32), materials: wp.array(dtype=MaterialParams),
                  lost_total: wp.array3d(dtype=wp.float64), fuel_total: wp.array3d(dtype=wp.float64),
                  mass_lost: wp.array3d(dtype=float), fuel_released: wp.array3d(dtype=float),
                  residue: wp.array3d(dtype=float)):
    """The cells of the released parts give up all their mass (booked as lost: fuel_yield of the
    burnable share as fuel gas, the rest as ``residue`` [kg]); ``remove_cells`` then takes them out
    of the level set."""
    i, j, k = wp.tid()
    lab = labels[i, j, k]
    if lab < 0:
        return
    if release[lab] == 0:
        return
    mc = mass[i, j, k]
    m = materials[material_id[i, j, k]]
    fuel = m.fuel_yield * burnable_share(charred[i, j, k], m.char_fraction) * mc
    book(mass, lost_total, fuel_total, mass_lost, fuel_released, i, j, k, mc, mc, fuel)
    residue[i, j, k] = float(mc - fuel)
    charred[i, j, k] = 1.0


@wp.kernel
def remove_cells(labels: wp.array3d(dtype=wp.int32), release: wp.array(dtype=wp.int32),
                 phi: wp.array3d(dtype=float), outside: float):
    i, j, k = wp.tid()
    lab = labels[i, j, k]
    if lab >= 0:
        if release[lab] != 0:
            phi[i, j, k] = wp.max(phi[i, j, k], outside)


class Parts:
    """The parts ``find_parts`` found: ``labels`` (device, int32 (nx, ny, nz): the part's smallest
    cell index, -1 off the material) and ``masses`` (host: part label -> mass [kg], heaviest first)."""

    def __init__(self, labels, masses: dict):
        self.labels = labels
        self.masses = masses

    @property
    def count(self) -> int:
        return len(self.masses)


def find_parts(body) -> Parts:
    """Label ``body``'s material cells by connected part (device sweeps; one flag read per sweep)
    and sum each part's mass (one host read of the per-label sums). Once per frame, not in a substep."""
    dev = body.device
    shape = body.shape
    labels = wp.empty(shape, dtype=wp.int32, device=dev)
    changed = wp.zeros(1, dtype=wp.int32, device=dev)
    wp.launch(label_init, shape, [body.mass, labels], device=dev)
    for _ in range(int(np.prod(shape)) + 1):
        changed.zero_()
        wp.launch(label_sweep, shape, [labels, changed], device=dev)
        if int(changed.numpy()[0]) == 0:
            break
    sums = wp.zeros(int(np.prod(shape)), dtype=wp.float64, device=dev)
    wp.launch(part_mass, shape, [labels, body.mass, sums], device=dev)
    s = sums.numpy()
    roots = np.nonzero(s > 0.0)[0]
    order = roots[np.argsort(-s[roots], kind="stable")]
    return Parts(labels, {int(r): float(s[r]) for r in order})


def release_parts(body, parts: Parts, release_labels, residue):
    """Release the parts ``release_labels`` of ``parts`` (labels from ``find_parts``) from ``body``:
    their mass goes to the books as lost, ``fuel_released`` and ``residue`` [kg] (zeroed first) say
    how much fuel gas and residue each cell gave up (the caller puts them into the gas, while phi
    still places them), then ``remove_parts`` takes the cells out. Returns the device flags."""
    dev = body.device
    flags = np.zeros(int(np.prod(body.shape)), dtype=np.int32)
    flags[np.asarray(list(release_labels), dtype=np.int64)] = 1
    st = body.state
    st.mass_lost.zero_()
    st.fuel_released.zero_()
    residue.zero_()
    flags_dev = wp.array(flags, dtype=wp.int32, device=dev)
    wp.launch(release_cells, body.shape,
              [parts.labels, flags_dev, st.mass, st.char, st.material_id,
               body._materials, st.mass_lost_cell_total, st.fuel_released_cell_total, st.mass_lost,
               st.fuel_released, residue], device=dev)
    return flags_dev


def remove_parts(body, parts: Parts, flags) -> None:
    """The released cells leave the level set (phi above half a cell: no volume), then phi is
    reinitialised to a signed distance."""
    wp.launch(remove_cells, body.shape, [parts.labels, flags, body.state.phi, float(body.dx)], device=body.device)
    body.reinitialize()


@wp.kernel
def keep_cells(labels: wp.array3d(dtype=wp.int32), part: int, inside: int, phi: wp.array3d(dtype=float),
               mass: wp.array3d(dtype=wp.float64), mass_initial: wp.array3d(dtype=wp.float64),
               lost_total: wp.array3d(dtype=wp.float64), fuel_total: wp.array3d(dtype=wp.float64),
               outside: float):
    """Splitting a part off: with ``inside`` 1 a cell keeps its material and books only if it belongs
    to ``part`` (the piece's copy), with ``inside`` 0 only if it does not (what stays behind). A cell
    that gives them up holds nothing: no mass, no books, phi outside. Burnt-out cells (label -1) stay
    behind with their books."""
    i, j, k = wp.tid()
    mine = int(0)
    if labels[i, j, k] == part:
        mine = 1
    if mine == inside:
        return
    if inside == 0 or labels[i, j, k] >= 0 or mass_initial[i, j, k] > wp.float64(0.0):
        mass[i, j, k] = wp.float64(0.0)
        mass_initial[i, j, k] = wp.float64(0.0)
        lost_total[i, j, k] = wp.float64(0.0)
        fuel_total[i, j, k] = wp.float64(0.0)
        phi[i, j, k] = wp.max(phi[i, j, k], outside)


def split_body(body, parts: Parts, part: int, make_body):
    """A new body holding part ``part`` of ``body`` (labels from ``find_parts``), which gives it up.

    ``make_body()`` builds an empty body of the same parameters (same grid); it takes a copy of every
    state array of ``body``, then each of the two keeps only its own cells (``keep_cells``; the
    per-cell books travel with their cells, so both bodies' books stay closed), and both are
    reinitialised. Returns the new body."""
    import dataclasses

    from .state import SolidState

    piece = make_body()
    if tuple(piece.shape) != tuple(body.shape) or not np.allclose(piece.origin, body.origin):
        raise ValueError("split_body: the piece's grid differs from its parent's")
    for f in dataclasses.fields(SolidState):
        a = getattr(body.state, f.name)
        if isinstance(a, wp.array):
            wp.copy(getattr(piece.state, f.name), a)
        else:
            setattr(piece.state, f.name, a)
    for b, inside in ((piece, 1), (body, 0)):
        st = b.state
        wp.launch(keep_cells, b.shape, [parts.labels, int(part), inside, st.phi, st.mass, st.mass_initial,
                                        st.mass_lost_cell_total, st.fuel_released_cell_total, float(b.dx)],
                  device=b.device)
        b.reinitialize()
        b.mass_initial_total = float(np.sum(st.mass_initial.numpy(), dtype=np.float64))
    return piece
