"""The coordinator of the two worlds: one ``Coupler`` owns, per solid, its FFD proxy and rigid
pose, and runs the exchange of every substep, in this order (docs/architecture.md, "One substep"):

1. solid -> fluid geometry (``pre_fluid``): occupancy and boundary velocity of the fluid cells
   that the deformed solid covers, from phi at their inverse-mapped local position;
   (2. the fluid step runs between ``pre_fluid`` and ``post_fluid``)
3. fluid -> solid heat: the gas temperature at the forward-mapped surface of each local
   near-surface cell becomes the solid's ``gas_temperature``, each gas cell's excess heat shared
   over the surface beneath it by where the sub-grid flame stands (``coupling.subgrid``; stage "heat");
4. the solid step (stage "solid");
5. pyrolysis -> fuel: the mass each local cell lost, times the yield, added to the fluid's fuel
   in the gas cell at its forward-mapped world position, and
6. the FFD update: surface values mapped onto the proxy faces, the proxy deformed (stage
   "fuel_ffd").

The fluid is seen only through its ``FluidPort`` (``fluid.state``).
Neither the fluid nor the solid knows about the other, or that the solid is deformed (paper 6).
All of it is Warp kernels with no host reads; statistics are read once per frame.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import warp as wp

from fluid.state import FluidPort
from solid.pose import DevicePose, Pose

from . import kernels as K
from . import subgrid
from . import world_fields
from .ffd import FFDProxy
from .state import CoupledSolidState, CouplerState


LEVEL_SET_HALF_WIDTH = 3
"""Voxels of a solid's world level set on each side of its surface (``Coupler.world_level_set``)."""


class CoupledSolid:
    """One solid as the coupler sees it: the body (local space), its proxy, its pose.

    Attributes:
        body: the solid (``solid.SolidBody``), simulated in its rest space only.
        proxy: ``coupling.ffd.FFDProxy`` around the body's local bounds.
        pose: ``solid.Pose`` placing the deformed-local frame in the world.
        pose_R: (1,) mat33 device array: rotation, local -> world.
        pose_v: (3,) vec3 device array: translation [m], linear velocity [m/s], angular velocity [rad/s].
        vertex_velocity: (V,) vec3: lattice vertex velocity [m/s] in the deformed-local frame.
        world_phi: (nx, ny, nz) float: the solid's level set on the fluid grid [m], clipped to 3
            fluid cells (the geometry pass writes it; the VDB's level set is ``world_level_set``).
        fuel_injected: (1,) float64: fuel mass injected into the fluid so far [kg].
    """

    def __init__(self, name, body, config, port, device):
        self.name = name
        self.body = body
        ffd = config.ffd
        pose_kind = config.pose.kind
        if pose_kind == "held" and ffd.anchor == "none":
            # a hand holds the stick: its held end stays where it is (fig. 5)
            import dataclasses

            ffd = dataclasses.replace(ffd, anchor=config.pose.held_end)
        self.ffd = ffd
        lo, hi = body.local_bounds()
        self.proxy = FFDProxy(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float), ffd, device=device)
        self.pose = Pose.from_spec(config.pose)
        self.device_pose = DevicePose(self.pose, device)
        """The pose's device copies (``solid.pose.DevicePose``)."""
        # per material id (0: the body's material, 1: a match head's)
        self.ignition_temperature = wp.array([body.material.ignition_temperature,
                                              body.head_material.ignition_temperature], dtype=float, device=device)
        shape = tuple(int(n) for n in body.shape)
        #: coupling scratch on the solid's grid, rewritten every substep before it is read: the world
        #: point [m] where each near-surface cell reads the gas, the sub-grid flame's attachment and
        #: the sub-grid gas weight of each surface cell (``coupling.subgrid``)
        self.gas_point = wp.zeros(shape, dtype=wp.vec3, device=device)
        self.attachment = wp.zeros(shape, dtype=float, device=device)
        self.gas_weight = wp.zeros(shape, dtype=float, device=device)
        self.volatile_heating_time = wp.array([body.material.volatile_heating_time,
                                               body.head_material.volatile_heating_time], dtype=float, device=device)
        lat = self.proxy.lattice
        n = lat.vertex_count
        self.pose_R = self.device_pose.R
        self.pose_v = self.device_pose.v
        self.vertex_velocity = wp.zeros(n, dtype=wp.vec3, device=device)
        self.previous_vertices = wp.clone(lat.deformed)
        self.world_phi = wp.zeros(port.grid.shape, dtype=float, device=device)
        self.fuel_injected = wp.zeros(1, dtype=wp.float64, device=device)
        self.aabb = wp.zeros(2, dtype=wp.vec3, device=device)
        self.outside = wp.zeros(1, dtype=wp.int32, device=device)
        """Lattice vertices outside the fluid domain, counted by ``Coupler.stats`` (int32, (1,))."""
        self.parts = 1
        """Connected parts of the solid's material at the last ``Coupler.decompose``."""
        self.residue = None
        """Scratch of ``Coupler.decompose``: the residue [kg] each released cell gives the smoke."""
        self.residue_released = wp.zeros(1, dtype=wp.float64, device=device)
        """Residue of released parts put into the gas's smoke so far [kg], float64 (1,)."""
        self.rest_lattice_world = None
        self.set_pose(0.0)
        self.frame_pose = self.pose.at(0.0)
        """(R, t) of the pose at the start of the current frame (a free pose's host copy: igniters
        take the world into its local frame with it)."""
        self.rest_lattice_world = self.lattice_world()
        self.state = CoupledSolidState(deformed=lat.deformed, previous_vertices=self.previous_vertices,
                                       vertex_velocity=self.vertex_velocity, fuel_injected=self.fuel_injected,
                                       residue_released=self.residue_released,
                                       deformer=self.proxy.deformer.state_arrays())
        """What a checkpoint saves of this solid's coupling (``coupling.state.CoupledSolidState``)."""

    def set_pose(self, t: float) -> None:
        """Upload the pose at time t (host -> device copies only; no host read)."""
        self.device_pose.upload(t)

    def refresh_frame_pose(self) -> None:
        """``frame_pose`` from the device pose (a host read, once per frame)."""
        self.frame_pose = (self.pose_R.numpy()[0].astype(float), self.pose_v.numpy()[0].astype(float))

    def lattice_world(self) -> np.ndarray:
        """(V, 3) lattice vertices in world space [m] (host read)."""
        return self.device_pose.world(self.proxy.lattice.deformed.numpy())


