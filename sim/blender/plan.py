"""What the Blender scene of a run holds, worked out without Blender: the frame range, which VDB file
and which mesh each scene frame shows, the camera, and the shading strengths.

Plain Python and numpy only (OpenVDB's module where it can be imported), so that it runs both
under firesim and inside the Blender application, whose Python has numpy and OpenVDB but not the
rest of firesim. All lengths are metres in the run's world frame, temperatures kelvin, times
seconds.

The shading strengths (docs/blender.md derives them):

- flame emission per metre ``S * flame * (T / T_ref)^4`` with the blackbody colour of ``T``:
  ``T_ref`` [K] is the run's peak gas temperature and ``S = R_FLAME / P``, where ``P`` [m] is the
  largest line integral of ``flame * (T / T_ref)^4`` along the camera's view axis in a frame (the
  90th percentile over the sampled frames), so the brightest flame column of the strongest frames
  reaches the scene-linear radiance ``R_FLAME``;
- smoke extinction per metre ``D * density`` (``density`` in kg/m^3): ``D = TAU_SMOKE / Q``
  [m^2/kg], where ``Q`` [kg/m^2] is the largest line integral of ``density`` along the view axis
  in a frame (the 90th percentile over the sampled frames), so the thickest smoke column has
  optical depth ``TAU_SMOKE``.

Without OpenVDB's module the integrals are estimated from run.json: ``P = FLAME_CELLS * dx`` and
``Q`` = the peak mean smoke density (``smoke_total`` / domain volume) times the domain's depth
along the view axis.
"""
from __future__ import annotations

import json
import math
import os
import re
import sys

AMBIENT_DEFAULT = 293.15  # K, firesim's default ambient air temperature
GRAVITY_DEFAULT = (0.0, -9.81, 0.0)  # m/s^2, firesim's default gravity
R_FLAME = 8.0
"""Scene-linear radiance of the brightest flame column (Filmic shows it bright yellow-orange)."""
TAU_SMOKE = 1.0
"""Optical depth of the thickest smoke column."""
FLAME_CELLS = 4.0
"""Flame thickness in fluid cells assumed when the VDB files cannot be read."""
SAMPLE_FRAMES = 12
"""At most this many VDB files are read to measure the integrals (evenly spread over the run)."""
ELEVATION_DEG = 10.0
"""The camera looks this far down onto the solids."""
LENS_MM, SENSOR_MM = 50.0, 36.0
MARGIN = 0.2
"""The framed box is the solids' bounding box grown by this share of its largest extent on every side."""
HEADROOM = 0.5
"""... and above them by this share more, for the flame."""
NAME_RX = re.compile(r"[A-Za-z0-9_-]{1,64}")


class RunDirError(ValueError):
    """A run directory that cannot be set up: the message names the path."""


def load_manifest(run_dir: str) -> dict:
    """The run's ``run.json``, or RunDirError naming the path when it is not a firesim run."""
    if not os.path.isdir(run_dir):
        raise RunDirError(f"{run_dir}: no such run directory")
    path = os.path.join(run_dir, "run.json")
    if not os.path.isfile(path):
        raise RunDirError(f"{run_dir}: no run.json here: not a firesim run directory (make one with 'firesim run')")
    try:
        with open(path, encoding="utf-8") as fh:
            manifest = json.load(fh)
    except OSError as e:
        raise RunDirError(f"{path}: cannot be read: {e.strerror or e}") from None
    except (ValueError, UnicodeDecodeError, RecursionError) as e:
        raise RunDirError(f"{path}: cannot be read as JSON: {str(e)[:200]}") from None
    if (not isinstance(manifest, dict) or not isinstance(manifest.get("frames"), list)
            or not isinstance(manifest.get("grid"), dict)):
        raise RunDirError(f"{path}: not a firesim run manifest (no 'frames' list and 'grid')")
    return manifest


def run_name(manifest: dict, run_dir: str) -> str:
    """The scene's name as a safe file name (the PNGs' and objects' prefix)."""
    name = (manifest.get("scene") or {}).get("name")
    name = name if isinstance(name, str) and name else os.path.basename(os.path.abspath(run_dir))
    if NAME_RX.fullmatch(name):
        return name
    return re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_")[:64] or "scene"


