"""A USD stage per run (usd-core, the optional extra ``usd``): ``run.usda`` in the run directory.

Layout (stage units: metres, ``metersPerUnit`` = 1; time code = frame index, so
``timeCodesPerSecond`` = the output fps and a time code's time is index / fps [s]; start and end
time codes the first and last frame written)::

    /Run                          Xform (the default prim)
      /Run/Solids/NAME            Mesh per solid: time-sampled points [m], faceVertexCounts,
                                  faceVertexIndices, extent, velocities [m/s], primvars
                                  temperature [K] and char [0..1] (vertex interpolation)
      /Run/SolidFields/NAME       Volume per solid (purpose guide, not rendered by default): its
                                  level set (field ``levelset``, grid NAME) and char (``char``,
                                  grid char_NAME), where the VDB frames hold them
      /Run/Gas                    Volume: one OpenVDBAsset field per gas grid of the VDB frames
                                  (density, temperature, flame, fuel, velocity), filePath
                                  time-sampled to the frame files, fieldName the grid's name

``upAxis`` is the one of USD's two choices, Y or Z, most opposite gravity; where neither points
up at all (gravity along x, or up along -y or -z) it is Y, USD's default, the geometry is not
rotated, and the stage's ``customLayerData`` carries the scene's gravity [m/s^2].

The per-frame mesh data do not live in ``run.usda``: each frame's mesh is a small crate file
``meshes/NAME/NAME_0001.usdc`` beside the PLY and VTP files, and ``run.usda`` takes them in as USD
value clips (``clips``: asset paths, active clip and times per frame, and a clip manifest
``meshes/NAME/NAME_manifest.usda`` declaring the time-varying attributes). So the runner's update
after each frame writes one small clip per solid and rewrites a text file whose size grows by a
line per frame, not the whole animation; every file is written under a temporary name and
renamed, so a run killed at any moment leaves a stage that opens and holds the frames up to the
last one written. All asset paths are relative (``./vdb/...``, ``./meshes/...``): the run
directory can be moved. Clients (usdview, Houdini, Blender's USD importer, Omniverse) resolve
clips as ordinary time samples.
"""
from __future__ import annotations

import errno
import os
import re

import numpy as np

from .files import check_written, commit, remove_quietly, temp_path_with_extension, write_text

STAGE = "run.usda"
"""The stage's file name in the run directory."""

INSTALL_HINT = "USD's Python module (pxr) is not importable: pip install -e .[usd] (usd-core)"

GAS_FIELDS = ("density", "temperature", "flame", "fuel", "velocity")
"""The gas grids a VDB frame may hold, in the Volume's field order."""

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")


class USDUnavailable(RuntimeError):
    pass


def import_pxr():
    """(Usd, UsdGeom, UsdVol, Sdf, Vt, Gf), or USDUnavailable with install instructions."""
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdVol, Vt
    except ImportError:
        raise USDUnavailable(INSTALL_HINT) from None
    return Usd, UsdGeom, UsdVol, Sdf, Vt, Gf


def available() -> bool:
    try:
        import_pxr()
        return True
    except USDUnavailable:
        return False


def up_axis(gravity) -> str:
    """"Y" or "Z": USD's up axis most opposite ``gravity`` [m/s^2] (the larger component of -g);
    "Y" (USD's default) where neither points up (gravity along x, no gravity, or -g along -y/-z)."""
    g = np.asarray(gravity if gravity is not None else (0.0, -9.81, 0.0), dtype=float).reshape(3)
    up_y, up_z = -g[1], -g[2]
    if up_z > 0.0 and up_z > up_y:
        return "Z"
    return "Y"


def clip_path(name: str, index: int) -> str:
    """The run-relative path of solid ``name``'s mesh clip of frame ``index``."""
    return os.path.join("meshes", name, f"{name}_{index:04d}.usdc")


def manifest_path(name: str) -> str:
    """The run-relative path of solid ``name``'s clip manifest."""
    return os.path.join("meshes", name, f"{name}_manifest.usda")


def _asset(rel: str) -> str:
    """A run-relative path as an anchored USD asset path (``./a/b``)."""
    return "./" + rel.replace(os.sep, "/")


