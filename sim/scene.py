"""Scene files: one TOML file describes a whole run.

The scene is a tree of dataclasses. The sections that belong to the run itself (domain, time,
ignition, output) are defined here; the physics sections reuse the parameter dataclasses of the
packages that own them (``fluid.FluidParams``, ``solid.SolidMaterial``, ``solid.ShapeSpec``,
``coupling.ffd.FFDParams``), so a parameter is declared, bounded and documented exactly once.

Use :func:`load_scene` (file + ``--set`` overrides) or :func:`scene_from_dict`.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from typing import Optional

from coupling.ffd.params import FFDParams
from fluid.grid import BOUNDARY_KINDS, FACES
from fluid.params import DEFAULT_AMBIENT_TEMPERATURE, DEFAULT_GRAVITY, FluidParams
from solid.params import RigidParams, ShapeSpec, SolidMaterial
from solid.pose import HELD_ENDS, POSE_KINDS

from .schema import MAX_NESTING, NAME_PATTERN, NAME_RULE, SceneError, build, locate, nesting_error, text_nesting_error

GRID_NAMES = ("density", "temperature", "flame", "fuel", "velocity", "levelset", "char")
"""The VDB grids ``output.grids`` chooses from: the gas fields, and per solid its world-space level set
(``levelset``: grid NAME) and char fraction (``char``: grid ``char_NAME``)."""
BURNER_SHAPES = ("disc", "box")
"""The shapes of ``[burner.NAME]``: those of ``fluid.sources.BURNER_SHAPES`` (a test checks that they
agree; that module compiles Warp kernels, which loading a scene must not import)."""
MAX_LENGTH = 1.0e4
"""Largest domain edge and farthest domain origin [m] (10 km): beyond, float32 positions cannot
resolve a cell."""
MAX_GRAVITY = 1.0e3
"""Largest gravity component [m/s^2] (about 100 g)."""
DEFAULT_MAX_TEMPERATURE = 5000.0
"""``domain.max_temperature`` [K]: well above any flame (about 2300 K in air), far below a blow-up."""


def _f(default, unit, doc, **kw):
    """A dataclass field with the metadata that the schema validates and documents."""
    meta = {"unit": unit, "doc": doc, **kw}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda d=default: copy.deepcopy(d), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass
class BoundaryConfig:
    """Boundary condition of each domain face: ``open`` (air flows freely, pressure 0) or ``wall``."""

    x_min: str = _f("open", "", "boundary at the domain face of lowest x", choices=list(BOUNDARY_KINDS))
    x_max: str = _f("open", "", "boundary at the domain face of highest x", choices=list(BOUNDARY_KINDS))
    y_min: str = _f("open", "", "boundary at the domain face of lowest y", choices=list(BOUNDARY_KINDS))
    y_max: str = _f("open", "", "boundary at the domain face of highest y", choices=list(BOUNDARY_KINDS))
    z_min: str = _f("open", "", "boundary at the domain face of lowest z", choices=list(BOUNDARY_KINDS))
    z_max: str = _f("open", "", "boundary at the domain face of highest z", choices=list(BOUNDARY_KINDS))

    def as_dict(self) -> dict:
        return {f: getattr(self, f) for f in FACES}


@dataclass
class DomainConfig:
    """The world-space box that the fluid grid covers."""

    size: tuple[float, float, float] = _f((0.1, 0.1, 0.1), "m", "edge lengths of the domain box", gt=0.0,
                                          le=MAX_LENGTH)
    origin: tuple[float, float, float] = _f((0.0, 0.0, 0.0), "m", "world position of the domain's lowest corner",
                                            ge=-MAX_LENGTH, le=MAX_LENGTH)
    resolution: int = _f(32, "cells", "cells along the longest edge; cells are cubes, so the other edges get "
                         "round(size / cell) cells", ge=8, le=1024)
    gravity: tuple[float, float, float] = _f(DEFAULT_GRAVITY, "m/s^2",
                                             "gravity vector; 'up' is wherever it does not point",
                                             ge=-MAX_GRAVITY, le=MAX_GRAVITY)
    ambient_temperature: float = _f(DEFAULT_AMBIENT_TEMPERATURE, "K", "temperature of the still air and of inflow", gt=0.0)
    max_temperature: float = _f(DEFAULT_MAX_TEMPERATURE, "K", "physical ceiling: a gas or solid temperature above it "
                                "stops the run at that frame, as a NaN does (exit code 1); every temperature the "
                                "scene sets (ambient, igniters, burners, flames, initial) must lie below it",
                                gt=0.0, le=1.0e5)
    boundary: BoundaryConfig = field(default_factory=BoundaryConfig, metadata={"unit": "", "doc": "face conditions"})

    def cell_size(self) -> float:
        return max(self.size) / self.resolution

    def grid_shape(self) -> tuple[int, int, int]:
        dx = self.cell_size()
        return tuple(max(4, int(round(s / dx))) for s in self.size)  # type: ignore[return-value]


@dataclass
class TimeConfig:
    """Frames and the CFL-bounded substeps inside each frame."""

    fps: float = _f(30.0, "1/s", "frames per simulated second (at least one frame every 100 s)", ge=0.01, le=1000.0)
    frames: int = _f(30, "", "number of frames to simulate", ge=1, le=100000)
    cfl: float = _f(1.0, "", "CFL number: a substep moves the fastest air by at most cfl cells", gt=0.0, le=10.0)
    max_dt: Optional[float] = _f(None, "s", "longest substep: each frame has at least ceil(frame time / max_dt) "
                                 "substeps, whatever the air speed (null: no bound); halving it halves the step "
                                 "where it governs", gt=0.0)
    min_substeps: int = _f(1, "", "fewest substeps per frame", ge=1, le=10000)
    max_substeps: int = _f(8, "", "most substeps per frame: the count from cfl and max_dt is clamped to "
                           "this (a bound against a runaway flow; where it binds, dt is longer than cfl and "
                           "max_dt ask for)", ge=1, le=10000)

    def __post_init__(self):
        if self.max_substeps < self.min_substeps:
            raise ValueError(f"max_substeps ({self.max_substeps}) is below min_substeps ({self.min_substeps})")

    def wanted_substeps(self, frame_dt: float, umax: float, dx: float) -> int:
        """Substeps that ``cfl`` and ``max_dt`` ask for in a frame of ``frame_dt`` [s] with the
        fastest motion ``umax`` [m/s] on cells of ``dx`` [m] (before ``min/max_substeps``)."""
        n = math.ceil(frame_dt * umax / (self.cfl * dx)) if umax > 0 else 1
        if self.max_dt is not None:
            n = max(n, math.ceil(frame_dt / self.max_dt - 1e-9))
        return int(n)

    def substeps(self, frame_dt: float, umax: float, dx: float) -> int:
        """``wanted_substeps`` clamped to [min_substeps, max_substeps]."""
        return int(min(max(self.wanted_substeps(frame_dt, umax, dx), self.min_substeps), self.max_substeps))


@dataclass
class Keyframe:
    """One keyframe of a scripted pose."""

    time: float = _f(0.0, "s", "time of the keyframe", ge=0.0)
    position: tuple[float, float, float] = _f((0.0, 0.0, 0.0), "m", "world position of the local origin")
    rotation: tuple[float, float, float, float] = _f((1.0, 0.0, 0.0, 0.0), "deg",
                                                     "rotation as axis x, y, z and angle in degrees")


@dataclass
class PoseConfig:
    """Rigid placement of a solid's local frame in the world: x_world = R x_local + t."""

    kind: str = _f("fixed", "", "fixed, held (fixed, and the FFD lattice is anchored at held_end), scripted, or "
                   "free (a rigid body: gravity, the gas and contacts move it; see [rigid])",
                   choices=list(POSE_KINDS))
    position: tuple[float, float, float] = _f((0.0, 0.0, 0.0), "m", "world position of the local origin")
    rotation: tuple[float, float, float, float] = _f((1.0, 0.0, 0.0, 0.0), "deg",
                                                     "rotation as axis x, y, z and angle in degrees")
    held_end: str = _f("tail", "", "for kind = held: the end that is held (tail is local x = 0)",
                       choices=list(HELD_ENDS))
    keyframes: list[Keyframe] = _f([], "", "for kind = scripted: keyframes, linear in position, slerp in rotation")
    velocity: tuple[float, float, float] = _f((0.0, 0.0, 0.0), "m/s", "for kind = free: initial velocity of the "
                                              "centre of mass", ge=-1.0e3, le=1.0e3)
    angular_velocity: tuple[float, float, float] = _f((0.0, 0.0, 0.0), "rad/s", "for kind = free: initial angular "
                                                      "velocity, world axes", ge=-1.0e4, le=1.0e4)

    def __post_init__(self):
        for key in ("velocity", "angular_velocity"):
            if self.kind != "free" and any(v != 0.0 for v in getattr(self, key)):
                raise ValueError(f"{key}: an initial velocity is for kind = free (this pose is {self.kind!r})")
        if self.kind == "scripted" and len(self.keyframes) < 1:
            raise ValueError("keyframes: a scripted pose needs at least one keyframe")
        ax = self.rotation[:3]
        if math.sqrt(sum(a * a for a in ax)) == 0.0:
            raise ValueError("rotation: the rotation axis must not be zero")