def inside(run_dir: str, rel: str) -> str:
    """The absolute path of the run's file ``rel``; RunDirError when it resolves outside the run
    directory (a run.json edited to point elsewhere)."""
    root = os.path.realpath(run_dir)
    full = os.path.realpath(os.path.join(root, rel))
    if os.path.commonpath([root, full]) != root:
        raise RunDirError(f"{os.path.join(run_dir, rel)}: resolves to {full}, outside the run directory {root}")
    return full


# -- frames --------------------------------------------------------------------------------------
def frame_files(run_dir: str, manifest: dict):
    """The listed frame files: ``(vdb, meshes)`` where ``vdb`` is [(frame index, path)] and
    ``meshes`` is solid -> [(frame index, path of its PLY)], in frame order, absolute paths."""
    vdb, meshes = [], {}
    for f in manifest["frames"]:
        if not isinstance(f, dict) or not isinstance(f.get("index"), int):
            continue
        files = f.get("files") or {}
        if isinstance(files.get("vdb"), str):
            vdb.append((f["index"], inside(run_dir, files["vdb"])))
        for solid, entry in (files.get("meshes") or {}).items():
            if isinstance(entry, dict) and isinstance(entry.get("ply"), str):
                meshes.setdefault(solid, []).append((f["index"], inside(run_dir, entry["ply"])))
    return vdb, meshes


def shown_index(indices, frame: int):
    """The listed frame index a scene frame shows: the last one at or before ``frame`` (files are
    written every ``output.every`` frames; the frames between hold the last one), None before the first."""
    shown = None
    for i in indices:
        if i <= frame:
            shown = i
        else:
            break
    return shown


def sequence_offsets(indices, first: int, last: int):
    """Per scene frame f in first..last, Blender's volume ``frame_offset`` that makes a sequence
    starting at frame 1 (file number = scene frame + offset) load file ``shown_index(f)``."""
    return {f: shown_index(indices, f) - f for f in range(first, last + 1) if shown_index(indices, f) is not None}


def parse_frames(text: str, first: int, last: int):
    """``--render`` frames: ``5``, ``1,5``, ``1-10``, ``1-10,20``, or ``all``; each within first..last."""
    if text.strip().lower() == "all":
        return list(range(first, last + 1))
    out = []
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise ValueError(f"--render {text!r}: expected frames like 5, 1,5 or 1-10")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) else a
        if b < a:
            raise ValueError(f"--render {text!r}: {part} runs backwards")
        if a < first or b > last:
            raise ValueError(f"--render {text!r}: the run's frames with files are {first}..{last}")
        out.extend(f for f in range(a, b + 1) if f not in out)
    return out


# -- geometry ------------------------------------------------------------------------------------
def _norm(v):
    n = math.sqrt(sum(c * c for c in v))
    return [c / n for c in v] if n > 0 else list(v)


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def up_vector(manifest: dict):
    """The run's up, -gravity normalised (+z for zero gravity)."""
    g = ((manifest.get("scene") or {}).get("domain") or {}).get("gravity", GRAVITY_DEFAULT)
    g = [float(c) for c in g]
    return _norm([-c for c in g]) if any(g) else [0.0, 0.0, 1.0]


def domain_box(manifest: dict):
    """(lo, hi) world corners of the fluid domain [m]."""
    g = manifest["grid"]
    lo = [float(o) for o in g["origin"]]
    return lo, [o + int(n) * float(g["dx"]) for o, n in zip(lo, g["shape"])]


def ply_bounds(path: str):
    """(lo, hi) of the vertex positions of a PLY file as firesim writes it (binary little-endian,
    float x, y, z among the vertex properties) [m]; None for an empty mesh."""
    import numpy as np

    try:
        with open(path, "rb") as fh:
            data = fh.read()
        end = data.index(b"end_header") + len(b"end_header\n")
        props, n, element = [], 0, None
        for line in data[:end].decode("ascii", "replace").splitlines():
            w = line.split()
            if w[:1] == ["element"]:
                element = w[1]
                if element == "vertex":
                    n = int(w[2])
            elif w[:1] == ["property"] and element == "vertex":
                if w[1] not in ("float", "float32"):
                    raise RunDirError(f"{path}: vertex property {w[-1]!r} is not float")
                props.append(w[-1])
        if n == 0:
            return None
        v = np.frombuffer(data, dtype=[(p, "<f4") for p in props], count=n, offset=end)
        xyz = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(float)
    except OSError as e:
        raise RunDirError(f"{path}: cannot be read: {e.strerror or e}") from None
    except (ValueError, IndexError, KeyError, TypeError) as e:
        raise RunDirError(f"{path}: not a PLY file as firesim writes it ({str(e)[:100]})") from None
    if not np.all(np.isfinite(xyz)):
        raise RunDirError(f"{path}: vertex positions that are not finite")
    return xyz.min(axis=0).tolist(), xyz.max(axis=0).tolist()


