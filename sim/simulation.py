"""The Python API: build a simulation from a scene, step it, read its fields.

    from sim import load_scene, Simulation
    scene = load_scene("scenes/plume.toml", ["domain.resolution=32"])
    s = Simulation(scene)
    s.advance_frame()
    temperature = s.fluid.temperature.numpy()     # [K], shape (nx, ny, nz)

A frame is split into CFL-bounded substeps; the substep count is chosen once per frame from the
fastest air speed (one host read), then every substep runs without host reads.

On CUDA (or with ``capture=True``, also on the CPU) the coupled substep is captured once per
distinct dt as a graph (``wp.ScopedCapture``) and replayed (``wp.capture_launch``). What depends on
the host stays outside the graph and runs before each replay: the ignition windows (kernel launches
decided on the host clock) and the burners' gates (host -> device copies when a window opens or
closes; the burners' injection is a stage inside the graph), the scripted poses (host -> device copies; fixed and held poses are
uploaded once) and the level-set reinitialisation schedule of each solid (``SolidBody.
plan_reinitialize``: device flags that the graph tests with ``wp.capture_if``, so it reinitialises
exactly where a direct step would). Captured and direct substeps give the same fields.
"""
from __future__ import annotations

import time as _time

import numpy as np
import warp as wp

from fluid import FluidGrid, FluidSolver

from .scene import Scene


def resolve_device(name: str) -> str:
    """'cuda' -> 'cuda:0'; a missing CUDA device is a user error with a clear message."""
    from .schema import SceneError

    if name == "cpu":
        return "cpu"
    if not (name == "cuda" or (name.startswith("cuda:") and name[5:].isdigit() and len(name) <= 9)):
        raise SceneError(f"device {name!r} is not cpu, cuda or cuda:N")
    if not wp.is_cuda_available():
        raise SceneError(f"device {name!r}: no CUDA device is available here (use --device cpu)")
    if name == "cuda":
        return "cuda:0"
    idx = int(name.split(":")[1])
    if idx >= wp.get_cuda_device_count():
        raise SceneError(f"device {name!r}: only {wp.get_cuda_device_count()} CUDA device(s) exist")
    return name