@dataclass
class SolidConfig:
    """One burning solid: its shape and material in its own local space, its pose, its proxy lattice."""

    shape: ShapeSpec = field(default_factory=ShapeSpec, metadata={"unit": "", "doc": "shape primitive or mesh"})
    material: SolidMaterial = field(default_factory=SolidMaterial, metadata={"unit": "", "doc": "material"})
    head_material: Optional[SolidMaterial] = field(
        default=None, metadata={"unit": "", "doc": "material of a match head (null: the stick's material)"})
    cell_size: float = _f(0.0005, "m", "edge of the solid's local grid cells (independent of the fluid grid)",
                          gt=0.0)
    initial_temperature: Optional[float] = _f(None, "K", "initial solid temperature (null: ambient)", gt=0.0)
    pose: PoseConfig = field(default_factory=PoseConfig, metadata={"unit": "", "doc": "rigid pose"})
    ffd: FFDParams = field(default_factory=FFDParams, metadata={"unit": "", "doc": "FFD proxy; keys not given "
                                                                "here come from the scene's [ffd] table"})


@dataclass
class IgnitionConfig:
    """A hot region of gas: the igniter (a lighter's flame, a hot wire)."""

    center: tuple[float, float, float] = _f((0.0, 0.0, 0.0), "m", "world centre of the hot box")
    size: tuple[float, float, float] = _f((0.01, 0.01, 0.01), "m", "edge lengths of the hot box", gt=0.0)
    temperature: float = _f(1500.0, "K", "gas inside is held at least this hot", gt=0.0)
    solid_temperature: Optional[float] = _f(None, "K", "solid surface inside is held at least this hot (a flame "
                                           "touching it); null: the region heats only the gas", gt=0.0)
    start: float = _f(0.0, "s", "time the igniter turns on", ge=0.0)
    end: float = _f(0.5, "s", "time the igniter turns off", ge=0.0)

    def __post_init__(self):
        if self.end < self.start:
            raise ValueError(f"end ({self.end}) is before start ({self.start})")