def solids_box(meshes: dict):
    """(lo, hi) over every listed mesh of every solid, or None when there are none."""
    lo, hi = None, None
    for items in meshes.values():
        for _, path in items:
            b = ply_bounds(path)
            if b is None:
                continue
            lo = b[0] if lo is None else [min(a, c) for a, c in zip(lo, b[0])]
            hi = b[1] if hi is None else [max(a, c) for a, c in zip(hi, b[1])]
    return None if lo is None else (lo, hi)


def view_axis(up, extent):
    """The world axis the camera looks along: of the two axes across gravity (other than the one
    closest to up), the one along which ``extent`` (the solids' size per axis) is smallest, i.e.
    the view faces the solids' broad side, the plane a horizontal stick bends in. Returns the axis
    index."""
    vertical = max(range(3), key=lambda a: abs(up[a]))
    return min((a for a in range(3) if a != vertical), key=lambda a: extent[a])


def camera(manifest: dict, box, aspect: float):
    """A side camera framed on ``box`` (lo, hi) [m]: looking along ``view_axis`` across gravity,
    ELEVATION_DEG down, far enough that the box grown by MARGIN (and HEADROOM above) fits.

    Returns a dict: ``location`` [m], ``right``, ``up``, ``forward`` (unit vectors in the run's
    world frame), ``target``, ``lens`` [mm], ``sensor`` [mm], ``clip`` (start, end) [m] and
    ``axis`` (the view axis index)."""
    up = up_vector(manifest)
    lo, hi = [float(c) for c in box[0]], [float(c) for c in box[1]]
    ext = [h - l for l, h in zip(lo, hi)]
    axis = view_axis(up, ext)
    size = max(max(ext), 1e-6)
    lo = [l - MARGIN * size for l in lo]
    hi = [h + MARGIN * size for h in hi]
    hi = [h + HEADROOM * size * max(u, 0.0) for h, u in zip(hi, up)]
    lo = [l + HEADROOM * size * min(u, 0.0) for l, u in zip(lo, up)]
    centre = [(l + h) / 2 for l, h in zip(lo, hi)]
    toward = [0.0, 0.0, 0.0]
    toward[axis] = 1.0  # from the target to the camera, before the elevation
    toward = _norm([t - _dot(toward, up) * u for t, u in zip(toward, up)])
    el = math.radians(ELEVATION_DEG)
    toward = [math.cos(el) * t + math.sin(el) * u for t, u in zip(toward, up)]
    forward = [-t for t in toward]
    right = _norm(_cross(forward, up))
    cam_up = _cross(right, forward)
    half = SENSOR_MM / 2 / LENS_MM  # tan of the half view angle of the longer image side
    th, tv = (half, half / aspect) if aspect >= 1 else (half * aspect, half)
    dist = 0.0
    for i in range(8):
        c = [(hi if (i >> a) & 1 else lo)[a] - centre[a] for a in range(3)]
        z = _dot(c, toward)
        dist = max(dist, z + abs(_dot(c, right)) / th, z + abs(_dot(c, cam_up)) / tv)
    location = [c + dist * t for c, t in zip(centre, toward)]
    return {"location": location, "right": right, "up": cam_up, "forward": forward, "target": centre,
            "lens": LENS_MM, "sensor": SENSOR_MM, "clip": (dist * 0.01, dist * 20.0), "axis": axis,
            "distance": dist}


# -- shading strengths ---------------------------------------------------------------------------
def import_openvdb():
    """OpenVDB's Python module, or None. Under the bpy module from PyPI, Blender's own binding
    (bundled with bpy, built against the OpenVDB library bpy loads) is tried first."""
    bpy = sys.modules.get("bpy")
    if bpy is not None and getattr(bpy, "__file__", None):
        base = os.path.dirname(bpy.__file__)
        v = "%d.%d" % tuple(bpy.app.version[:2])
        py = "python%d.%d" % sys.version_info[:2]
        bundled = os.path.join(base, v, "python", "lib", py, "site-packages")
        if os.path.isdir(bundled) and bundled not in sys.path:
            sys.path.append(bundled)
    for name in ("openvdb", "pyopenvdb"):
        try:
            return __import__(name)
        except ImportError:
            continue
    return None