class Coupler:
    """Couples the fluid, seen only through its ``port`` (``fluid.FluidPort``: the arrays coupling
    reads and writes), with ``bodies`` (name -> ``solid.SolidBody``).

    Args:
        port: the fluid's ``FluidPort`` (``FluidSolver.port``).
        bodies: solid name -> body.
        configs: solid name -> its scene configuration (``pose``, ``ffd``).
        device: Warp device.
    """

    def __init__(self, port: FluidPort, bodies: dict, configs: dict, device, rigid=None):
        if not isinstance(port, FluidPort):
            raise ValueError(f"Coupler.port must be a fluid.FluidPort (FluidSolver.port), got {type(port).__name__}")
        self.port = port
        self.device = device
        self.solids = {name: CoupledSolid(name, bodies[name], configs[name], port, device) for name in bodies}
        self.configs = dict(configs)
        """name -> the solid's configuration (``pose``, ``ffd``); a piece's is made from its parent's."""
        self.roots = {name: name for name in bodies}
        """name -> the scene solid it came from (itself, or a piece's first ancestor)."""
        self.pieces = []
        """The pieces split off so far, in order: {"name", "parent", "label"} (``split_off``)."""
        self.boxes = {}
        """Free solid name -> its collision boxes: (lattice cells (flat indices), half extents [m],
        offsets from the cells' centres [m, rest frame]), fitted when its rigid world was built."""
        self.state = CouplerState()
        """The coupler's clock and substep count (``coupling.state.CouplerState``)."""
        g = port.grid
        self._f_origin = wp.vec3(*[float(o) for o in g.origin])
        self._f_dx = float(g.dx)
        self._f_shape = tuple(int(n) for n in g.shape)
        self._f_hi = wp.vec3(*[float(o) + float(g.dx) * int(n) for o, n in zip(g.origin, g.shape)])
        up = -np.asarray(port.gravity, dtype=float)
        #: the unit vector against gravity (zero without gravity): the solids' ``surface_up`` is their
        #: outward normal's cosine with it
        self._up = wp.vec3(*(up / np.linalg.norm(up) if np.linalg.norm(up) > 0 else np.zeros(3)).tolist())
        #: how far outside a solid surface [m] fuel is released and the gas temperature is read:
        #: one fluid cell, so both land in the gas next to the solid rather than in its cells
        self.gas_offset = float(g.dx)
        #: per fluid cell, the hottest surface [K] whose lit volatiles entered it this substep and the
        #: fraction of the way to it the cell's gas moves (``K.inject_fuel``, ``K.heat_lit_cells``);
        #: 0 between substeps (scratch: written and reset inside the substep)
        self.lit_temperature = wp.zeros(g.shape, dtype=float, device=device)
        self.lit_fraction = wp.zeros(g.shape, dtype=float, device=device)
        #: per fluid cell, the sub-grid gas weight's sums over the surface that reads it [m^2]
        #: (``coupling.subgrid``); 0 between substeps (scratch: written and cleared inside the substep)
        self.subgrid_w = wp.zeros(g.shape, dtype=float, device=device)
        self.subgrid_a = wp.zeros(g.shape, dtype=float, device=device)
        self.free = [name for name, cs in self.solids.items() if cs.pose.kind == "free"]
        """Names of the solids whose pose is ``free`` (rigid bodies, ``self.rigid``)."""
        self.rigid = None
        """``solid.rigid.RigidWorld`` of the free solids (None without any)."""
        if self.free:
            from solid.params import RigidParams

            rigid = rigid if rigid is not None else RigidParams()
        self.rigid_params = rigid
        if self.free:
            self.rigid = self._rigid_world(rigid)

    substeps = property(lambda self: self.state.substeps, lambda self, n: setattr(self.state, "substeps", int(n)),
                        doc="Substeps run so far (``state.substeps``).")

    def _rigid_world(self, params, boxes=None):
        """The ``RigidWorld`` of the free solids, each starting at its pose now (a free solid's from
        its device pose and rigid body) with the mass properties of its state now (the next substep
        recomputes them) and one collision box per lattice cell that holds material now (or the
        cells ``boxes`` names: a resumed run rebuilds the world it saved). Pieces of one scene solid
        do not collide with each other (they part where they touched)."""
        from solid.rigid import RigidWorld

        old = self.rigid
        old_state = {}
        if old is not None:
            q = old.state.body_qd.numpy()
            old_state = {n: q[i] for i, n in enumerate(old.names)}
        specs = []
        for name in self.free:
            cs = self.solids[name]
            body = cs.body
            m = body.mass.numpy()
            idx = np.argwhere(m > 0)
            w = m[m > 0]
            x = np.asarray(body.origin, dtype=float) + (idx + 0.5) * float(body.dx)
            mass = float(w.sum())
            com = (w[:, None] * x).sum(axis=0) / mass if mass > 0 else np.zeros(3)
            r = x - com
            inertia = (w[:, None, None] * ((r * r).sum(axis=1)[:, None, None] * np.eye(3)
                                           - r[:, :, None] * r[:, None, :])).sum(axis=0)
            inertia += np.eye(3) * float((w * float(body.dx) ** 2 / 6.0).sum())
            lat = cs.proxy.lattice
            saved = self.boxes.get(name) if boxes is None else boxes[name]
            if saved is None:  # boxes on the lattice cells holding material now, fitted to it
                f = np.clip(np.floor((x - lat.lo) / lat.cell_size).astype(int), 0, np.asarray(lat.dims) - 1)
                cells = np.unique(lat.cell_index(f[:, 0], f[:, 1], f[:, 2])) if len(f) else np.arange(lat.cell_count)
                cells = np.asarray(cells, dtype=np.int64)
                half, offsets = _fitted_boxes(lat, cells, x, float(body.dx))
            else:
                cells, half, offsets = (np.asarray(a) for a in saved)
            self.boxes[name] = (cells, half, offsets)
            cv = lat.cell_vertices()[cells]
            centres = lat.deformed.numpy()[cv].mean(axis=1) + offsets
            if old is None and name not in old_state:
                R, t = cs.pose.at(0.0)
                v, wv = cs.pose.velocity(0.0)
            else:
                R, t = cs.pose_R.numpy()[0].astype(float), cs.pose_v.numpy()[0].astype(float)
                if name in old_state:
                    v, wv = old_state[name][:3].astype(float), old_state[name][3:].astype(float)
                else:
                    v, wv = cs.pose.velocity(0.0)
            specs.append({"name": name, "R": R, "t": t, "velocity": v, "angular_velocity": wv, "mass": mass,
                          "com": com, "inertia": inertia, "boxes": (half, centres), "cells": cells, "offsets": offsets,
                          "group": self.roots[name]})
        g = self.port.grid
        lo = np.asarray(g.origin, dtype=float)
        hi = lo + float(g.dx) * np.asarray(g.shape, dtype=float)
        world = RigidWorld(specs, params, self.port.gravity, (lo, hi), self.device)
        self.rigid = world
        for name in self.free:
            world.sync(name, self.solids[name].pose_R, self.solids[name].pose_v)
        return world

    def states(self) -> dict:
        """name -> state of the coupler ("coupling"), of each coupled solid ("coupling:NAME") and of
        the free solids' rigid bodies ("rigid", when there are any)."""
        out = {"coupling": self.state}
        out.update({f"coupling:{name}": cs.state for name, cs in self.solids.items()})
        if self.rigid is not None:
            out["rigid"] = self.rigid.state
        return out

    def restored(self) -> None:
        """After a checkpoint restored the states: refresh what is derived from them (the deformed
        tets and their BVH from the lattice; the poses at the restored time, a free solid's from its
        rigid body)."""
        for cs in self.solids.values():
            cs.proxy.tetmap.update()
        self.upload_poses(self.state.time)
        self._sync_free()

    def _sync_free(self) -> None:
        for name in self.free:
            self.rigid.sync(name, self.solids[name].pose_R, self.solids[name].pose_v)

    # -- the substep ------------------------------------------------------------------------------
    def upload_poses(self, t: float, scripted_only: bool = False) -> None:
        """Host -> device copies of the poses at time t, no host read (a captured substep runs this
        before each replay, outside the graph). ``scripted_only``: skip fixed and held poses, which
        were uploaded at construction and never change."""
        self.state.time = t
        for cs in self.solids.values():
            if cs.pose.kind == "free":  # the rigid body owns its device pose
                continue
            if not scripted_only or cs.pose.kind == "scripted":
                cs.set_pose(t)

    def pre_fluid(self, dt: float, t: float, upload_pose: bool = True) -> None:
        """Step 1: geometry, solid -> fluid (the pyrolysis fuel, step 5, closes ``post_fluid``)."""
        f = self.port
        nx, ny, nz = self._f_shape
        self.substeps += 1
        f.solid.zero_()
        f.solid_velocity.zero_()
        if upload_pose:
            self.upload_poses(t)
        for cs in self.solids.values():
            body = cs.body
            lat = cs.proxy.lattice
            tm = cs.proxy.tetmap
            wp.launch(K.world_bounds_reset, 1, [cs.aabb], device=self.device)
            wp.launch(K.world_bounds, lat.vertex_count,
                      [lat.deformed, cs.pose_R, cs.pose_v, self._f_dx, cs.aabb], device=self.device)
            sx, sy, sz = body.shape
            s_origin = wp.vec3(*[float(o) for o in body.origin])
            cs.world_phi.fill_(3.0 * self._f_dx)  # the band; solid_geometry writes inside the bounds only
            wp.launch(K.solid_geometry, nx * ny * nz,
                      [self._f_origin, self._f_dx, nx, ny, nz, cs.pose_R, cs.pose_v, cs.aabb,
                       *tm.inverse_args(), cs.vertex_velocity,
                       s_origin, float(body.dx), sx, sy, sz, body.phi, 3.0 * self._f_dx,
                       f.solid, f.solid_velocity, cs.world_phi], device=self.device)

    def post_fluid(self, dt: float, t: float) -> None:
        """Steps 4-6 and 2: gas heat -> solid, solid step, its pyrolysis fuel -> fluid, FFD update."""
        for _, run in self.post_fluid_stages(dt, t):
            run()

    def post_fluid_stages(self, dt: float, t: float) -> list:
        """``post_fluid`` as named stages in order, [(name, run)], per solid: "heat" (the gas
        temperature at the forward-mapped surface -> the solid's ``gas_temperature``), "solid"
        (the solid step) and "fuel_ffd" (its pyrolysis fuel into the fluid, the FFD update)."""
        out = []
        for cs in self.solids.values():
            out += [("heat", lambda cs=cs: self._sample_heat(cs)),
                    ("solid", lambda cs=cs: cs.body.step(dt)),  # reinitialises its level set itself
                    ("fuel_ffd", lambda cs=cs: self._inject_and_deform(cs, dt))]
        if self.rigid is not None:
            out.append(("rigid", lambda: self._rigid_step(dt)))
        return out

    def _rigid_step(self, dt: float) -> None:
        """The free solids' rigid motion over dt (``coupling.rigid``, ``solid.rigid``): mass
        properties from the burnt and bent solid, the gas's pressure and drag, collision boxes on the
        lattice, the Newton step, the device poses."""
        from . import rigid as KR

        rw = self.rigid
        f = self.port
        nx, ny, nz = self._f_shape
        gh = rw.params.ground_height if rw.ground is not None else None
        rw.begin()
        for b, name in enumerate(self.free):
            cs = self.solids[name]
            body = cs.body
            lat = cs.proxy.lattice
            wp.launch(KR.mass_moments, body.phi.size,
                      [*self._solid_grid(body), body.mass, *self._forward_args(cs), cs.vertex_velocity, b,
                       rw.mass_moments],
                      device=self.device)
            lnx, lny, _ = lat.dims
            wp.launch(KR.box_transforms, rw.shape_count[b], [lat.deformed, lnx, lny, rw.box_cells[b],
                                                             rw.box_offsets[b], rw.shape_start[b], rw.shape_transform],
                      device=self.device)
            if rw.params.gas_force:
                if f.pressure is not None:
                    wp.launch(KR.pressure_force, nx * ny * nz,
                              [self._f_origin, self._f_dx, nx, ny, nz, f.solid, cs.world_phi, f.pressure,
                               cs.pose_v, b, rw.force_moments], device=self.device)
                if rw.params.drag_coefficient > 0.0:
                    wp.launch(KR.drag_force, body.phi.size,
                              [*self._solid_grid(body), body.phi, body.surface_area, self.gas_offset,
                               *self._forward_args(cs), cs.pose_R, cs.pose_v, self._f_origin, self._f_dx,
                               self._f_hi, f.u, f.v, f.w, self._up, float(gh or 0.0), int(gh is not None),
                               0.5 * float(f.air_density) * float(rw.params.drag_coefficient),
                               b, rw.force_moments], device=self.device)
        rw.finish(dt)
        rw.step(dt)
        self._sync_free()

    @staticmethod
    def _solid_grid(body) -> tuple:
        """(origin, dx, sx, sy, sz) of a body's local grid as kernel arguments."""
        sx, sy, sz = body.shape
        return wp.vec3(*[float(o) for o in body.origin]), float(body.dx), sx, sy, sz

    def _sample_heat(self, cs) -> None:
        f = self.port
        nx, ny, nz = self._f_shape
        body = cs.body
        grid = self._solid_grid(body)
        wp.launch(K.sample_gas_temperature, body.phi.size,
                  [*grid, body.phi, 2.0 * float(body.dx), self.gas_offset,
                   *self._forward_args(cs), cs.pose_R, cs.pose_v,
                   self._f_origin, self._f_dx, nx, ny, nz, f.temperature, f.flame, f.u, f.v, f.w,
                   body.gas_temperature, body.gas_flame, body.gas_velocity, self._up, body.surface_up,
                   body.gas_up, cs.gas_point],
                  device=self.device)
        if body.flame_on:
            # the gas cells' excess heat shared over the surface by where the sub-grid flame stands
            body.flame_attachment(cs.attachment)
            fgrid = (self._f_origin, self._f_dx, nx, ny, nz)
            wp.launch(subgrid.splat_weights, body.shape,
                      [body.surface_area, body.pyrolysis_rate, body.char, cs.attachment, cs.gas_point,
                       float(subgrid.FLOOR), *fgrid, cs.gas_weight, self.subgrid_w, self.subgrid_a],
                      device=self.device)
            wp.launch(subgrid.read_temperature, body.shape,
                      [body.surface_area, cs.gas_weight, cs.gas_point, float(body.ambient_temperature), *fgrid, f.temperature, self.subgrid_w, self.subgrid_a,
                       body.gas_temperature], device=self.device)
            wp.launch(subgrid.clear_sums, body.shape,
                      [body.surface_area, cs.gas_point, *fgrid, self.subgrid_w, self.subgrid_a], device=self.device)

    def _inject_and_deform(self, cs, dt: float) -> None:
        # step 2 of the next substep, done here so the books close at every frame boundary:
        # the mass this step released goes into the fluid before anything else reads it
        f = self.port
        nx, ny, nz = self._f_shape
        body = cs.body
        wp.launch(K.inject_fuel, body.phi.size,
                  [*self._solid_grid(body), body.phi, body.fuel_released, body.material_id,
                   body.temperature, cs.ignition_temperature, self.gas_offset,
                   *self._forward_args(cs), cs.pose_R, cs.pose_v, self._f_origin, self._f_dx, nx, ny, nz,
                   f.solid, f.fuel, self.lit_temperature, self.lit_fraction, cs.fuel_injected,
                   cs.volatile_heating_time, float(dt)],
                  device=self.device)
        wp.launch(K.heat_lit_cells, nx * ny * nz, [f.temperature, self.lit_temperature, self.lit_fraction],
                  device=self.device)
        cs.proxy.update(body, dt)
        wp.launch(K.lattice_velocity, cs.proxy.lattice.vertex_count,
                  [cs.proxy.lattice.deformed, cs.previous_vertices, 1.0 / dt, cs.vertex_velocity],
                  device=self.device)

    def apply_hot_region(self, lo, hi, temperature: float) -> None:
        """An igniter touching the solids: the world box [lo, hi] [m], taken into each solid's local
        frame through the inverse rigid pose (its local bounding box; the FFD is not inverted, as
        ignition happens before the solid bends), holds the solid at least at ``temperature`` [K]."""
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        for cs in self.solids.values():
            if cs.pose.kind == "free":  # the pose as the last frame left it (read once per frame)
                R, t = cs.frame_pose
            else:
                R, t = cs.pose.at(0.0) if cs.pose.kind != "scripted" else cs.pose.at(self.state.time)
            local = (corners - t) @ R  # R^T (x - t) for each corner
            cs.body.apply_hot_region(local.min(axis=0), local.max(axis=0), temperature)

    @staticmethod
    def _forward_args(cs):
        lat = cs.proxy.lattice
        tm = cs.proxy.tetmap
        nx, ny, nz = lat.dims
        return (wp.vec3(*lat.lo.tolist()), wp.vec3(*lat.hi.tolist()), wp.vec3(*lat.cell_size.tolist()),
                nx, ny, nz, tm.tet_vertices, tm.rest_inv, tm.rest_x0, lat.deformed)

    # -- once per frame ---------------------------------------------------------------------------
    def decompose(self, min_part_mass: float, dt: float) -> list:
        """Decomposition, once per frame (``solid.decompose``): each solid's material is labelled by
        connected part. One part stays the solid: the one at the held end of a held solid (what the
        hand holds), else the heaviest. Every other part lighter than ``min_part_mass`` [kg] is
        released to the gas, its fuel gas (``fuel_yield`` of its burnable share) into the fuel as
        pyrolysis fuel is (``inject_fuel``, with ``dt`` [s] the substep's for the volatiles' heating) and
        the rest into the smoke, booked as lost mass; the solid's books and the fuel books stay
        closed. Every heavier part becomes a free solid of its own (``split_off``), and the rigid
        world is rebuilt. Returns the names of the new solids (``parts`` in ``stats``: the count
        before)."""
        from solid import decompose as D

        f = self.port
        nx, ny, nz = self._f_shape
        before = len(self.pieces)
        for cs in list(self.solids.values()):
            body = cs.body
            parts = D.find_parts(body)
            masses = list(parts.masses.items())
            cs.parts = parts.count
            if parts.count > 1 and cs.pose.kind == "held":  # what the hand holds stays: the held end's part
                labels = parts.labels.numpy()
                i_of = np.argwhere(labels >= 0)[:, 0]
                i = i_of.min() if cs.pose.held_end == "tail" else i_of.max()
                keep = int(labels[i][labels[i] >= 0][0])
                masses = [(keep, parts.masses[keep])] + [(lab, m) for lab, m in masses if lab != keep]
            release = [lab for lab, m in masses[1:] if m < min_part_mass]
            for lab, m in masses[1:]:
                if m >= min_part_mass:
                    self.split_off(cs.name, parts, lab)
            if not release:
                continue
            if cs.residue is None:
                cs.residue = wp.zeros(body.shape, dtype=float, device=self.device)
            flags = D.release_parts(body, parts, release, cs.residue)
            wp.launch(K.inject_fuel, body.phi.size,
                      [*self._solid_grid(body), body.phi, body.fuel_released, body.material_id,
                       body.temperature, cs.ignition_temperature, self.gas_offset,
                       *self._forward_args(cs), cs.pose_R, cs.pose_v, self._f_origin, self._f_dx, nx, ny, nz,
                       f.solid, f.fuel, self.lit_temperature, self.lit_fraction, cs.fuel_injected,
                       cs.volatile_heating_time, float(dt)], device=self.device)
            wp.launch(K.heat_lit_cells, nx * ny * nz, [f.temperature, self.lit_temperature, self.lit_fraction],
                      device=self.device)
            if f.smoke is not None:
                wp.launch(K.splat_residue, body.phi.size,
                          [*self._solid_grid(body), cs.residue, *self._forward_args(cs), cs.pose_R, cs.pose_v,
                           self._f_origin, self._f_dx, nx, ny, nz, f.smoke, cs.residue_released],
                          device=self.device)
            D.remove_parts(body, parts, flags)
            body.state.mass_lost.zero_()
            body.state.fuel_released.zero_()
        new = [p["name"] for p in self.pieces[before:]]
        if new:
            self._rigid_world(self.rigid_params)
        return new

    def split_off(self, name: str, parts, label: int, placeholder: bool = False) -> str:
        """Part ``label`` of solid ``name`` (``solid.decompose.find_parts``) becomes a solid of its
        own, a free rigid body: NAME_k after the scene solid it came from. It keeps its cells' state
        (temperature, char, mass and their books: ``solid.decompose.split_body``), the FFD lattice
        as it is (a copy of the parent's, its anchor released), the fuel it released so far (moved
        from the parent's injected total, so both fuel books stay closed), and the parent's rigid
        motion at its centre of mass. The rigid world is rebuilt by the caller. ``placeholder``: an
        empty piece (a resumed run recreates its pieces this way, then restores their states)."""
        import dataclasses
        import types

        from solid import SolidBody
        from solid import decompose as D

        cs = self.solids[name]
        body = cs.body
        root = self.roots[name]
        k = 1 + sum(1 for p in self.pieces if self.roots[p["name"]] == root)
        while f"{root}_{k}" in self.solids:
            k += 1
        new = f"{root}_{k}"
        piece = D.split_body(body, parts, -2 if placeholder else label,
                             lambda: SolidBody(body.spec, body.material, cell_size=body.dx,
                                               head_material=body.head_material,
                                               ambient_temperature=body.ambient_temperature, device=self.device))
        R = cs.pose_R.numpy()[0].astype(float)
        pv = cs.pose_v.numpy().astype(float)
        m = piece.mass.numpy()
        idx = np.argwhere(m > 0)
        w = m[m > 0]
        c = ((w[:, None] * (np.asarray(piece.origin) + (idx + 0.5) * piece.dx)).sum(axis=0) / w.sum()
             if len(w) else np.zeros(3))
        v = pv[1] + np.cross(pv[2], R @ c)
        pose = types.SimpleNamespace(kind="free", position=pv[0], rotation=R, velocity=v, angular_velocity=pv[2],
                                     held_end="tail", keyframes=())
        cfg = types.SimpleNamespace(ffd=dataclasses.replace(cs.ffd, anchor="none"), pose=pose)
        pcs = CoupledSolid(new, piece, cfg, self.port, self.device)
        for a, b in ((pcs.proxy.lattice.deformed, cs.proxy.lattice.deformed), (pcs.previous_vertices, cs.previous_vertices),
                     (pcs.vertex_velocity, cs.vertex_velocity)):
            wp.copy(a, b)
        theirs = cs.proxy.deformer.state_arrays()
        for key, arr in pcs.proxy.deformer.state_arrays().items():
            wp.copy(arr, theirs[key])
        pcs.proxy.tetmap.update()
        moved = float(np.sum(piece.state.fuel_released_cell_total.numpy(), dtype=np.float64))
        pcs.fuel_injected.assign(np.array([moved]))
        cs.fuel_injected.assign(np.array([float(cs.fuel_injected.numpy()[0]) - moved]))
        self.solids[new] = pcs
        self.configs[new] = cfg
        self.roots[new] = root
        self.free.append(new)
        self.boxes.pop(name, None)  # the parent's boxes are recomputed from what it kept
        self.pieces.append({"name": new, "parent": name})
        return new

    def structure(self) -> dict:
        """What a checkpoint needs beyond the states to rebuild this coupler: the pieces in the
        order they split off and each free solid's collision-box cells."""
        return {"pieces": [dict(p) for p in self.pieces],
                "boxes": {n: [np.asarray(a).tolist() for a in b] for n, b in self.boxes.items()}}

    def rebuild(self, structure: dict) -> list:
        """Recreate the pieces of ``structure`` (``structure()`` of the run that saved a checkpoint)
        as empty placeholders and the rigid world with its boxes, so the checkpoint's states fit;
        returns the pieces' names."""
        from solid import decompose as D

        names = []
        for p in structure.get("pieces", []):
            parent = p["parent"]
            if parent not in self.solids:
                raise ValueError(f"checkpoint structure: piece {p['name']!r} of unknown solid {parent!r}")
            new = self.split_off(parent, D.find_parts(self.solids[parent].body), -2, placeholder=True)
            if new != p["name"]:
                raise ValueError(f"checkpoint structure: piece {p['name']!r} rebuilt as {new!r}")
            names.append(new)
        if self.free:
            self.boxes = {n: (np.asarray(b[0], dtype=np.int64), np.asarray(b[1], dtype=float),
                              np.asarray(b[2], dtype=float)) for n, b in structure.get("boxes", {}).items()}
            self._rigid_world(self.rigid_params, boxes=self.boxes if set(self.boxes) >= set(self.free) else None)
        return names

    def max_solid_speed(self, t: float) -> float:
        """Fastest solid surface motion [m/s] (host read; for the CFL substep count)."""
        best = 0.0
        for cs in self.solids.values():
            if cs.pose.kind == "free":  # once per frame: the rigid body's motion now (host read)
                cs.refresh_frame_pose()
                pv = cs.pose_v.numpy()
                v, w = pv[1].astype(float), pv[2].astype(float)
            else:
                v, w = cs.pose.velocity(t)
            lat = cs.proxy.lattice.deformed.numpy()
            reach = float(np.linalg.norm(lat - lat.mean(axis=0), axis=1).max()) if len(lat) else 0.0
            vel = cs.vertex_velocity.numpy()
            best = max(best, float(np.linalg.norm(v)) + float(np.linalg.norm(w)) * reach +
                       float(np.linalg.norm(vel, axis=1).max(initial=0.0)))
        return best

    def lattice_outside_domain(self, name: str) -> int:
        """Lattice vertices of solid ``name`` outside the fluid domain (kernel, then a host read)."""
        cs = self.solids[name]
        cs.outside.zero_()
        wp.launch(K.lattice_outside_domain, cs.proxy.lattice.vertex_count,
                  [cs.proxy.lattice.deformed, cs.pose_R, cs.pose_v, self._f_origin, self._f_hi,
                   cs.outside], device=self.device)
        return int(cs.outside.numpy()[0])

    def stats(self) -> dict:
        """Per solid: the body's books, the lattice in world space, the bend measures and the
        lattice's validity since the previous call (the FFD updates' device checks):
        ``lattice_min_volume_ratio`` (smallest signed tet volume ratio deformed / rest),
        ``lattice_inverted_tets`` (most tets at or below ``ffd.tetmap.MIN_VOLUME_RATIO`` after
        one update; anything above 0 means the limiter could not keep the lattice valid),
        ``lattice_min_edge_ratio`` (smallest tet edge / its rest length), ``lattice_tets``,
        ``lattice_limited_vertices`` (vertex steps the limiter cut or undid) and
        ``lattice_outside_domain`` (lattice vertices outside the fluid domain now)."""
        solids = {}
        total = 0.0
        up = -np.asarray(self.port.gravity, dtype=float)
        up = up / np.linalg.norm(up) if np.linalg.norm(up) > 0 else np.array([0.0, 1.0, 0.0])
        for name, cs in self.solids.items():
            injected = float(cs.fuel_injected.numpy()[0])
            total += injected
            bs = cs.body.stats()
            lat = cs.lattice_world()
            rec = {
                "mass": bs["mass"], "mass_initial": bs.get("mass_initial"),
                "mass_lost_total": bs["mass_lost_total"], "fuel_released_total": bs["fuel_released_total"],
                "fuel_injected_total": injected, "max_temperature": bs["max_temperature"],
                "burning": bs.get("burning"), "lattice": lat.tolist(), "lattice_kind": cs.proxy.lattice.kind,
                "charred_area": bs.get("charred_area"), "pyrolysing_area": bs.get("pyrolysing_area"),
                "burn_front": bs.get("burn_front"), "charred_length": bs.get("charred_length"),
            }
            rec.update(bend_measures(cs, lat, up))
            q = cs.proxy.quality_stats()
            rec.update({"lattice_min_volume_ratio": q["min_volume_ratio"],
                        "lattice_inverted_tets": q["inverted_tets"],
                        "lattice_min_edge_ratio": q["min_edge_ratio"], "lattice_tets": q["tets"],
                        "lattice_limited_vertices": q["limited_vertices"],
                        "lattice_outside_domain": self.lattice_outside_domain(name)})
            rec["rigid"] = None
            rec["parts"] = cs.parts
            rec["residue_released_total"] = float(cs.residue_released.numpy()[0])
            solids[name] = rec
        if self.rigid is not None:
            for name, r in self.rigid.stats().items():
                solids[name]["rigid"] = r
        return {"fuel_injected_total": total, "solids": solids}

    def _pose_at(self, cs, t):
        """(pose_R, pose_v) device arrays of ``cs``'s pose at time ``t`` [s] (output only: a fresh
        copy, so the substep's own pose arrays are left alone); None: the pose the last substep
        uploaded."""
        if t is None or cs.pose.kind == "free":  # a free pose exists only as the device's current one
            return cs.pose_R, cs.pose_v
        dp = DevicePose(cs.pose, self.device)
        dp.upload(float(t))
        return dp.R, dp.v

    def world_char(self, name: str, t: float | None = None) -> np.ndarray:
        """The solid's char [0..1] on the fluid grid (nx, ny, nz): at each fluid cell inside the
        deformed lattice's world bounds, the body's char trilinearly sampled at the inverse-mapped
        cell centre where the body's phi there is <= 0; 0 elsewhere. From the lattice as it is now
        and the pose at time ``t`` [s] (None: as the last substep uploaded it). Output only:
        allocates, launches ``world_fields.solid_char``, reads back."""
        cs = self.solids[name]
        body = cs.body
        lat = cs.proxy.lattice
        nx, ny, nz = self._f_shape
        pose_R, pose_v = self._pose_at(cs, t)
        aabb = wp.zeros(2, dtype=wp.vec3, device=self.device)
        wp.launch(K.world_bounds_reset, 1, [aabb], device=self.device)
        wp.launch(K.world_bounds, lat.vertex_count, [lat.deformed, pose_R, pose_v, self._f_dx, aabb],
                  device=self.device)
        out = wp.zeros(self._f_shape, dtype=float, device=self.device)
        wp.launch(world_fields.solid_char, nx * ny * nz,
                  [self._f_origin, self._f_dx, nx, ny, nz, pose_R, pose_v, aabb,
                   *cs.proxy.tetmap.inverse_args(), *self._solid_grid(body), body.phi, body.char, out],
                  device=self.device)
        return out.numpy()

    def world_surface(self, name: str, t: float | None = None) -> "WorldSurface":
        """The deformed surface of solid ``name`` in the world (``WorldSurface``): the body's
        rest-space mesh (marching cubes of phi = 0) pushed through the FFD and the pose at time
        ``t`` [s] (None: the pose the last substep uploaded), wound outward (positive signed
        volume), with each vertex's world velocity [m/s] (``world_fields.surface_to_world``)."""
        cs = self.solids[name]
        verts, faces, temp, char = cs.body.surface_mesh()
        if len(verts) == 0:
            return WorldSurface(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0), np.zeros(0),
                                np.zeros((0, 3)))
        faces = np.asarray(faces, dtype=np.int64)
        if signed_volume(verts, faces) < 0.0:  # (Warp's marching cubes winds it outward already)
            faces = faces[:, ::-1].copy()
        pose_R, pose_v = self._pose_at(cs, t)
        pts = wp.array(np.asarray(verts, dtype=np.float32), dtype=wp.vec3, device=self.device)
        out_x = wp.empty(len(verts), dtype=wp.vec3, device=self.device)
        out_v = wp.empty(len(verts), dtype=wp.vec3, device=self.device)
        wp.launch(world_fields.surface_to_world, len(verts),
                  [pts, *self._forward_args(cs), cs.vertex_velocity, pose_R, pose_v, out_x, out_v],
                  device=self.device)
        return WorldSurface(out_x.numpy().astype(np.float64), faces, np.asarray(temp), np.asarray(char),
                            out_v.numpy().astype(np.float64))

    def world_mesh(self, name: str, t: float | None = None):
        """(vertices (V, 3) world [m], faces (F, 3) wound outward, vertex temperature (V,) [K],
        vertex char (V,) [0..1]) of the deformed surface (``world_surface`` without velocities)."""
        s = self.world_surface(name, t)
        return s.vertices, s.faces, s.temperature, s.char

    def world_level_set(self, name: str, surface: "WorldSurface | None" = None, t: float | None = None,
                        half_width: int = LEVEL_SET_HALF_WIDTH, origin=None) -> "WorldLevelSet":
        """The solid's narrow-band level set in the world (``WorldLevelSet``), for output.

        The voxels are cubes of the solid's own cell size (``body.dx``, e.g. 0.4 mm for a match,
        fine enough to carry its shape; the fluid cells are usually several times coarser), on a
        lattice anchored at ``origin`` [m] (default: the fluid grid's lower corner, so a voxel's
        place does not change from frame to frame), over the world surface's bounding box plus
        ``half_width`` voxels on every side. Each voxel holds the signed distance [m] to the
        deformed world surface (``world_surface``: the zero set of the solid's local level set
        through the FFD and the pose; negative inside), clamped to +-``half_width`` voxels. The
        distance is measured in the world, so the band keeps its width where the FFD stretches or
        compresses the solid, and it exists on both sides everywhere, also beyond the FFD lattice
        (which the inverse map does not reach: a lattice fits the solid's bounds). Output only:
        builds a ``wp.Mesh`` of the surface and launches ``world_fields.surface_distance``."""
        cs = self.solids[name]
        h = float(cs.body.dx)
        band = float(half_width) * h
        o = np.asarray(self.port.grid.origin if origin is None else origin, dtype=np.float64)
        s = self.world_surface(name, t) if surface is None else surface
        if len(s.faces) == 0:
            return WorldLevelSet(np.zeros((0, 0, 0), dtype=np.float32), (0, 0, 0), h, tuple(o), band)
        lo = np.floor((s.vertices.min(axis=0) - band - o) / h).astype(int) - 1
        hi = np.ceil((s.vertices.max(axis=0) + band - o) / h).astype(int) + 1
        dims = tuple(int(n) for n in hi - lo)
        mesh = wp.Mesh(points=wp.array(s.vertices.astype(np.float32), dtype=wp.vec3, device=self.device),
                       indices=wp.array(s.faces.astype(np.int32).reshape(-1), dtype=wp.int32, device=self.device),
                       support_winding_number=True)
        out = wp.empty(dims, dtype=float, device=self.device)
        wp.launch(world_fields.surface_distance, dims,
                  [mesh.id, wp.vec3(*o.tolist()), h, int(lo[0]), int(lo[1]), int(lo[2]), band, out],
                  device=self.device)
        return WorldLevelSet(out.numpy(), tuple(int(v) for v in lo), h, tuple(float(v) for v in o), band)