@dataclass
class BurnerConfig:
    """A gas burner: fuel gas injected at a constant heat release rate (a fire-science burner).

    The fuel mass rate is ``heat_release_rate / fluid.heat_of_combustion`` [kg/s], spread over the
    gas cells the burner covers by each cell's share of its volume (exact in total, also for a
    burner smaller than a cell). The model has no flame speed, so a burner without a pilot is not
    lit by anything; the pilot holds its cells above ``fluid.ignition_temperature``."""

    shape: str = _f("disc", "", "disc: a horizontal disc perpendicular to the gravity vector, its outlet at "
                    "center, the fuel entering the layer of thickness above it (along -gravity); box: an "
                    "axis-aligned box of size around center, the fuel entering its volume",
                    choices=list(BURNER_SHAPES))
    center: tuple[float, float, float] = _f((0.0, 0.0, 0.0), "m", "world centre of the disc's outlet, or of the box")
    diameter: Optional[float] = _f(None, "m", "disc: its diameter (required for a disc)", gt=0.0)
    size: Optional[tuple[float, float, float]] = _f(None, "m", "box: its edge lengths (required for a box)", gt=0.0)
    thickness: Optional[float] = _f(None, "m", "disc: depth of the injection layer along -gravity (null: one "
                                    "fluid cell)", gt=0.0)
    heat_release_rate: float = _f(1000.0, "W", "heat released when all the injected fuel burns; the fuel "
                                  "mass rate is heat_release_rate / fluid.heat_of_combustion", gt=0.0)
    start: float = _f(0.0, "s", "time the fuel starts to flow (on for the substeps that begin in [start, end))",
                      ge=0.0)
    end: Optional[float] = _f(None, "s", "time the fuel stops (null: never)", ge=0.0)
    fuel_temperature: Optional[float] = _f(None, "K", "temperature of the injected fuel gas, mixed into each "
                                           "cell by mass (null: domain.ambient_temperature)", gt=0.0)
    pilot: Optional[float] = _f(None, "s", "how long after start the pilot holds the burner's cells (those at least "
                                "about half covered) at least at pilot_temperature (0: no pilot; null: while "
                                "the fuel flows)", ge=0.0)
    pilot_temperature: Optional[float] = _f(None, "K", "the pilot's temperature, above fluid.ignition_temperature "
                                            "(null: fluid.ignition_temperature + 100 K)", gt=0.0)

    def __post_init__(self):
        if self.shape == "disc":
            if self.diameter is None:
                raise ValueError("a disc burner needs a diameter [m]")
            if self.size is not None:
                raise ValueError("size is for box burners; a disc burner takes diameter (and thickness)")
        else:
            if self.size is None:
                raise ValueError("a box burner needs its size (edge lengths [m])")
            if self.diameter is not None or self.thickness is not None:
                key = "diameter" if self.diameter is not None else "thickness"
                raise ValueError(f"{key} is for disc burners; a box burner takes size")
        if self.end is not None and self.end < self.start:
            raise ValueError(f"end ({self.end}) is before start ({self.start})")

    def extent(self):
        """The disc's diameter or the box's edge lengths [m]."""
        return self.diameter if self.shape == "disc" else self.size

    def flowing(self, t: float) -> bool:
        """Whether fuel flows in the substep that begins at time ``t`` [s]."""
        return self.start <= t and (self.end is None or t < self.end)

    def piloted(self, t: float) -> bool:
        """Whether the pilot holds the burner's cells in the substep that begins at ``t`` [s]."""
        return self.flowing(t) and (self.pilot is None or t < self.start + self.pilot)