# -- the per-frame mesh clip ---------------------------------------------------------------------
def _declare_mesh(UsdGeom, Sdf, stage, prim_path):
    """A Mesh prim with the attributes firesim writes (types, interpolation), no values."""
    mesh = UsdGeom.Mesh.Define(stage, prim_path)
    mesh.CreatePointsAttr()
    mesh.CreateFaceVertexCountsAttr()
    mesh.CreateFaceVertexIndicesAttr()
    mesh.CreateExtentAttr()
    mesh.CreateVelocitiesAttr()
    pv = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    for name, doc in (("temperature", "solid surface temperature [K]"), ("char", "charred fraction, 0 virgin .. 1")):
        p = pv.CreatePrimvar(name, Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
        p.GetAttr().SetDocumentation(doc)
    return mesh


def write_mesh_clip(path: str, name: str, time_code: float, vertices, faces, temperature, char, velocity) -> None:
    """One frame of solid ``name``'s mesh as a clip layer (crate file ``path``): prim ``/NAME``
    with time samples at ``time_code`` (the frame index) of points [m], faceVertexCounts,
    faceVertexIndices, extent, velocities [m/s] and primvars temperature [K] and char [0..1].
    Written atomically (OSError on a failed write)."""
    Usd, UsdGeom, UsdVol, Sdf, Vt, Gf = import_pxr()
    v = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int32).reshape(-1, 3)
    n = len(v)
    layer = Sdf.Layer.CreateAnonymous(".usdc")
    stage = Usd.Stage.Open(layer)
    mesh = _declare_mesh(UsdGeom, Sdf, stage, f"/{name}")
    t = Usd.TimeCode(float(time_code))
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(v), t)
    mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(f), 3, dtype=np.int32)), t)
    mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(f.reshape(-1))), t)
    lo = v.min(axis=0) if n else np.zeros(3, np.float32)
    hi = v.max(axis=0) if n else np.zeros(3, np.float32)
    mesh.GetExtentAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), t)
    vel = np.asarray(velocity, dtype=np.float32).reshape(-1, 3) if velocity is not None else np.zeros((n, 3), np.float32)
    mesh.GetVelocitiesAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(vel)), t)
    pv = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    for key, a in (("temperature", temperature), ("char", char)):
        arr = np.zeros(n, np.float32) if a is None else np.asarray(a, dtype=np.float32).reshape(-1)
        pv.GetPrimvar(key).Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(arr)), t)
    _export(layer, path)


def write_clip_manifest(path: str, name: str) -> None:
    """Solid ``name``'s clip manifest: the time-varying attributes of ``/NAME``, declared."""
    Usd, UsdGeom, UsdVol, Sdf, Vt, Gf = import_pxr()
    layer = Sdf.Layer.CreateAnonymous(".usda")
    stage = Usd.Stage.Open(layer)
    _declare_mesh(UsdGeom, Sdf, stage, f"/{name}")
    write_text(path, layer.ExportToString())


def _export(layer, path: str) -> None:
    """A layer into ``path`` (format by extension) under a temporary name, checked, renamed."""
    tmp = temp_path_with_extension(path)
    try:
        try:
            ok = layer.Export(tmp)
        except RuntimeError as e:  # pxr.Tf.ErrorException: a failed write (a full disk, ulimit -f)
            check_written(tmp, path, writer="USD")  # names the cause where it is one of those
            lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
            raise OSError(errno.EIO, f"USD could not write the file ({lines[0][-160:] if lines else e})",
                          path) from None
        if not ok:
            raise OSError(errno.EIO, "USD could not write the file", path)
        check_written(tmp, path, writer="USD")
        commit(tmp, path)
    except BaseException:
        remove_quietly(tmp)
        raise


# -- the stage -----------------------------------------------------------------------------------
def _relative(run_dir: str, rel) -> str | None:
    """``rel`` (a path from run.json) when it is a relative path inside ``run_dir`` naming an
    existing file, else None."""
    if not isinstance(rel, str) or not rel or os.path.isabs(rel) or "\0" in rel:
        return None
    norm = os.path.normpath(rel)
    if norm.startswith(".."):
        return None
    root = os.path.realpath(run_dir)
    real = os.path.realpath(os.path.join(run_dir, norm))
    if os.path.commonpath([root, real]) != root or not os.path.isfile(real):
        return None
    return norm