class WorldSurface(NamedTuple):
    """A solid's deformed surface in the world, once per frame (``Coupler.world_surface``)."""

    vertices: np.ndarray
    """(V, 3) world positions [m]."""
    faces: np.ndarray
    """(F, 3) int64 triangles, wound outward (counter-clockwise seen from outside)."""
    temperature: np.ndarray
    """(V,) [K]."""
    char: np.ndarray
    """(V,) [0..1], 0 virgin, 1 charred."""
    velocity: np.ndarray
    """(V, 3) world velocity of the material point [m/s]: the FFD lattice's motion over the last
    substep and the pose's rigid motion."""


class WorldLevelSet(NamedTuple):
    """A solid's narrow-band signed distance in the world (``Coupler.world_level_set``)."""

    values: np.ndarray
    """(ni, nj, nk) float32 signed distance [m], negative inside, clamped to +-``band``."""
    lo: tuple
    """Index of ``values[0, 0, 0]`` on the voxel lattice."""
    voxel_size: float
    """Voxel edge h [m] (the solid's cell size)."""
    origin: tuple
    """World position [m] of the lattice's corner: voxel (i, j, k) is centred at origin + (i + 0.5) h."""
    band: float
    """Half width of the band [m]: voxels farther from the surface hold +-band."""


def signed_volume(vertices, faces) -> float:
    """Signed volume [m^3] enclosed by a closed triangle mesh: positive when it is wound outward."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        return 0.0
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _fitted_boxes(lat, cells, x, dx: float):
    """(half extents (K, 3) [m], offsets (K, 3) [m]) of the collision boxes on lattice ``cells``: each
    box is the rest-space bounding box of the material cells (centres ``x``, edge ``dx``) inside
    its lattice cell, offset from the lattice cell's centre (the whole cell where none is)."""
    lo, size = np.asarray(lat.lo, dtype=float), np.asarray(lat.cell_size, dtype=float)
    dims = np.asarray(lat.dims)
    f = np.clip(np.floor((x - lo) / size).astype(int), 0, dims - 1) if len(x) else np.zeros((0, 3), dtype=int)
    flat = lat.cell_index(f[:, 0], f[:, 1], f[:, 2]) if len(x) else np.zeros(0, dtype=int)
    nx, ny, _ = lat.dims
    half = np.tile(0.5 * size, (len(cells), 1))
    offsets = np.zeros((len(cells), 3))
    for n, c in enumerate(cells):
        inside = x[flat == c]
        if len(inside) == 0:
            continue
        centre = lo + (np.array([c % nx, (c // nx) % ny, c // (nx * ny)]) + 0.5) * size
        blo, bhi = inside.min(axis=0) - 0.5 * dx, inside.max(axis=0) + 0.5 * dx
        half[n] = 0.5 * (bhi - blo)
        offsets[n] = 0.5 * (blo + bhi) - centre
    return half, offsets


def rest_lattice_now(cs: CoupledSolid) -> np.ndarray:
    """(V, 3) world positions [m] of the undeformed lattice that the bend measures compare with: the
    rest lattice at the start, or, for a free solid (a rigid body that moves), the rest lattice
    under its current pose, so that they measure the deformation and not the flight."""
    if cs.pose.kind == "free":
        return cs.device_pose.world(cs.proxy.lattice.rest_np)
    return cs.rest_lattice_world


def stick_centres(cs: CoupledSolid, lattice_world: np.ndarray):
    """(current, rest) world centres [m] of a stick lattice's N + 1 cross-sections, tail to head,
    each (N + 1, 3): the mean of the section's vertices."""
    lat = cs.proxy.lattice
    ax = lat.long_axis
    n = lat.dims[ax]
    idx = np.arange(lat.vertex_count)
    nx, ny, nz = lat.dims
    coords = np.stack([idx % (nx + 1), (idx // (nx + 1)) % (ny + 1), idx // ((nx + 1) * (ny + 1))], axis=1)
    layer = coords[:, ax]
    rest = np.asarray(rest_lattice_now(cs))
    return (np.stack([lattice_world[layer == s].mean(axis=0) for s in range(n + 1)]),
            np.stack([rest[layer == s].mean(axis=0) for s in range(n + 1)]))


def bend_measures(cs: CoupledSolid, lattice_world: np.ndarray, up: np.ndarray) -> dict:
    """Stick lattices: tip rise [m] of the free end's centre along ``up`` (against gravity), its
    displacement [m], and the bend angle [deg] between the first and last segments' axes; None
    for other lattices (they do not apply)."""
    lat = cs.proxy.lattice
    out = {"tip_rise": None, "tip_displacement": None, "bend_angle": None}
    if lat.kind != "stick":
        if lat.kind == "sheet":
            # how far the sheet has left its plane: its vertices' displacement along the rest normal,
            # the largest (the corner that lifts most) and the mean over the lattice's vertices (evenly
            # spread over the sheet: it grows with the folded area)
            rest = rest_lattice_now(cs)
            normal = np.zeros(3)
            normal[lat.normal_axis] = 1.0
            R = cs.pose_R.numpy()[0]
            n = R @ normal
            d = (lattice_world - rest) @ n
            out["out_of_plane"] = float(np.abs(d).max())
            out["out_of_plane_mean"] = float(np.abs(d).mean())
        return out
    n = lat.dims[lat.long_axis]
    centres, rest_centres = stick_centres(cs, lattice_world)
    free = 0 if cs.ffd.anchor == "head" else n
    disp = centres[free] - rest_centres[free]
    a = centres[1] - centres[0]
    b = centres[n] - centres[n - 1]
    cosang = float(np.dot(a, b) / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-30))
    out["tip_rise"] = float(disp @ up)
    out["tip_displacement"] = float(np.linalg.norm(disp))
    out["bend_angle"] = math.degrees(math.acos(max(-1.0, min(1.0, cosang))))
    return out