@dataclass
class OutputConfig:
    """What each frame writes."""

    directory: str = _f("", "", "output directory, a relative path below the working directory without '..' "
                        "(empty: out/<scene name>; --out chooses any other)")
    grids: list[str] = _f(list(GRID_NAMES), "", "grids written to the VDB frames", choices=list(GRID_NAMES))
    vdb: bool = _f(True, "", "write one OpenVDB file per frame")
    mesh_format: list[str] = _f(["ply", "vtp"], "", "mesh files per solid per frame", choices=["ply", "vtp"])
    every: int = _f(1, "", "write files every N-th frame (statistics are kept for every frame)", ge=1)
    checkpoint_every: int = _f(1, "", "write a resumable checkpoint every N-th frame", ge=1)


@dataclass
class Scene:
    """A whole run."""

    name: str = _f("", "", f"scene name, used in the output's file names: {NAME_RULE} (empty: the file "
                   "name without .toml, other characters replaced by '_' and cut to 64)")
    device: str = _f("cpu", "", "Warp device: cpu, cuda or cuda:N")
    seed: int = _f(0, "", "random seed (for any randomised initial state)", ge=0)
    domain: DomainConfig = field(default_factory=DomainConfig, metadata={"unit": "", "doc": ""})
    time: TimeConfig = field(default_factory=TimeConfig, metadata={"unit": "", "doc": ""})
    fluid: FluidParams = field(default_factory=FluidParams, metadata={"unit": "", "doc": ""})
    ffd: FFDParams = field(default_factory=FFDParams, metadata={"unit": "", "doc": "defaults for every solid's ffd"})
    solids: dict[str, SolidConfig] = _f({}, "", "the burning solids, keyed by name")
    ignition: dict[str, IgnitionConfig] = _f({}, "", "hot regions, keyed by name")
    burner: dict[str, BurnerConfig] = _f({}, "", "gas burners, keyed by name")
    rigid: RigidParams = field(default_factory=RigidParams, metadata={"unit": "", "doc": "contacts and forces of the "
                                                                      "solids whose pose is free"})
    output: OutputConfig = field(default_factory=OutputConfig, metadata={"unit": "", "doc": ""})

    # not part of the file: where the scene came from
    source: Optional[str] = field(default=None, init=False, repr=False)
    base_dir: str = field(default=".", init=False, repr=False)

    def __post_init__(self):
        if self.name and not NAME_PATTERN.fullmatch(self.name):
            shown = self.name if len(self.name) <= 40 else self.name[:40] + "..."
            raise ValueError(f"name {shown!r} is not {NAME_RULE} (it names the output files: no paths)")
        if not (self.device == "cpu" or self.device == "cuda" or
                (self.device.startswith("cuda:") and self.device[5:].isdigit() and len(self.device) <= 9)):
            raise ValueError(f"device {self.device!r} is not cpu, cuda or cuda:N")

    @property
    def frame_dt(self) -> float:
        return 1.0 / self.time.fps