def _dense(vdb, grid, origin, dx, shape):
    """A float grid on the run's fluid grid (nx, ny, nz) from cell (0, 0, 0) at ``origin``,
    inactive voxels as the grid's background."""
    import numpy as np

    c = [o + 0.5 * dx for o in origin]
    ijk = grid.transform.worldToIndexCellCentered(tuple(c))
    arr = np.zeros(tuple(shape), dtype=np.float32)
    grid.copyToArray(arr, ijk=tuple(int(i) for i in ijk))
    return arr


def peak_temperature(manifest: dict) -> float:
    """The run's peak gas temperature [K] from run.json (ambient + 1 K where none is listed)."""
    ambient = ambient_temperature(manifest)
    t = [((f.get("fluid") or {}).get("max_temperature")) for f in manifest["frames"] if isinstance(f, dict)]
    t = [float(x) for x in t if isinstance(x, (int, float)) and math.isfinite(x)]
    return max(t + [ambient + 1.0])


def ambient_temperature(manifest: dict) -> float:
    """Ambient air temperature [K] from the resolved scene in run.json."""
    return float(((manifest.get("scene") or {}).get("domain") or {}).get("ambient_temperature", AMBIENT_DEFAULT))


PERCENTILE = 90.0
"""The per-frame peaks (P, Q) are summarised by this percentile over the sampled frames: the
strongest frames, not one outlier (an ignition flare), set the strengths."""


def strengths(manifest: dict, vdb_files, axis: int, flame_scale: float = 1.0, smoke_scale: float = 1.0):
    """The shading strengths: a dict with ``t_ref`` [K], ``emission`` (S [1/m]), ``smoke``
    (D [m^2/kg]), the integrals ``flame_path`` (P [m]) and ``smoke_column`` (Q [kg/m^2]), and
    ``source`` (how many VDB files were read, or "run.json"). ``axis`` is the camera's view axis (0, 1, 2)."""
    t_ref = peak_temperature(manifest)
    lo, hi = domain_box(manifest)
    g = manifest["grid"]
    dx, shape = float(g["dx"]), [int(n) for n in g["shape"]]
    P, Q, source = None, None, "run.json"
    vdb = import_openvdb() if vdb_files else None
    if vdb is not None:
        import numpy as np

        n = len(vdb_files)
        k = min(n, SAMPLE_FRAMES)
        picks = sorted({round(i * (n - 1) / max(k - 1, 1)) for i in range(k)})
        ps, qs, read = [], [], 0
        for i in picks:
            try:
                grids = {gr.name: gr for gr in vdb.readAll(vdb_files[i][1])[0]}
                if "flame" in grids and "temperature" in grids:
                    flame = _dense(vdb, grids["flame"], lo, dx, shape)
                    temp = _dense(vdb, grids["temperature"], lo, dx, shape)
                    col = (np.clip(flame, 0.0, 1.0) * (np.maximum(temp, 0.0) / t_ref) ** 4).sum(axis=axis) * dx
                    if col.max() > 0:
                        ps.append(float(col.max()))
                if "density" in grids:
                    col = np.maximum(_dense(vdb, grids["density"], lo, dx, shape), 0.0).sum(axis=axis) * dx
                    if col.max() > 0:
                        qs.append(float(col.max()))
                read += 1
            except (RuntimeError, OSError, ValueError, KeyError, TypeError, AttributeError):
                continue  # a file OpenVDB cannot read: measured on the others (Blender shows it empty)
        if read:
            source = f"{read} VDB file{'s' if read != 1 else ''}"
            P = float(np.percentile(ps, PERCENTILE)) if ps else None
            Q = float(np.percentile(qs, PERCENTILE)) if qs else None
    if P is None:
        P = FLAME_CELLS * dx
    if Q is None:
        volume = math.prod(h - l for l, h in zip(lo, hi))
        smoke = [((f.get("fluid") or {}).get("smoke_total")) for f in manifest["frames"] if isinstance(f, dict)]
        smoke = max([float(s) for s in smoke if isinstance(s, (int, float)) and math.isfinite(s)] + [0.0])
        Q = smoke / volume * (hi[axis] - lo[axis]) if smoke > 0 else 0.0
    return {"t_ref": t_ref, "flame_path": P, "smoke_column": Q, "source": source,
            "emission": flame_scale * R_FLAME / P if P > 0 else 0.0,
            "smoke": smoke_scale * TAU_SMOKE / Q if Q > 0 else 0.0}