class Simulation:
    """A coupled run: the fluid, the solids, the coupling between them, and the clock.

    Args:
        scene: the validated scene.
        device: Warp device ("cpu", "cuda", "cuda:N"); None: the scene's.
        capture: replay substeps from captured graphs; None: on CUDA devices, not on the CPU.

    Attributes:
        scene: the validated scene.
        fluid: the world-space fire solver (``fluid.FluidSolver``).
        bodies: solid name -> ``solid.SolidBody`` (local space).
        coupler: ``coupling.Coupler`` or None when the scene has no solids.
        capture: whether substeps are replayed from graphs.
        time: simulated time [s]; frame: frames completed.
    """

    def __init__(self, scene: Scene, device: str | None = None, capture: bool | None = None):
        from .resources import check_memory, check_solid_work

        self.scene = scene
        self.device = resolve_device(device or scene.device)
        check_memory(scene, self.device)  # SceneError naming the key, before anything is allocated
        self.capture = (not wp.get_device(self.device).is_cpu) if capture is None else bool(capture)
        self._graphs = {}  # dt [s] -> captured substep (wp.Graph)
        d = scene.domain
        self.grid = FluidGrid(shape=d.grid_shape(), dx=d.cell_size(), origin=tuple(d.origin),
                              boundary=d.boundary.as_dict())
        self.fluid = FluidSolver(self.grid, scene.fluid, gravity=tuple(d.gravity),
                                 ambient_temperature=d.ambient_temperature, device=self.device)
        self.burners = {name: self.fluid.burner(b.shape, b.center, b.extent(), b.heat_release_rate, b.thickness,
                                                b.fuel_temperature, b.pilot_temperature)
                        for name, b in scene.burner.items()}  # name -> fluid.sources.Burner
        self.bodies = {}
        self.coupler = None
        if scene.solids:
            from coupling import Coupler
            from solid import SolidBody

            from .schema import SceneError

            for name, cfg in scene.solids.items():
                try:
                    self.bodies[name] = self._body(SolidBody, cfg, d)
                except ValueError as e:  # a shape the solid refuses (a mesh, a grid too large)
                    raise SceneError(str(e), path=("solids", name, "shape"), source=scene.source) from None
            check_solid_work(scene, self.bodies)
            self.coupler = Coupler(self.fluid.port, self.bodies, scene.solids, device=self.device, rigid=scene.rigid)
        self.time = 0.0
        self.frame = 0
        self.substeps_total = 0
        self.substeps_wanted = 0
        """Substeps that ``time.cfl`` and ``time.max_dt`` asked for in the last frame; above the
        frame's count when ``time.max_substeps`` bound it (the frame record's ``substeps_limited``)."""

    def _body(self, SolidBody, cfg, d):
        """The solid of one ``[solids.NAME]`` table, its mesh path resolved against the scene file."""
        return SolidBody(cfg.shape.resolved(self.scene.base_dir), cfg.material, cell_size=cfg.cell_size,
                         head_material=cfg.head_material,
                         ambient_temperature=cfg.initial_temperature or d.ambient_temperature, device=self.device)

    # -- stepping ---------------------------------------------------------------------------------
    def substep_count(self) -> int:
        """Substeps for the next frame from the CFL condition and ``time.max_dt``, clamped to the
        scene's bounds (``TimeConfig.substeps``)."""
        umax = self.fluid.max_speed()
        if self.coupler is not None:
            umax = max(umax, self.coupler.max_solid_speed(self.time))
        t = self.scene.time
        self.substeps_wanted = t.wanted_substeps(self.scene.frame_dt, umax, self.grid.dx)
        return int(min(max(self.substeps_wanted, t.min_substeps), t.max_substeps))

    def substep(self, dt: float) -> None:
        """One substep: ignition, solid -> fluid, fluid step, fluid -> solid, solid step, FFD.

        With ``capture`` on, replays the graph of this dt (capturing it on first use)."""
        t = self.time
        self._ignite(t)
        if not self.capture:
            self._launch_substep(dt, t, True)
        else:
            self._prepare_replay(dt, t)
            graph = self._graphs.get(dt) or self._capture_substep(dt, t)
            if graph is None:  # the capture failed (warned): direct substeps from now on
                self._launch_substep(dt, t, True)
            else:
                wp.capture_launch(graph)
                if self.coupler is not None:
                    self.coupler.substeps += 1
        self.time = t + dt

    def iter_substep(self, dt: float):
        """One substep launched directly (never from a graph), as a generator that yields the name
        of each stage just before it runs it: "ignition", then ``substep_stages``' names. For
        tools that time or profile stages (``firesim bench``); the fields it leaves are those of
        ``substep``. Iterate it to the end."""
        t = self.time
        yield "ignition"
        self._ignite(t)
        if self.capture:
            self._prepare_replay(dt, t)
        for name, run in self.substep_stages(dt, t, upload_pose=not self.capture):
            yield name
            run()
        self.time = t + dt

    def substep_stages(self, dt: float, t: float, upload_pose: bool = True) -> list:
        """The launches of one substep after ignition as named stages in order, [(name, run)]:
        "geometry" (solid -> fluid), the fluid's stages (``FluidSolver.stages``), then the
        coupler's (``Coupler.post_fluid_stages``). ``t`` reaches no kernel argument, so the
        stages can be captured as they are."""
        out = []
        if self.coupler is not None:
            out.append(("geometry", lambda: self.coupler.pre_fluid(dt, t, upload_pose=upload_pose)))
        if self.burners:  # fuel in at a constant rate; ``_ignite`` opens and closes the gates
            out.append(("burners", lambda: [b.inject(dt) for b in self.burners.values()]))
        out += self.fluid.stages(dt)
        if self.coupler is not None:
            out += self.coupler.post_fluid_stages(dt, t)
        return out

    def _ignite(self, t: float) -> None:
        """The ignition sources active at time t [s] (launches decided on the host clock)."""
        for ig in self.scene.ignition.values():
            if ig.start <= t <= ig.end:
                lo = tuple(c - s / 2 for c, s in zip(ig.center, ig.size))
                hi = tuple(c + s / 2 for c, s in zip(ig.center, ig.size))
                self.fluid.apply_hot_region(lo, hi, ig.temperature)
                if ig.solid_temperature is not None and self.coupler is not None:
                    self.coupler.apply_hot_region(lo, hi, ig.solid_temperature)
        for name, b in self.scene.burner.items():  # the burners' windows (the gates of their stage)
            self.burners[name].switch(b.flowing(t), b.piloted(t))

    def _prepare_replay(self, dt: float, t: float) -> None:
        """Host -> device only, outside the graph: scripted poses, reinitialisation flags."""
        if self.coupler is not None:
            self.coupler.upload_poses(t, scripted_only=True)
        for body in self.bodies.values():
            body.auto_reinitialize = False  # (again: a checkpoint may have restored it)
            body.plan_reinitialize(dt)

    def _launch_substep(self, dt: float, t: float, upload_pose: bool) -> None:
        """The launches of one substep after ignition (captured as they are)."""
        for _, run in self.substep_stages(dt, t, upload_pose):
            run()

    def _capture_substep(self, dt: float, t: float):
        """Capture the substep of this dt (recording runs nothing; the caller replays it). If the
        device cannot capture it, warn, turn ``capture`` off and return None."""
        counted = self.coupler.substeps if self.coupler is not None else 0
        try:
            with wp.ScopedCapture(device=self.device) as cap:
                self._launch_substep(dt, t, False)
        except Exception as e:  # e.g. a driver without conditional graph nodes (CUDA < 12.4)
            import warnings

            warnings.warn(f"firesim: capturing the substep as a graph failed on {self.device} ({e}); "
                          f"substeps run directly", RuntimeWarning, stacklevel=3)
            self.capture = False
            for body in self.bodies.values():
                body.auto_reinitialize = True
            return None
        finally:
            if self.coupler is not None:
                self.coupler.substeps = counted  # host-side count: the replays add to it
        self._graphs[dt] = cap.graph
        return cap.graph

    def advance_frame(self) -> dict:
        """Simulate one frame; returns its record (substeps, wall time, statistics)."""
        start = _time.perf_counter()
        n = self.substep_count()
        dt = self.scene.frame_dt / n
        frame_end = (self.frame + 1) * self.scene.frame_dt
        for _ in range(n):
            self.substep(dt)
        wp.synchronize_device(self.device)
        substeps_wall = _time.perf_counter() - start  # the substeps alone (sim/bench/wholerun.py)
        if self.coupler is not None:  # parts that came apart this frame: light ones leave as gas, heavy ones fall
            self._add_pieces(self.coupler.decompose(self.scene.rigid.min_part_mass, dt))
        self.time = frame_end  # no drift from summing dt
        self.frame += 1
        self.substeps_total += n
        wp.synchronize_device(self.device)
        record = {"index": self.frame, "time": self.time, "substeps": n,
                  "substeps_limited": self.substeps_wanted > n, "wall_s": _time.perf_counter() - start,
                  "substeps_wall_s": substeps_wall}
        record.update(self.stats())
        return record

    def _add_pieces(self, names) -> None:
        """Pieces that split off (``Coupler.split_off``) become bodies of the run; the substep's
        graphs, captured for the old set of solids, are dropped."""
        for n in names:
            self.bodies[n] = self.coupler.solids[n].body
        if names:
            self._graphs.clear()

    def structure(self) -> dict:
        """What a checkpoint must know beyond ``states()`` to rebuild this run's parts: the pieces
        that split off and the free solids' collision boxes (``Coupler.structure``); {} without
        solids."""
        return self.coupler.structure() if self.coupler is not None else {}

    def rebuild(self, structure: dict) -> None:
        """Before a checkpoint is restored into a fresh simulation: recreate the pieces and the
        rigid world ``structure`` describes, so that ``states()`` matches the saved one."""
        if self.coupler is not None and structure:
            self._add_pieces(self.coupler.rebuild(structure))

    # -- reading ----------------------------------------------------------------------------------
    def stats(self) -> dict:
        """Frame statistics (host reads, once per frame). Keys that do not apply are None."""
        fs = self.fluid.stats()
        fluid = {
            "max_temperature": fs.get("max_temperature"),
            "max_divergence": fs.get("max_divergence"),
            "pressure_iterations": fs.get("pressure_iterations"),
            "pressure_residual": fs.get("pressure_residual"),
            "fuel_total": fs.get("fuel_total"),
            "smoke_total": fs.get("smoke_total"),
            "top_max_temperature": fs.get("top_max_temperature"),
            "fuel_injected_total": None,
        }
        solids = {}
        if self.coupler is not None:
            cs = self.coupler.stats()
            fluid["fuel_injected_total"] = cs["fuel_injected_total"]
            solids = cs["solids"]
        return {"fluid": fluid, "solids": solids}

    def fields(self) -> dict:
        """Cell-centred world-space fields as numpy arrays: density, temperature, flame, fuel,
        velocity (nx, ny, nz, 3) [m/s]."""
        f = self.fluid
        out = {"density": f.density.numpy(), "temperature": f.temperature.numpy(), "flame": f.flame.numpy(),
               "fuel": f.fuel.numpy()}
        u, v, w = f.u.numpy(), f.v.numpy(), f.w.numpy()
        out["velocity"] = np.stack([0.5 * (u[1:] + u[:-1]), 0.5 * (v[:, 1:] + v[:, :-1]),
                                    0.5 * (w[:, :, 1:] + w[:, :, :-1])], axis=-1)
        return out

    def states(self) -> dict:
        """name -> typed state of every part ("fluid", "solid:NAME", "coupling", "coupling:NAME"):
        exactly what a checkpoint saves (``sim.checkpoint``)."""
        out = {"fluid": self.fluid.state}
        for name, b in self.bodies.items():
            out[f"solid:{name}"] = b.state
        if self.coupler is not None:
            out.update(self.coupler.states())
        return out

    def checked_arrays(self) -> dict:
        """What the per-frame NaN/Inf test inspects: the states and the fluid's scratch (a blow-up
        shows there first)."""
        out = self.states()
        out["fluid.scratch"] = self.fluid.scratch
        return out

    def restored(self) -> None:
        """After a checkpoint restored ``states()``: refresh what is derived from them."""
        if self.coupler is not None:
            self.coupler.restored()