def to_dict(obj):
    """The resolved scene (all defaults filled in) as plain TOML/JSON-able data."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    return obj


def parse_override(text: str) -> tuple[list, object]:
    """``key.path=value`` -> (path, value); the value is read as TOML (a bare word is a string)."""
    shown = text if len(text) <= 80 else text[:80] + "..."
    if "=" not in text:
        raise SceneError(f"--set {shown!r}: expected key.path=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not p for p in key.split(".")):
        raise SceneError(f"--set {shown!r}: empty key")
    parts = key.split(".")
    if len(parts) > MAX_NESTING:
        raise SceneError(f"--set {shown!r}: the key has {len(parts)} parts; tables nest at most {MAX_NESTING} deep")
    raw = raw.strip()
    err = text_nesting_error(raw)
    if err is not None:
        raise SceneError(f"--set {shown!r}: {err.detail}")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    except RecursionError:  # not reached after the scan above; a backstop
        raise SceneError(f"--set {shown!r}: the value nests too deep to read") from None
    return parts, value


def apply_overrides(data: dict, overrides) -> dict:
    err = nesting_error(data)
    if err is not None:
        raise err
    data = copy.deepcopy(data)
    for text in overrides or ():
        path, value = parse_override(text)
        node = data
        for i, p in enumerate(path[:-1]):
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            if not isinstance(nxt, dict):
                raise SceneError(f"--set {text!r}: {'.'.join(path[:i + 1])} is a value, not a table")
            node = nxt
        node[path[-1]] = value
    err = nesting_error(data, source="--set")
    if err is not None:
        raise err
    return data


def _merge_ffd(data: dict) -> dict:
    """Each solid's ffd table is the scene's [ffd] table with the solid's own keys on top."""
    base = data.get("ffd", {})
    if not isinstance(base, dict) or not isinstance(data.get("solids", {}), dict):
        return data
    data = copy.deepcopy(data)
    for name, s in data.get("solids", {}).items():
        if isinstance(s, dict):
            own = s.get("ffd", {})
            if isinstance(own, dict):
                s["ffd"] = {**base, **own}
    return data


def scene_from_dict(data: dict, *, text: Optional[str] = None, source: Optional[str] = None,
                    base_dir: str = ".") -> Scene:
    """Validate parsed scene data; raises SceneError naming the key, the value and the line."""
    if not isinstance(data, dict):
        raise SceneError(f"a scene is a table of keys, not {type(data).__name__}", source=source)
    err = nesting_error(data, source=source)
    if err is not None:
        raise err
    scene = build(Scene, _merge_ffd(data), text=text, source=source)
    scene.source = source
    scene.base_dir = base_dir
    _check_scene(scene, text, source)
    return scene


GAS_GRIDS = ("density", "temperature", "flame", "fuel", "velocity")
"""The VDB grids of the gas; a solid's grids are NAME and char_NAME beside them."""
NOT_SET_TEMPERATURES = ("activation_temperature", "max_temperature")
"""Fields in K named ``*temperature`` that are not temperatures the scene sets: E/R of the
Arrhenius law (an energy), and the ceiling itself."""