def stage_frames(run_dir: str, manifest: dict, frames=None):
    """What the stage shows: (solid name -> [(index, clip path)], [(index, vdb path)]), of the
    frames listed (``frames``, default ``manifest["frames"]``) whose files exist in ``run_dir``."""
    frames = manifest.get("frames", []) if frames is None else frames
    scene = manifest.get("scene") or {}
    solids = [s for s in (scene.get("solids") or {}) if isinstance(s, str) and _NAME.fullmatch(s)]
    # pieces that split off a scene solid (NAME_k, rigid bodies of their own) from the frame they appear
    piece = re.compile("|".join(rf"{re.escape(s)}_\d+" for s in solids)) if solids else None
    for f in frames:
        listed = (f.get("files") or {}).get("meshes") if isinstance(f, dict) else None
        for s in listed if isinstance(listed, dict) else ():
            if isinstance(s, str) and s not in solids and piece is not None and piece.fullmatch(s):
                solids.append(s)
    meshes = {s: [] for s in solids}
    vdbs = []
    for f in frames:
        if not isinstance(f, dict) or type(f.get("index")) is not int:
            continue
        index = f["index"]
        files = f.get("files") or {}
        rel = _relative(run_dir, files.get("vdb"))
        if rel:
            vdbs.append((index, rel))
        listed = files.get("meshes") or {}
        for s in solids:
            if s in listed:
                rel = _relative(run_dir, clip_path(s, index))
                if rel:
                    meshes[s].append((index, rel))
    return {s: v for s, v in meshes.items() if v}, vdbs


def vdb_fields(scene: dict) -> tuple:
    """(gas grid names, solid name -> {field: grid name}) the scene's VDB frames hold."""
    out = scene.get("output") or {}
    grids = out.get("grids")
    grids = list(grids) if isinstance(grids, list) else list(GAS_FIELDS) + ["levelset", "char"]
    gas = [g for g in GAS_FIELDS if g in grids]
    solids = {}
    for s in scene.get("solids") or {}:
        if isinstance(s, str) and _NAME.fullmatch(s):
            fields = {}
            if "levelset" in grids:
                fields["levelset"] = s
            if "char" in grids:
                fields["char"] = f"char_{s}"
            if fields:
                solids[s] = fields
    return gas, solids


def build_stage_text(run_dir: str, manifest: dict, frames=None, version: str | None = None) -> str:
    """The text of ``run.usda`` for the run in ``run_dir`` (``manifest``: its run.json; ``frames``:
    the frames to show, default those listed). The layer is authored in ``run_dir`` under a
    temporary name (so its relative clip paths resolve while it is composed) and removed."""
    Usd, UsdGeom, UsdVol, Sdf, Vt, Gf = import_pxr()
    tmp = temp_path_with_extension(os.path.join(run_dir, STAGE))
    remove_quietly(tmp)
    try:
        layer = Sdf.Layer.CreateNew(tmp)
        if layer is None:
            raise OSError(5, "USD could not create a layer", tmp)
        return _author_stage(Usd, UsdGeom, UsdVol, Sdf, Vt, Gf, layer, run_dir, manifest, frames, version)
    finally:
        remove_quietly(tmp)