def _set_temperatures(scene: Scene):
    """(key path, value [K]) of every temperature the scene sets: fields in K whose name ends in
    ``temperature`` (ambient, igniters, burners, initial, flames, ignition and pyrolysis points),
    found by walking the scene's dataclasses without recursion."""
    stack = [(scene, ())]
    while stack:
        obj, path = stack.pop()
        for f in dataclasses.fields(obj):
            if not f.init:
                continue
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v):
                stack.append((v, path + (f.name,)))
            elif isinstance(v, dict):
                stack.extend((item, path + (f.name, k)) for k, item in v.items() if dataclasses.is_dataclass(item))
            elif (f.metadata.get("unit") == "K" and f.name.endswith("temperature")
                  and f.name not in NOT_SET_TEMPERATURES and isinstance(v, (int, float)) and not isinstance(v, bool)):
                yield path + (f.name,), float(v)


def _box_overlaps(lo, hi, blo, bhi) -> bool:
    return all(h > a and l < b for l, h, a, b in zip(lo, hi, blo, bhi))


def solid_world_boxes(scene: Scene, name: str, cfg: SolidConfig) -> list:
    """World bounding boxes [(lo, hi)] [m] of solid ``name``'s rest shape at its pose's keyframe
    times (one box for a fixed or held pose): the corners of its local bounds, posed."""
    import numpy as np

    from solid.pose import Pose
    from solid.shapes import shape_bounds

    lo, hi = shape_bounds(cfg.shape.resolved(scene.base_dir))
    corners = np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(3, -1).T
    pose = Pose.from_spec(cfg.pose)
    boxes = []
    for t in pose.times:
        w = pose.transform(corners, float(t))
        boxes.append((w.min(axis=0), w.max(axis=0)))
    return boxes


def _domain_box(scene: Scene):
    d = scene.domain
    return list(d.origin), [o + s for o, s in zip(d.origin, d.size)]


def _fmt_box(lo, hi) -> str:
    return f"[{', '.join(f'{x:.4g}' for x in lo)}] .. [{', '.join(f'{x:.4g}' for x in hi)}]"


def _check_scene(scene: Scene, text, source):
    """Checks that need more than one key: names, files on disk, temperatures below the ceiling,
    solids and ignition inside the domain, burners."""
    def error(msg, path):
        return SceneError(msg, path=path, source=source, line=locate(text, path))

    out = scene.output.directory
    if out:
        parts = re.split(r"[\\/]", out)
        if os.path.isabs(out) or out.startswith("~") or ".." in parts or "\0" in out or len(out) > 1024:
            raise error("must be a relative path below the working directory, without '..' (the scene file "
                        "chooses no other place; pass --out for one)", ("output", "directory"))
    for name in scene.solids:
        if name in GAS_GRIDS or name.startswith("char_"):
            raise error(f"a solid may not be named {name!r}: its VDB grids are NAME and char_NAME, beside the "
                        f"gas grids {', '.join(GAS_GRIDS)}", ("solids", name))
    for name, s in scene.solids.items():
        if s.shape.kind == "mesh":
            p = s.shape.path
            full = p if os.path.isabs(p) else os.path.join(scene.base_dir, p)
            path = ("solids", name, "shape", "path")
            if "\0" in p or not os.path.isfile(full):
                raise error(f"mesh file not found: {full!r}" if "\0" in p else f"mesh file not found: {full}", path)
            from solid.shapes import MeshError, load_mesh

            try:  # empty, unreadable or open meshes are refused before anything runs
                load_mesh(full, s.shape.mesh_scale)
            except MeshError as e:
                raise error(str(e), path) from None
    ceiling = scene.domain.max_temperature
    for path, value in sorted(_set_temperatures(scene)):
        if not value < ceiling:
            raise error(f"{value:g} K is not below domain.max_temperature = {ceiling:g} K, the ceiling at which a run "
                        f"stops (raise domain.max_temperature if this is meant)", path)
    dlo, dhi = _domain_box(scene)
    for name, cfg in scene.solids.items():
        try:
            boxes = solid_world_boxes(scene, name, cfg)
        except ValueError as e:  # a pose the solid package refuses (a keyframe's zero rotation axis)
            raise error(str(e), ("solids", name, "pose")) from None
        size = [h - l for h, l in zip(dhi, dlo)]
        lo, hi = boxes[0]
        for ax in range(3):
            if hi[ax] - lo[ax] > size[ax] * (1 + 1e-9):
                raise error(f"the solid is {hi[ax] - lo[ax]:.4g} m along {'xyz'[ax]} (posed), larger than the domain's "
                            f"{size[ax]:.4g} m: it cannot fit inside", ("solids", name, "shape"))
        if not any(_box_overlaps(lo, hi, dlo, dhi) for lo, hi in boxes):
            raise error(f"the solid (world box {_fmt_box(*boxes[0])} m) lies entirely outside the domain "
                        f"{_fmt_box(dlo, dhi)} m", ("solids", name, "pose", "position"))
    _check_rigid(scene, error)
    for name, ig in scene.ignition.items():
        lo = [c - s / 2 for c, s in zip(ig.center, ig.size)]
        hi = [c + s / 2 for c, s in zip(ig.center, ig.size)]
        if any(h <= a or l >= b for l, h, a, b in zip(lo, hi, dlo, dhi)):
            path = ("ignition", name, "center")
            raise SceneError(f"the hot region {lo} .. {hi} lies outside the domain {list(dlo)} .. {dhi}",
                             path=path, source=source, line=locate(text, path))
    for name, b in scene.burner.items():
        _check_burner(scene, name, b, text, source)


def _check_rigid(scene: Scene, error) -> None:
    """The ground plane needs a gravity to lie across, and a free solid must start above it (the
    corners of its posed local bounds)."""
    gh = scene.rigid.ground_height
    if gh is None:
        return
    g = scene.domain.gravity
    gn = math.sqrt(sum(c * c for c in g))
    if gn == 0.0:
        raise error("the ground plane lies across gravity ({x : x . up = ground_height}, up = -gravity), and "
                    "domain.gravity is zero", ("rigid", "ground_height"))
    up = [-c / gn for c in g]
    for name, cfg in scene.solids.items():
        if cfg.pose.kind != "free":
            continue
        lo, hi = solid_world_boxes(scene, name, cfg)[0]
        corners = [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        lowest = min(sum(c * u for c, u in zip(p, up)) for p in corners)
        if lowest < gh:
            raise error(f"the free solid starts {gh - lowest:.4g} m below the ground plane (its lowest point is at "
                        f"{lowest:.4g} m along up, the ground at rigid.ground_height = {gh:g} m): place it above",
                        ("solids", name, "pose", "position"))


def scene_warnings(scene: Scene, frames: Optional[int] = None) -> list:
    """What is allowed but probably not meant, as lines naming the key: a solid partly outside the
    domain, an igniter that touches no solid (in a scene with solids), an igniter or burner that
    turns on only after the run's last frame (``frames``, default ``time.frames``)."""
    out = []
    frames = frames or scene.time.frames
    end = frames / scene.time.fps
    dlo, dhi = _domain_box(scene)
    boxes = {}
    for name, cfg in scene.solids.items():
        boxes[name] = solid_world_boxes(scene, name, cfg)
        lo, hi = boxes[name][0]
        if any(l < a or h > b for l, h, a, b in zip(lo, hi, dlo, dhi)):
            out.append(f"solids.{name}: part of the solid (world box {_fmt_box(lo, hi)} m) lies outside the domain "
                       f"{_fmt_box(dlo, dhi)} m; the gas there is not simulated")
    for name, ig in scene.ignition.items():
        lo = [c - s / 2 for c, s in zip(ig.center, ig.size)]
        hi = [c + s / 2 for c, s in zip(ig.center, ig.size)]
        if ig.start >= end:
            out.append(f"ignition.{name}.start: the igniter turns on at {ig.start:g} s, when the run has ended "
                       f"({frames} frames at {scene.time.fps:g} fps = {end:g} s): it never acts")
        if boxes and not any(_box_overlaps(lo, hi, blo, bhi) for bs in boxes.values() for blo, bhi in bs):
            out.append(f"ignition.{name}: the hot box {_fmt_box(lo, hi)} m touches no solid: it heats only the gas")
    for name, b in scene.burner.items():
        if b.start >= end:
            out.append(f"burner.{name}.start: the burner turns on at {b.start:g} s, when the run has ended "
                       f"({frames} frames at {scene.time.fps:g} fps = {end:g} s): it never acts")
    return out


def _check_burner(scene: Scene, name: str, b: BurnerConfig, text, source):
    """A burner lies inside the domain, a disc has a gravity to lie across, the pilot lights."""
    def error(msg, key):
        path = ("burner", name, key)
        return SceneError(msg, path=path, source=source, line=locate(text, path))

    d, fl = scene.domain, scene.fluid
    if not fl.heat_of_combustion > 0.0:
        raise error("a burner's fuel rate is heat_release_rate / fluid.heat_of_combustion, which is 0 here",
                    "heat_release_rate")
    if b.pilot_temperature is not None and not b.pilot_temperature > fl.ignition_temperature:
        raise error(f"{b.pilot_temperature} K does not light the fuel: it must exceed fluid.ignition_temperature "
                    f"= {fl.ignition_temperature} K", "pilot_temperature")
    g = math.sqrt(sum(c * c for c in d.gravity))
    if b.shape == "disc" and g == 0.0:
        raise error("a disc burner lies perpendicular to gravity, and domain.gravity is zero (use a box)", "shape")
    # the region's bounding box (as fluid.sources.burner_bounds computes it) inside the domain
    c = b.center
    if b.shape == "box":
        lo = [ci - s / 2 for ci, s in zip(c, b.size)]
        hi = [ci + s / 2 for ci, s in zip(c, b.size)]
    else:
        up = [-x / g for x in d.gravity]
        h = d.cell_size() if b.thickness is None else b.thickness
        reach = [b.diameter / 2 * math.sqrt(max(1.0 - u * u, 0.0)) for u in up]
        lo = [min(ci, ci + h * u) - r for ci, u, r in zip(c, up, reach)]
        hi = [max(ci, ci + h * u) + r for ci, u, r in zip(c, up, reach)]
    dlo = list(d.origin)
    dhi = [o + n * d.cell_size() for o, n in zip(d.origin, d.grid_shape())]  # the grid's cells
    tol = 1e-9 * max(d.cell_size(), 1.0)
    if any(l < a - tol or h > e + tol for l, h, a, e in zip(lo, hi, dlo, dhi)):
        raise error(f"the burner's region {[round(x, 9) for x in lo]} .. {[round(x, 9) for x in hi]} [m] reaches "
                    f"outside the domain {dlo} .. {dhi}", "center")


MAX_SCENE_BYTES = 16 * 1024 * 1024
"""A scene file is a few kB; a larger file than this is refused unread."""


def slug(text: str) -> str:
    """``text`` made a valid name (``schema.NAME_PATTERN``): other characters replaced by '_',
    cut to 64 characters; "scene" when nothing is left."""
    if NAME_PATTERN.fullmatch(text):
        return text
    s = re.sub(r"[^A-Za-z0-9_-]+", "_", text).strip("_")[:64]
    return s or "scene"


def load_scene(path: str, overrides=()) -> Scene:
    """Read, override and validate a scene file. Every user mistake raises SceneError."""
    try:
        found = os.path.isfile(path)
    except (ValueError, TypeError):  # a NUL in the path
        found = False
    if not found:
        raise SceneError(f"scene file not found: {path!r}" if "\0" in str(path) else f"scene file not found: {path}")
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_SCENE_BYTES + 1)
    except OSError as e:
        raise SceneError(f"cannot read the scene file: {e.strerror or e}", source=path) from None
    if len(raw) > MAX_SCENE_BYTES:
        raise SceneError(f"the file is larger than {MAX_SCENE_BYTES >> 20} MiB: not a scene file", source=path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SceneError(f"not UTF-8 text (byte {e.start})", source=path) from None
    err = text_nesting_error(text, source=path)
    if err is not None:
        raise err
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"TOML syntax error: {e}", source=path) from None
    except RecursionError:  # not reached after the scan above; a backstop
        raise SceneError("arrays or inline tables nest too deep to read", source=path) from None
    err = nesting_error(data, source=path)
    if err is not None:
        raise err
    data = apply_overrides(data, overrides)
    try:
        scene = scene_from_dict(data, text=text, source=path, base_dir=os.path.dirname(os.path.abspath(path)))
    except SceneError as e:
        # a mistake in an override is reported against the override, not a line of the file
        for o in reversed(list(overrides or ())):
            opath = tuple(parse_override(o)[0])
            n = min(len(opath), len(e.key_path))
            if n and tuple(str(p) for p in e.key_path[:n]) == opath[:n]:
                raise SceneError(e.detail, path=e.key_path, source=f"--set {o}") from None
        raise
    if not scene.name:
        scene.name = slug(os.path.splitext(os.path.basename(path))[0])
    return scene