def _author_stage(Usd, UsdGeom, UsdVol, Sdf, Vt, Gf, layer, run_dir, manifest, frames, version) -> str:
    scene = manifest.get("scene") or {}
    meshes, vdbs = stage_frames(run_dir, manifest, frames)
    fps = float((scene.get("time") or {}).get("fps") or 30.0)
    gravity = (scene.get("domain") or {}).get("gravity") or (0.0, -9.81, 0.0)
    stage = Usd.Stage.Open(layer, load=Usd.Stage.LoadNone)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up_axis(gravity) == "Z" else UsdGeom.Tokens.y)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    codes = sorted({i for v in meshes.values() for i, _ in v} | {i for i, _ in vdbs})
    if codes:
        stage.SetStartTimeCode(float(codes[0]))
        stage.SetEndTimeCode(float(codes[-1]))
    if version is None:
        from .. import __version__ as version
    layer.customLayerData = {"firesim": {
        "version": str(version), "scene": str(scene.get("name", "")),
        "gravity": Gf.Vec3d(*[float(x) for x in gravity]), "manifest": "run.json",
        "time": "time code = frame index; seconds = time code / timeCodesPerSecond"}}
    root = UsdGeom.Xform.Define(stage, "/Run")
    stage.SetDefaultPrim(root.GetPrim())
    layer.documentation = f"firesim run of scene {scene.get('name', '')!r}: lengths in m, temperatures in K"
    if meshes:
        UsdGeom.Scope.Define(stage, "/Run/Solids")
    for name, items in meshes.items():
        mesh = _declare_mesh(UsdGeom, Sdf, stage, f"/Run/Solids/{name}")
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        clips = Usd.ClipsAPI(mesh.GetPrim())
        clips.SetClipAssetPaths([Sdf.AssetPath(_asset(rel)) for _, rel in items])
        clips.SetClipPrimPath(f"/{name}")
        clips.SetClipActive([Gf.Vec2d(float(i), float(k)) for k, (i, _) in enumerate(items)])
        clips.SetClipTimes([Gf.Vec2d(float(i), float(i)) for i, _ in items])
        clips.SetClipManifestAssetPath(Sdf.AssetPath(_asset(manifest_path(name))))
        if name not in (scene.get("solids") or {}) and items:  # a piece: hidden until it splits off
            vis = mesh.CreateVisibilityAttr()
            vis.Set(UsdGeom.Tokens.invisible, Usd.TimeCode(float(items[0][0]) - 1.0))
            vis.Set(UsdGeom.Tokens.inherited, Usd.TimeCode(float(items[0][0])))
    if vdbs:
        gas, solid_fields = vdb_fields(scene)
        g = manifest.get("grid") or {}
        try:
            lo = np.asarray(g["origin"], dtype=float)
            hi = lo + np.asarray(g["shape"], dtype=float) * float(g["dx"])
        except (KeyError, TypeError, ValueError):
            lo = hi = None

        def volume(path, fields, purpose=None):
            vol = UsdVol.Volume.Define(stage, path)
            if lo is not None:
                vol.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
            if purpose:
                vol.CreatePurposeAttr(purpose)
            for field, grid in fields.items():
                asset = UsdVol.OpenVDBAsset.Define(stage, f"{path}/{field}")
                asset.CreateFieldNameAttr(grid)
                asset.CreateFieldDataTypeAttr("float3" if field == "velocity" else "float")
                if field == "velocity":
                    asset.CreateVectorDataRoleHintAttr(UsdVol.Tokens.Vector)
                asset.CreateFieldClassAttr(UsdVol.Tokens.levelSet if field == "levelset" else UsdVol.Tokens.fogVolume)
                fp = asset.CreateFilePathAttr()
                for i, rel in vdbs:
                    fp.Set(Sdf.AssetPath(_asset(rel)), Usd.TimeCode(float(i)))
                vol.CreateFieldRelationship(field, asset.GetPath())

        if gas:
            volume("/Run/Gas", {f: f for f in gas})
        if solid_fields:
            UsdGeom.Scope.Define(stage, "/Run/SolidFields")
        for name, fields in solid_fields.items():
            volume(f"/Run/SolidFields/{name}", fields, purpose=UsdGeom.Tokens.guide)
    return layer.ExportToString()


def write_stage(run_dir: str, manifest: dict, frames=None, version: str | None = None) -> str:
    """Write ``run.usda`` (and each solid's clip manifest) in ``run_dir`` atomically; returns its path."""
    meshes, _ = stage_frames(run_dir, manifest, frames)
    for name in meshes:
        mp = os.path.join(run_dir, manifest_path(name))
        if not os.path.isfile(mp):
            write_clip_manifest(mp, name)
    path = os.path.join(run_dir, STAGE)
    write_text(path, build_stage_text(run_dir, manifest, frames, version))
    return path


def is_firesim_stage(path: str) -> bool:
    """Whether ``path`` is a stage firesim wrote (a USD text file naming firesim in its layer data)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    return head.startswith(b"#usda") and b"dictionary firesim" in head
