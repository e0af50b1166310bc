"""``firesim render DIR``: off-screen pictures of a run (pyvista, no display needed).

Per listed frame one PNG ``DIR/render/NAME_0001.png`` and, from them, a video ``DIR/render/NAME.mp4``;
with ``--compare RUN_B`` side-by-side pairs ``NAME_vs_NAMEB_0001.png`` and ``NAME_vs_NAMEB.mp4``
(run A on the left, run B on the right, one camera for both, each panel labelled with its scene's
name; frames are paired by simulated time). Each picture shows:

- the deformed solid surfaces (``meshes/SOLID/SOLID_0001.vtp``, world space) coloured by their
  per-vertex ``temperature`` [K] and ``char`` [0..1] (``solid_colors``): virgin wood is tan
  (``WOOD_COLOR``), char blends it to black (``CHAR_COLOR``), and any surface hotter than
  ``EMBER_START`` (700 K) glows: its colour blends into ``GLOW_RAMP`` (dark red, orange, yellow,
  pale yellow at 1800 K), fully so from ``EMBER_FULL`` (1100 K), so glowing char reads as embers;
- the gas (``--gas both``, the default): the VDB ``temperature`` [K] and ``density`` (smoke)
  [kg/m^3] grids resampled by cubic interpolation onto a finer grid (``GAS_SAMPLES`` samples
  across the view) and volume-rendered with trilinear interpolation, so the gas is drawn smooth,
  not as cells. Fire: the colour map ``FIRE_RAMP`` over temperature (black, red, orange, yellow,
  white over ambient .. ``--tmax``), transparent up to ambient + ``FLAME_CLEAR_RISE`` (700 K) in a
  run that burns fuel (the cooling plume above a flame does not glow visibly) or ambient +
  ``FIRE_CLEAR_RISE`` (250 K) in one of hot air alone; its
  opacity per ``GAS_UNIT_LENGTH`` (5 mm) of gas rises to ``FIRE_OPACITY`` (0.5) at ambient +
  ``FIRE_FULL_RISE`` (1300 K), thin enough that the solid stays visible through a flame (the
  temperature, not the ``flame`` grid, shapes the fire: the grid's sub-cell flame is too coarse
  to draw). Smoke: grey (``SMOKE_COLOR``), as opaque as soot, 1 - exp(-``SMOKE_EXTINCTION``
  density length), drawn behind the fire. ``--gas fire`` or ``--gas smoke`` draws one of them,
  ``--gas off`` the solids alone;
- the simulated time, and a scalar bar: the fire's colour map where fire is drawn, else the
  solids' colours at char 0.

Colour ranges are fixed (ambient .. ``--tmax``, 1800 K by default), so frames and runs compare.

The camera is fixed for the whole run (for a comparison, for both runs) and deterministic:

- its view box is the union, over the rendered frames, of the solids' world bounds (from the mesh
  files) and of the hot gas the render draws (cells hotter than ambient + the larger of
  ``HOT_REGION_RISE`` = 300 K and the run's ``fire_clear_rise``, 700 K in a run that burns fuel, or with
  flame above ``HOT_REGION_FLAME`` = 0.05, that part inside the domain), grown by ``VIEW_MARGIN``
  of its largest extent on every side; a run without solids frames its whole domain (and draws
  the domain's outline);
- with a stick among the solids it looks across gravity and across the bend plane. The bend plane
  of a stick is spanned by its axis (the longest principal axis of its first rendered frame's
  vertices) and the direction its free end moved: the mean offset from that axis, in the last
  rendered frame, of the vertices farther than 1.5 times the rest radius from it (the stick
  counts as bent when one is farther than twice the rest radius; see ``bend_plane``). The free
  end is the end the last frame's surface has left farther behind. The view direction is the
  plane's normal (axis toward the free end x displacement) with its component along gravity
  removed, so the bend is seen in profile with the free end on the right. The stick that bent
  most (largest radial offset) chooses; where none bent, the first stick's plane with gravity
  (axis x up), the plane it would bend in; a stick along gravity is seen across its thinnest
  horizontal side. Picture up is -gravity;
- with sheets (or other solids) but no stick, a 3/4 view from above: from the horizontal world
  axis along which the solids are thinnest, turned ``SHEET_AZIMUTH_DEG`` (45) about up (or that
  -90, +90 or +180 degrees: of the four, the one that sees the hot gas's centre most from the
  side of the solids' centre, so the flame neither hides the burn nor hides behind it; the
  first in that order on a tie) and raised ``SHEET_ELEVATION_DEG`` (35);
- without solids, the domain: from its thinnest horizontal axis, turned ``DOMAIN_AZIMUTH_DEG``
  (25) about up, raised ``DOMAIN_ELEVATION_DEG`` (20);
- the distance is the smallest at which the eight corners of the view box fit the view angle.

Nothing assumes which axis is up. pyvista, VTK, SciPy and OpenVDB are imported inside the
functions: this module is imported on every CLI start.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

from .schema import SceneError

#: Upper end of the temperature colour range [K] (a wood flame peaks near 1800-2000 K).
T_MAX_DEFAULT = 1800.0
#: What ``--gas`` draws: fire and smoke, the fire, the smoke, or no gas.
GAS_MODES = ("both", "fire", "smoke", "off")

# -- solid colours
#: Virgin wood (a light tan).
WOOD_COLOR = (0.72, 0.56, 0.38)
#: The colour of fully charred material (per-vertex char 1); char c blends the wood colour by c.
CHAR_COLOR = (0.04, 0.035, 0.03)
#: Surface temperature [K] where glowing starts (incandescence becomes visible near 800 K).
EMBER_START = 700.0
#: Surface temperature [K] from which a surface shows only its glow colour.
EMBER_FULL = 1100.0
#: The glow colour over surface temperature [K], as (T, RGB) stops.
GLOW_RAMP = ((700.0, (0.45, 0.06, 0.02)), (900.0, (0.85, 0.25, 0.05)), (1100.0, (1.0, 0.50, 0.12)),
             (1400.0, (1.0, 0.80, 0.30)), (1800.0, (1.0, 0.97, 0.80)))
#: Share of a solid's colour that does not depend on the light (VTK's ambient coefficient), so its
#: shaded side still reads as the colour of its temperature and char.
SOLID_AMBIENT = 0.35

# -- gas
#: The fire's colour over s = (T - ambient) / (t_max - ambient) in [0, 1], as (s, RGB) stops.
FIRE_RAMP = ((0.0, (0.0, 0.0, 0.0)), (0.2, (0.60, 0.05, 0.0)), (0.4, (1.0, 0.35, 0.03)),
             (0.6, (1.0, 0.62, 0.12)), (0.8, (1.0, 0.88, 0.45)), (1.0, (1.0, 1.0, 0.92)))
#: Temperature rise [K] above ambient below which the gas is fully transparent, in a run without fuel
#: (hot air: the plume is what there is to see).
FIRE_CLEAR_RISE = 250.0
#: The same in a run that burns fuel: the products above a flame, cooling from ~ 1000 K, do not glow
#: visibly (soot's visible glow grows as exp(-24000 K / T), 1e-4 times fainter at 1000 K than at
#: 1600 K), so the drawn fire is the flame, not its plume (``fire_clear_rise``).
FLAME_CLEAR_RISE = 700.0
#: Temperature rise [K] above ambient where the fire's opacity stops rising.
FIRE_FULL_RISE = 1300.0
#: The fire's largest opacity per GAS_UNIT_LENGTH of gas.
FIRE_OPACITY = 0.5
#: Length [m] over which the gas's opacities are given (VTK's opacity unit distance).
GAS_UNIT_LENGTH = 0.005
#: Smoke's colour (lit soot: grey).
SMOKE_COLOR = (0.62, 0.62, 0.62)
#: Mass-specific extinction coefficient of soot in visible light [m^2/kg] (~ 8.7 m^2/g).
SMOKE_EXTINCTION = 8700.0
#: Gas samples across the view box's largest extent (the grid is refined up to GAS_MAX_REFINE times).
GAS_SAMPLES = 120
GAS_MAX_REFINE = 4

# -- camera
#: Hot gas for the view box: temperature rise [K] above ambient, or flame above this.
HOT_REGION_RISE = 300.0
HOT_REGION_FLAME = 0.05
#: The view box grows by this fraction of its largest extent on each side.
VIEW_MARGIN = 0.1
VIEW_ANGLE_DEG = 30.0
SHEET_AZIMUTH_DEG = 45.0
SHEET_ELEVATION_DEG = 35.0
DOMAIN_AZIMUTH_DEG = 25.0
DOMAIN_ELEVATION_DEG = 20.0
# kept names (the domain view's angles)
AZIMUTH_DEG = DOMAIN_AZIMUTH_DEG
ELEVATION_DEG = DOMAIN_ELEVATION_DEG

BACKGROUND = (0.36, 0.38, 0.42)
OUTLINE_COLOR = (0.75, 0.75, 0.75)
#: The line between the two panels of a comparison.
SEPARATOR_COLOR = (0.15, 0.15, 0.17)


# -- CLI -----------------------------------------------------------------------------------------
def _size(text: str):
    try:
        w, h = (int(p) for p in text.lower().replace("x", ",").split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size {text!r}: expected W,H in pixels, e.g. 800,600") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"--size {text!r}: width and height must be at least 16 pixels")
    return w, h


def _positive_int(text: str):
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n}: must be at least 1")
    return n


def add_parser(sub) -> None:
    p = sub.add_parser("render", help="render a run's frames off screen to PNGs and an MP4 (pyvista)")
    p.add_argument("dir", help="run directory (holds run.json)")
    p.add_argument("--out", help="output directory (default: DIR/render)")
    p.add_argument("--every", type=_positive_int, default=1, metavar="N",
                   help="render every N-th listed frame (the last one always)")
    p.add_argument("--size", type=_size, default=(800, 600), metavar="W,H",
                   help="image size in pixels (default 800,600; per panel with --compare)")
    p.add_argument("--tmax", type=float, default=T_MAX_DEFAULT, metavar="K",
                   help=f"top of the temperature colour range [K] (default {T_MAX_DEFAULT:g})")
    p.add_argument("--gas", choices=GAS_MODES, default="both",
                   help="the gas drawn: fire and smoke (default), fire, smoke, or off (the solids alone)")
    p.add_argument("--compare", metavar="RUN_B",
                   help="render DIR and RUN_B side by side (same camera, frames paired by time) into "
                        "NAME_vs_NAMEB_0001.png and NAME_vs_NAMEB.mp4")
    p.add_argument("--no-video", dest="video", action="store_false", help="write the PNGs only, no MP4")


def main(args) -> int:
    result = render_run(args.dir, out_dir=args.out, every=args.every, size=args.size, video=args.video,
                        t_max=args.tmax, gas=getattr(args, "gas", "both"), compare=getattr(args, "compare", None))
    pngs = result["pngs"]
    print(f"render: {len(pngs)} PNG{'s' if len(pngs) != 1 else ''} in {os.path.abspath(result['out_dir'])} "
          f"({os.path.basename(pngs[0])} .. {os.path.basename(pngs[-1])})")
    if result["video"]:
        print(f"video: {os.path.abspath(result['video'])}")
    for w in result["warnings"]:
        print(f"firesim: warning: {w}", file=sys.stderr)
    return 0


# -- the run directory ---------------------------------------------------------------------------
def load_run(run_dir: str) -> dict:
    """The run's manifest (``run.json``), or SceneError naming the path when it is not a run."""
    if not os.path.isdir(run_dir):
        raise SceneError("no such run directory", source=run_dir)
    path = os.path.join(run_dir, "run.json")
    if not os.path.isfile(path):
        raise SceneError("no run.json here: not a firesim run directory (make one with 'firesim run')",
                         source=run_dir)
    try:
        with open(path, encoding="utf-8") as fh:
            manifest = json.load(fh)
    except OSError as e:
        raise SceneError(f"cannot be read: {e.strerror or e}", source=path) from None
    except (ValueError, UnicodeDecodeError, RecursionError) as e:
        raise SceneError(f"cannot be read as JSON: {str(e)[:200]}", source=path) from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("frames"), list):
        raise SceneError("not a firesim run manifest (no object with a 'frames' list)", source=path)
    for key in ("grid", "frames"):
        if key not in manifest:
            raise SceneError(f"no '{key}' entry: not a firesim run manifest", source=path)
    return manifest


def run_name(manifest: dict, run_dir: str) -> str:
    """The name of the run's PNGs, video and plots: its scene's name, made a safe file name (a
    run.json edited to hold a path cannot send them elsewhere)."""
    from .scene import slug

    scene = manifest.get("scene") if isinstance(manifest.get("scene"), dict) else {}
    name = scene.get("name")
    return slug(name if isinstance(name, str) and name else os.path.basename(os.path.abspath(run_dir)))


def ambient_temperature(manifest: dict) -> float:
    """Ambient air temperature [K] from the resolved scene (the scene default where absent)."""
    from fluid.params import DEFAULT_AMBIENT_TEMPERATURE

    return float(((manifest.get("scene") or {}).get("domain") or {}).get("ambient_temperature",
                                                                        DEFAULT_AMBIENT_TEMPERATURE))


def gravity(manifest: dict) -> np.ndarray:
    """Gravity vector [m/s^2] from the resolved scene (the scene default where absent)."""
    from fluid.params import DEFAULT_GRAVITY

    g = ((manifest.get("scene") or {}).get("domain") or {}).get("gravity", DEFAULT_GRAVITY)
    return np.asarray(g, dtype=float)


def domain_bounds(manifest: dict):
    """(lo, hi) world corners of the fluid domain [m]."""
    g = manifest["grid"]
    lo = np.asarray(g["origin"], dtype=float)
    return lo, lo + np.asarray(g["shape"], dtype=float) * float(g["dx"])


def _has_files(frame: dict) -> bool:
    f = frame.get("files") or {}
    return bool(f.get("vdb")) or bool(f.get("meshes"))


def select_frames(manifest: dict, every: int = 1) -> list:
    """Frames with files, every ``every``-th of them, always including the last."""
    frames = [f for f in manifest["frames"] if _has_files(f)]
    picked = frames[::every]
    if frames and picked[-1] is not frames[-1]:
        picked.append(frames[-1])
    return picked


# -- camera --------------------------------------------------------------------------------------
def up_vector(g) -> np.ndarray:
    """Unit 'up' = -gravity / |gravity|; +z for zero gravity."""
    g = np.asarray(g, dtype=float)
    n = np.linalg.norm(g)
    return -g / n if n > 0 else np.array([0.0, 0.0, 1.0])


def _thinnest_horizontal(ext, up, tie=None) -> np.ndarray:
    """The world axis, other than the one closest to ``up``, along which ``ext`` is smallest (ties:
    ``tie``'s extent, then the lower axis), made normal to ``up``."""
    axes = np.eye(3)
    vertical = int(np.argmax(np.abs(axes @ up)))
    ext = np.asarray(ext, dtype=float)
    tie = ext if tie is None else np.asarray(tie, dtype=float)
    base = axes[min((a for a in range(3) if a != vertical), key=lambda a: (ext[a], tie[a], a))]
    d = base - np.dot(base, up) * up
    return d / np.linalg.norm(d)


def camera_for(lo, hi, up, aspect: float, view_extent=None, view_angle_deg: float = VIEW_ANGLE_DEG,
               azimuth_deg: float = DOMAIN_AZIMUTH_DEG, elevation_deg: float = DOMAIN_ELEVATION_DEG,
               margin: float = 1.08, toward=None):
    """A perspective camera that frames the box [lo, hi] [m] with ``up`` pointing up in the picture.

    ``toward`` (a unit vector from the focal point to the camera) fixes the view direction; without
    it the direction starts from the world axis (other than the one closest to up) along which
    ``view_extent`` (an extent [m] per world axis; default the box's) is smallest, turns
    ``azimuth_deg`` about up and rises ``elevation_deg``. The focal point is the box's centre and the
    distance the smallest at which all eight box corners fit the vertical view angle and, through
    ``aspect`` (width / height), the horizontal one, times ``margin``.

    Returns:
        (position, focal_point, view_up), each a 3-tuple, as pyvista's ``camera_position`` takes them.
    """
    lo, hi, up = np.asarray(lo, float), np.asarray(hi, float), np.asarray(up, float)
    up = up / np.linalg.norm(up)
    centre = 0.5 * (lo + hi)
    ext = hi - lo
    if toward is None:
        d = _thinnest_horizontal(ext if view_extent is None else view_extent, up, tie=ext)
        s = np.cross(up, d)
        az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
        horiz = math.cos(az) * d + math.sin(az) * s
        toward = math.cos(el) * horiz + math.sin(el) * up  # unit vector from the focal point to the camera
    toward = np.asarray(toward, dtype=float) / np.linalg.norm(toward)
    right = np.cross(toward, up)
    if np.linalg.norm(right) < 1e-9:  # looking straight along up: any picture up normal to it
        right = np.cross(toward, np.eye(3)[int(np.argmin(np.abs(toward)))])
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, toward)
    tv = math.tan(math.radians(view_angle_deg) / 2)
    th = tv * aspect
    dist = 0.0
    for corner in _corners(lo, hi):
        r = corner - centre
        z = float(np.dot(r, toward))  # toward the camera
        dist = max(dist, z + abs(float(np.dot(r, cam_up))) / tv, z + abs(float(np.dot(r, right))) / th)
    dist *= margin
    pos = centre + dist * toward
    return tuple(pos), tuple(centre), tuple(cam_up)


def _corners(lo, hi) -> np.ndarray:
    return np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(3, -1).T


class View:
    """A run's fixed camera and the box [m] it frames.

    Iterates as (position, focal_point, view_up), pyvista's ``camera_position``.

    Attributes:
        position, focal_point, view_up: 3-tuples [m], [m], unit.
        lo, hi: the view box's corners [m] (the clipping planes hold it).
        framing: "solids" (framed on the solids and their hot gas) or "domain".
        kind: how the direction was chosen: "stick", "sheet" or "domain".
    """

    def __init__(self, camera, lo, hi, framing: str, kind: str):
        self.position, self.focal_point, self.view_up = camera
        self.lo, self.hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        self.framing, self.kind = framing, kind

    def __iter__(self):
        return iter((self.position, self.focal_point, self.view_up))

    @property
    def direction(self) -> np.ndarray:
        """Unit view direction, from the camera to the focal point."""
        d = np.asarray(self.focal_point, dtype=float) - np.asarray(self.position, dtype=float)
        return d / np.linalg.norm(d)


def bend_plane(first, last):
    """The bend of a stick between two frames of its surface vertices [m] (no correspondence needed).

    The axis is the longest principal axis of ``first``; R0 the largest distance of ``first``'s
    vertices from that axis line (through their centroid). Vertices of ``last`` farther than 1.5 R0
    from the line have moved off the stick's rest cylinder: their mean offset normal to the axis is
    the direction the free end moved. The free end is the end of ``first`` (the centroid of its
    vertices within 5 % of the length of that end) that ``last`` left farther behind (its distance
    to the nearest vertex of ``last``); the held end stays where it was.

    Returns:
        (axis, normal, offset): the unit axis (toward the free end when bent, else with its largest
        component positive), the unit normal of the bend plane (axis x displacement) or None when
        the stick did not bend (no vertex beyond 2 R0), and how far the farthest vertex left the
        rest cylinder [m] (0 when none did).
    """
    p0, p1 = np.asarray(first, dtype=float), np.asarray(last, dtype=float)
    c = p0.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((p0 - c).T))
    a = vecs[:, -1]
    a = a if a[int(np.argmax(np.abs(a)))] > 0 else -a

    def radial(p):
        d = p - c
        s = d @ a
        return d - np.outer(s, a), s

    r0, s0 = radial(p0)
    big_r = float(np.linalg.norm(r0, axis=1).max())
    r1, _ = radial(p1)
    dist = np.linalg.norm(r1, axis=1)
    offset = max(0.0, float(dist.max()) - big_r)
    moved = dist > 1.5 * big_r
    if not moved.any() or dist.max() <= 2.0 * big_r:
        return a, None, offset
    m = r1[moved].mean(axis=0)
    if np.linalg.norm(m) < 1e-3 * big_r:
        return a, None, offset
    span = float(s0.max() - s0.min())
    left = []
    for end in (s0 <= s0.min() + 0.05 * span, s0 >= s0.max() - 0.05 * span):
        e = p0[end].mean(axis=0)
        left.append(float(np.min(np.linalg.norm(p1 - e, axis=1))))
    axis = a if left[1] >= left[0] else -a
    n = np.cross(axis, m / np.linalg.norm(m))
    return axis, n / np.linalg.norm(n), offset


def _solid_kind(frame: dict, name: str, points) -> str:
    """"stick" or "sheet" from the frame's statistics (lattice_kind), else from the principal
    extents of the vertices; "body" for neither."""
    stats = (frame.get("solids") or {}).get(name)
    kind = stats.get("lattice_kind") if isinstance(stats, dict) else None
    if kind in ("stick", "sheet"):
        return kind
    p = np.asarray(points, dtype=float)
    sd = np.sqrt(np.maximum(np.sort(np.linalg.eigvalsh(np.cov((p - p.mean(axis=0)).T)))[::-1], 0.0))
    if sd[0] > 3.0 * sd[1]:
        return "stick"
    if sd[1] > 3.0 * sd[2]:
        return "sheet"
    return "body"


def hot_gas_box(run_dir: str, manifest: dict, frame: dict):
    """(lo, hi) [m] of the cells of a frame's gas hotter than ambient + the larger of HOT_REGION_RISE
    and the run's ``fire_clear_rise`` (gas the render draws: in a run that burns fuel its flame, not
    the plume above it, which stays clear) or with flame above HOT_REGION_FLAME; None when there are
    none (or no VDB)."""
    ambient = ambient_temperature(manifest)
    rise = max(HOT_REGION_RISE, fire_clear_rise(manifest))
    grids = frame_grids(run_dir, manifest, frame, ("temperature", "flame"))
    if grids is None:
        return None
    hot = np.zeros(tuple(int(n) for n in manifest["grid"]["shape"]), dtype=bool)
    if grids.get("temperature") is not None:
        hot |= grids["temperature"] > ambient + rise
    if grids.get("flame") is not None:
        hot |= grids["flame"] > HOT_REGION_FLAME
    if not hot.any():
        return None
    idx = np.argwhere(hot)
    g = manifest["grid"]
    dx, origin = float(g["dx"]), np.asarray(g["origin"], dtype=float)
    return origin + idx.min(axis=0) * dx, origin + (idx.max(axis=0) + 1) * dx


def scene_view(runs, aspect: float, warnings: list | None = None) -> View:
    """The one camera of ``runs`` = [(run_dir, manifest, frames), ...] (see the module docstring):
    the view box from all of them, the direction from the stick that bent most, up from the first
    run's gravity."""
    from .output.vdb import VDBUnavailable

    up = up_vector(gravity(runs[0][1]))
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    sticks = []  # (offset or -1 when straight, -run order, name, axis, normal)
    for order, (run_dir, manifest, frames) in enumerate(runs):
        first, last = {}, {}
        for fr in frames:
            for name, mesh in solid_meshes(run_dir, fr).items():
                b = np.asarray(mesh.bounds, dtype=float).reshape(3, 2)
                lo, hi = np.minimum(lo, b[:, 0]), np.maximum(hi, b[:, 1])
                pts = np.asarray(mesh.points, dtype=float)
                if name not in first:
                    first[name] = (fr, pts)
                last[name] = pts
        for name in sorted(first):
            fr, p0 = first[name]
            kind = _solid_kind(fr, name, p0)
            if kind == "stick":
                axis, normal, offset = bend_plane(p0, last[name])
                sticks.append((offset if normal is not None else -1.0, -order, name, axis, normal))
    if not np.all(np.isfinite(lo)):  # no solids: the first run's domain
        dlo, dhi = domain_bounds(runs[0][1])
        for run_dir, manifest, _ in runs[1:]:
            a, b = domain_bounds(manifest)
            dlo, dhi = np.minimum(dlo, a), np.maximum(dhi, b)
        return View(camera_for(dlo, dhi, up, aspect), dlo, dhi, "domain", "domain")
    solid_ext, solid_centre = hi - lo, 0.5 * (lo + hi)
    gas_lo, gas_hi = np.full(3, np.inf), np.full(3, -np.inf)
    for run_dir, manifest, frames in runs:
        dlo, dhi = domain_bounds(manifest)
        for fr in frames:
            try:
                box = hot_gas_box(run_dir, manifest, fr)
            except VDBUnavailable as e:
                if warnings is not None and str(e) not in warnings:
                    warnings.append(str(e))
                break
            if box is not None:
                gas_lo = np.minimum(gas_lo, np.maximum(box[0], dlo))
                gas_hi = np.maximum(gas_hi, np.minimum(box[1], dhi))
    if np.all(np.isfinite(gas_lo)):
        lo, hi = np.minimum(lo, gas_lo), np.maximum(hi, gas_hi)
    pad = VIEW_MARGIN * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    toward = None
    kind = "sheet"
    if sticks:
        # the most bent; among equals the first run's, then the first name
        _, _, _, axis, normal = sorted(sticks, key=lambda s: (-s[0], -s[1], s[2]))[0]
        if normal is None:  # nothing bent: the plane the stick would bend in, with gravity
            normal = np.cross(axis, up)
        n = normal - np.dot(normal, up) * up
        if np.linalg.norm(n) > 1e-3 * max(np.linalg.norm(normal), 1e-30):
            toward = n / np.linalg.norm(n)
        else:  # a stick along gravity, or one bent in the horizontal plane: across its thinnest side
            toward = _thinnest_horizontal(solid_ext, up)
        kind = "stick"
    if toward is not None:
        cam = camera_for(lo, hi, up, aspect, toward=toward)
    else:  # of the four 3/4 views, the one that sees the hot gas most from the side
        gas_dir = 0.5 * (gas_lo + gas_hi) - solid_centre if np.all(np.isfinite(gas_lo)) else np.zeros(3)
        gas_dir = gas_dir - np.dot(gas_dir, up) * up
        d = _thinnest_horizontal(solid_ext, up, tie=hi - lo)
        s = np.cross(up, d)
        best = None
        for az in (SHEET_AZIMUTH_DEG, SHEET_AZIMUTH_DEG - 90.0, SHEET_AZIMUTH_DEG + 90.0, SHEET_AZIMUTH_DEG + 180.0):
            a, e = math.radians(az), math.radians(SHEET_ELEVATION_DEG)
            t = math.cos(e) * (math.cos(a) * d + math.sin(a) * s) + math.sin(e) * up
            score = abs(float(np.dot(t, gas_dir)))
            if best is None or score < best[0] - 1e-6 * float(np.linalg.norm(gas_dir)):
                best = (score, t)
        cam = camera_for(lo, hi, up, aspect, toward=best[1])
    return View(cam, lo, hi, "solids", kind)


def run_camera(run_dir: str, manifest: dict, frames, aspect: float, warnings: list | None = None) -> View:
    """The fixed camera of one run over ``frames`` (``scene_view`` of that run alone)."""
    return scene_view([(run_dir, manifest, frames)], aspect, warnings)


# -- reading frames ------------------------------------------------------------------------------
def _place(arr, meta, shape, fill: float):
    out = np.full(shape, fill, dtype=np.float32)
    if arr.size:
        lo = np.asarray(meta["lo"], dtype=int)
        a0 = np.maximum(lo, 0)
        a1 = np.minimum(lo + np.asarray(arr.shape[:3]), shape)
        if np.all(a1 > a0):
            src = tuple(slice(int(s - l), int(e - l)) for s, e, l in zip(a0, a1, lo))
            out[a0[0]:a1[0], a0[1]:a1[1], a0[2]:a1[2]] = arr[src]
    return out


def frame_grids(run_dir: str, manifest: dict, frame: dict, names=("temperature", "flame", "density")):
    """name -> (nx, ny, nz) float32 array on the full fluid grid of the frame's VDB grids ``names``
    (None for one the file lacks); None when the frame has no VDB. Voxels outside a grid's active
    box hold its background: ambient [K] for ``temperature`` (whether the file's background is
    0 K or the ambient temperature: non-positive temperatures, i.e. a 0 K background, read as
    ambient), 0 for the others. Raises VDBUnavailable without OpenVDB."""
    rel = (frame.get("files") or {}).get("vdb")
    if not rel:
        return None
    from .output.vdb import read_grids

    grids = read_grids(os.path.join(run_dir, rel))
    shape = tuple(int(n) for n in manifest["grid"]["shape"])
    ambient = ambient_temperature(manifest)
    out = {}
    for name in names:
        if name not in grids or grids[name][0].ndim != 3:
            out[name] = None
            continue
        fill = ambient if name == "temperature" else 0.0
        a = _place(*grids[name], shape, fill)
        if name == "temperature":
            a[~(a > 0.0)] = ambient  # a 0 K background (and NaN) is ambient air
        out[name] = a
    return out


def grid_field(run_dir: str, manifest: dict, frame: dict, name: str, fill: float = 0.0):
    """A VDB grid of a frame on the full fluid grid (nx, ny, nz), voxels outside its active box set
    to ``fill``; None when the frame has no VDB or the grid is not in it. Raises VDBUnavailable
    without OpenVDB."""
    rel = (frame.get("files") or {}).get("vdb")
    if not rel:
        return None
    from .output.vdb import read_grids

    grids = read_grids(os.path.join(run_dir, rel))
    if name not in grids:
        return None
    return _place(*grids[name], tuple(int(n) for n in manifest["grid"]["shape"]), fill)


def solid_meshes(run_dir: str, frame: dict) -> dict:
    """Solid name -> pyvista PolyData of the frame's deformed surface (world space, [m]) with its
    vertex arrays ``temperature`` [K] and ``char`` [0..1] where the file has them; VTP is preferred,
    PLY is the fallback (read with ``output.meshes.read_ply``, which keeps them; VTK's reader
    drops them)."""
    import pyvista as pv

    from .output.meshes import read_ply

    out = {}
    for name, files in ((frame.get("files") or {}).get("meshes") or {}).items():
        for fmt in ("vtp", "ply"):
            rel = files.get(fmt)
            if rel and os.path.isfile(os.path.join(run_dir, rel)):
                path = os.path.join(run_dir, rel)
                if fmt == "ply":
                    try:
                        verts, faces, arrays = read_ply(path)
                    except ValueError:  # not firesim's own PLY layout
                        mesh = pv.read(path)
                    else:
                        cells = np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).ravel()
                        mesh = pv.PolyData(verts, cells if len(faces) else None)
                        for key, a in arrays.items():
                            mesh.point_data[key] = a
                else:
                    mesh = pv.read(path)
                if mesh.n_points:
                    out[name] = mesh
                break
    return out


def _ramp(stops, x) -> np.ndarray:
    """(..., 3) RGB of ``x`` on piecewise-linear (position, RGB) ``stops`` (clamped at the ends)."""
    x = np.asarray(x, dtype=np.float64)
    pos = np.array([p for p, _ in stops], dtype=np.float64)
    return np.stack([np.interp(x, pos, [c[ch] for _, c in stops]) for ch in range(3)], axis=-1)


def solid_colors(temperature, char=None) -> np.ndarray:
    """(V, 3) RGB in [0, 1] of solid vertices from their temperature [K] and char [0..1] (None: 0).

    Virgin wood is ``WOOD_COLOR``; char c blends it toward ``CHAR_COLOR`` by c. Above
    ``EMBER_START`` the surface glows whatever its char: the colour blends into the ``GLOW_RAMP``
    colour of its temperature by (T - EMBER_START) / (EMBER_FULL - EMBER_START), clamped to [0, 1].
    """
    T = np.atleast_1d(np.asarray(temperature, dtype=np.float64))
    c = np.zeros_like(T) if char is None else np.clip(np.asarray(char, dtype=np.float64), 0.0, 1.0)
    base = (1.0 - c)[:, None] * np.asarray(WOOD_COLOR)[None, :] + c[:, None] * np.asarray(CHAR_COLOR)[None, :]
    g = np.clip((T - EMBER_START) / (EMBER_FULL - EMBER_START), 0.0, 1.0)[:, None]
    return (1.0 - g) * base + g * _ramp(GLOW_RAMP, T)


def fire_colors(temperature, ambient: float, t_max: float) -> np.ndarray:
    """(..., 3) RGB of gas temperatures [K] on ``FIRE_RAMP`` over ambient .. t_max."""
    s = (np.asarray(temperature, dtype=np.float64) - ambient) / max(t_max - ambient, 1e-12)
    return _ramp(FIRE_RAMP, np.clip(s, 0.0, 1.0))


def fire_clear_rise(manifest: dict) -> float:
    """The temperature rise [K] up to which the fire is transparent for this run: FLAME_CLEAR_RISE
    when it burns fuel (a frame with fuel in the gas or injected into it), else FIRE_CLEAR_RISE."""
    for f in manifest.get("frames") or []:
        fl = (f.get("fluid") or {}) if isinstance(f, dict) else {}
        if (fl.get("fuel_total") or 0.0) > 0.0 or (fl.get("fuel_injected_total") or 0.0) > 0.0:
            return FLAME_CLEAR_RISE
    return FIRE_CLEAR_RISE


def fire_opacity(temperature, ambient: float, clear: float = FIRE_CLEAR_RISE) -> np.ndarray:
    """The fire's opacity per GAS_UNIT_LENGTH at gas temperatures [K]: 0 up to ambient + ``clear``
    (``fire_clear_rise``), rising linearly to FIRE_OPACITY at ambient + FIRE_FULL_RISE, and that above."""
    T = np.asarray(temperature, dtype=np.float64)
    return FIRE_OPACITY * np.clip((T - ambient - clear) / (FIRE_FULL_RISE - clear), 0.0, 1.0)


def smoke_opacity(density) -> np.ndarray:
    """Smoke's opacity per GAS_UNIT_LENGTH at smoke densities [kg/m^3]: that of soot,
    1 - exp(-SMOKE_EXTINCTION density GAS_UNIT_LENGTH)."""
    rho = np.maximum(np.asarray(density, dtype=np.float64), 0.0)
    return 1.0 - np.exp(-SMOKE_EXTINCTION * rho * GAS_UNIT_LENGTH)


def gas_volume(run_dir: str, manifest: dict, frame: dict, lo, hi, t_max: float = T_MAX_DEFAULT,
               mode: str = "both"):
    """The frame's gas inside the box [lo, hi] [m] as a pyvista ImageData with point arrays
    ``temperature`` [K] and ``density`` [kg/m^3] (smoke), or None when nothing would show (``mode``
    "off", no VDB, or no fire and no smoke that ``fire_opacity`` / ``smoke_opacity`` make visible).
    The grids (points at cell centres) are refined by cubic interpolation (clamped to each grid's
    range), up to GAS_MAX_REFINE times, so that the box's largest extent holds GAS_SAMPLES samples.
    Raises VDBUnavailable without OpenVDB."""
    if mode == "off":
        return None
    grids = frame_grids(run_dir, manifest, frame, ("temperature", "density"))
    if grids is None or grids.get("temperature") is None:
        return None
    ambient = ambient_temperature(manifest)
    T, rho = grids["temperature"], grids.get("density")
    if rho is None:
        rho = np.zeros_like(T)
    clear = fire_clear_rise(manifest)
    fire = mode in ("both", "fire") and float(fire_opacity(T.max(), ambient, clear)) * 255.0 >= 1.0
    smoke = mode in ("both", "smoke") and float(smoke_opacity(rho.max())) * 255.0 >= 1.0
    if not (fire or smoke):
        return None
    import pyvista as pv

    g = manifest["grid"]
    dx, origin = float(g["dx"]), np.asarray(g["origin"], dtype=float)
    shape = np.asarray(T.shape)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    i0 = np.clip(np.floor((lo - origin) / dx - 0.5).astype(int), 0, shape - 1)
    i1 = np.clip(np.ceil((hi - origin) / dx - 0.5).astype(int), 0, shape - 1)
    i0 = np.where(i1 > i0, i0, np.maximum(i1 - 1, 0))
    i1 = np.where(i1 > i0, i1, np.minimum(i0 + 1, shape - 1))
    if np.any(i1 <= i0):
        return None
    crop = tuple(slice(int(a), int(b) + 1) for a, b in zip(i0, i1))
    fields = {"temperature": T[crop], "density": rho[crop]}
    refine = int(np.clip(math.ceil(GAS_SAMPLES * dx / max(float(np.max(hi - lo)), 1e-12)), 1, GAS_MAX_REFINE))
    if refine > 1:
        from scipy.ndimage import map_coordinates

        n = fields["temperature"].shape
        axes = [np.arange((m - 1) * refine + 1, dtype=np.float64) / refine for m in n]
        coords = np.array(np.meshgrid(*axes, indexing="ij"))
        for k, v in fields.items():
            fields[k] = np.clip(map_coordinates(v, coords, order=3, mode="nearest"), v.min(), v.max())
    h = dx / refine
    img = pv.ImageData(dimensions=fields["temperature"].shape, spacing=(h, h, h),
                       origin=tuple(origin + (i0 + 0.5) * dx))
    for k, v in fields.items():
        img.point_data[k] = np.asarray(v, dtype=np.float32).ravel(order="F")
    img.field_data["draw"] = np.array([int(fire), int(smoke)])
    img.field_data["clear"] = np.array([clear])
    return img


def _add_gas(pl, vol, ambient: float, t_max: float) -> None:
    """Add ``gas_volume``'s smoke, then its fire, as volumes (trilinear interpolation) with the
    transfer functions of ``fire_colors`` / ``fire_opacity`` and SMOKE_COLOR / ``smoke_opacity``."""
    from vtkmodules.vtkCommonDataModel import vtkPiecewiseFunction
    from vtkmodules.vtkRenderingCore import vtkColorTransferFunction

    fire, smoke = (bool(v) for v in vol.field_data["draw"])
    if smoke:
        actor = pl.add_volume(vol, scalars="density", clim=(0.0, 1.0), opacity_unit_distance=GAS_UNIT_LENGTH,
                              show_scalar_bar=False, mapper="smart")
        otf, ctf = vtkPiecewiseFunction(), vtkColorTransferFunction()
        otf.AddPoint(0.0, 0.0)
        for rho in np.geomspace(1e-6, 1.0, 61):
            otf.AddPoint(float(rho), float(smoke_opacity(rho)))
        for rho in (0.0, 1.0):
            ctf.AddRGBPoint(rho, *SMOKE_COLOR)
        actor.prop.SetScalarOpacity(otf)
        actor.prop.SetColor(ctf)
        actor.prop.interpolation_type = "linear"
    if fire:
        actor = pl.add_volume(vol, scalars="temperature", clim=(ambient, t_max), opacity_unit_distance=GAS_UNIT_LENGTH,
                              show_scalar_bar=False, mapper="smart")
        otf, ctf = vtkPiecewiseFunction(), vtkColorTransferFunction()
        top = max(t_max, ambient + FIRE_FULL_RISE)
        clear = float(vol.field_data["clear"][0])
        for T in sorted({ambient, ambient + clear, ambient + FIRE_FULL_RISE, top}):
            otf.AddPoint(T, float(fire_opacity(T, ambient, clear)))
        for s_, rgb in FIRE_RAMP:
            ctf.AddRGBPoint(ambient + s_ * (t_max - ambient), *rgb)
        actor.prop.SetScalarOpacity(otf)
        actor.prop.SetColor(ctf)
        actor.prop.interpolation_type = "linear"


def temperature_volume(run_dir: str, manifest: dict, frame: dict):
    """The frame's gas temperature [K] as a pyvista ImageData (points at cell centres), or None."""
    import pyvista as pv

    grids = frame_grids(run_dir, manifest, frame, ("temperature",))
    T = None if grids is None else grids["temperature"]
    if T is None:
        return None
    g = manifest["grid"]
    dx = float(g["dx"])
    img = pv.ImageData(dimensions=T.shape, spacing=(dx, dx, dx),
                       origin=tuple(np.asarray(g["origin"], dtype=float) + 0.5 * dx))
    img.point_data["temperature"] = T.ravel(order="F")
    return img


def _lookup_table(colors, clim):
    """A pyvista LookupTable of (n, 3) RGB ``colors`` over ``clim`` (for a scalar bar)."""
    import pyvista as pv
    from matplotlib.colors import ListedColormap

    lut = pv.LookupTable(cmap=ListedColormap(np.clip(colors, 0.0, 1.0)))
    lut.scalar_range = clim
    return lut


def _wood_lookup_table(clim, n: int = 256):
    """The solids' colours at char 0 over ``clim`` [K]."""
    return _lookup_table(solid_colors(np.linspace(clim[0], clim[1], n)), clim)


def _fire_lookup_table(clim, n: int = 256):
    """The fire's colour map over ``clim`` [K]."""
    return _lookup_table(fire_colors(np.linspace(clim[0], clim[1], n), clim[0], clim[1]), clim)


# -- drawing -------------------------------------------------------------------------------------
def _quiet_vtk():
    """Keep VTK's warnings (e.g. 'bad X server connection' before it falls back to EGL) off stderr."""
    try:
        from vtkmodules.vtkCommonCore import vtkLogger, vtkObject

        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
        vtkObject.GlobalWarningDisplayOff()
    except Exception:  # pragma: no cover - older VTK
        pass


def render_frame(run_dir: str, manifest: dict, frame: dict, size=(800, 600), path: str | None = None,
                 t_max: float = T_MAX_DEFAULT, camera=None, warnings: list | None = None, gas: str = "both",
                 label: str | None = None) -> np.ndarray:
    """Render one frame off screen; returns the (H, W, 3) uint8 image and writes it to ``path`` (PNG).

    Args:
        run_dir: the run directory.
        manifest: its ``run.json`` content.
        frame: one entry of ``manifest["frames"]`` (an entry without files gives the empty scene:
            background and time).
        size: (width, height) [pixels].
        path: PNG to write, or None.
        t_max: top of the colour range [K]; the bottom is the ambient temperature.
        camera: a ``View`` (``run_camera``), or (position, focal_point, view_up) framing the domain;
            default ``run_camera`` of this frame alone.
        warnings: a list that collects problems that do not stop the picture (no OpenVDB ...).
        gas: one of GAS_MODES.
        label: text at the picture's top (a comparison's scene name), or None.
    """
    import pyvista as pv

    from .output.vdb import VDBUnavailable

    if gas not in GAS_MODES:
        raise ValueError(f"gas must be one of {GAS_MODES}, not {gas!r}")
    _quiet_vtk()
    pv.OFF_SCREEN = True
    ambient = ambient_temperature(manifest)
    clim = (ambient, max(float(t_max), ambient + 1.0))
    w, h = int(size[0]), int(size[1])
    if camera is None:
        camera = run_camera(run_dir, manifest, [frame], w / h, warnings)
    if isinstance(camera, View):
        lo, hi = camera.lo, camera.hi
        outline = camera.framing == "domain"
    else:
        lo, hi = domain_bounds(manifest)
        outline = True
    pl = pv.Plotter(off_screen=True, window_size=(w, h))
    try:
        pl.set_background(BACKGROUND)
        if outline:
            dlo, dhi = domain_bounds(manifest)
            pl.add_mesh(pv.Box(bounds=(dlo[0], dhi[0], dlo[1], dhi[1], dlo[2], dhi[2])).outline(),
                        color=OUTLINE_COLOR, line_width=1)
        bar = None  # the lookup table the scalar bar shows (the fire's, else the solids')
        try:
            vol = gas_volume(run_dir, manifest, frame, lo, hi, clim[1], gas)
        except VDBUnavailable as e:
            vol = None
            if warnings is not None and str(e) not in warnings:
                warnings.append(str(e))
        if vol is not None:
            _add_gas(pl, vol, ambient, clim[1])
            if vol.field_data["draw"][0]:
                bar = _fire_lookup_table(clim)
        solids = False
        for name, mesh in solid_meshes(run_dir, frame).items():
            if "temperature" in mesh.point_data:
                char = mesh.point_data["char"] if "char" in mesh.point_data else None
                rgb = solid_colors(mesh.point_data["temperature"], char)
            else:  # a mesh without the temperature property: plain wood
                rgb = np.tile(np.asarray(WOOD_COLOR), (mesh.n_points, 1))
            mesh.point_data["rgb"] = np.round(255 * rgb).astype(np.uint8)
            pl.add_mesh(mesh, scalars="rgb", rgb=True, smooth_shading=True, show_scalar_bar=False,
                        ambient=SOLID_AMBIENT, diffuse=1.0 - SOLID_AMBIENT, specular=0.0)
            solids = True
        if bar is None and solids:
            bar = _wood_lookup_table(clim)
        if bar is not None:
            bar_mapper = pv.DataSetMapper()
            bar_mapper.lookup_table = bar
            bar_mapper.scalar_range = clim
            font = max(6, h // 40)
            pl.add_scalar_bar(title="T [K]", mapper=bar_mapper, vertical=True, position_x=0.86,
                              position_y=0.1, width=0.1, height=0.8, n_labels=3, fmt="%.0f",
                              title_font_size=font + 2, label_font_size=font, color="white")
        pl.add_text(f"t = {float(frame.get('time', 0.0)):.3f} s", position="upper_left", font_size=max(6, h // 50),
                    color="white")
        if label:
            pl.add_text(str(label), position="upper_edge", font_size=max(6, h // 45), color="white")
        pl.camera_position = list(camera)
        pl.camera.view_angle = VIEW_ANGLE_DEG
        pl.camera.clipping_range = _clip_range(camera, lo, hi)
        img = pl.screenshot(None, return_img=True)
    finally:
        pl.close()
    img = np.ascontiguousarray(img[..., :3])
    if path is not None:
        _write_png(path, img)
    return img


def _clip_range(camera, lo, hi):
    """Near/far planes that hold the whole box [lo, hi] (VTK's automatic range is reset by screenshot
    only for visible props; keep it explicit so a frame's content never changes the framing)."""
    pos, focal, _ = (np.asarray(v, dtype=float) for v in camera)
    fwd = (focal - pos) / np.linalg.norm(focal - pos)
    depth = (_corners(lo, hi) - pos) @ fwd
    return max(1e-6, 0.5 * float(depth.min())), 1.5 * float(depth.max())


def _write_png(path: str, img: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.image as mpimg

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    mpimg.imsave(path, img)


def write_video(path: str, images, fps: float) -> None:
    """An H.264 MP4 of equally sized (H, W, 3) uint8 images (odd sizes are padded by one pixel)."""
    import imageio_ffmpeg

    images = list(images)
    h, w = images[0].shape[:2]
    H, W = h + h % 2, w + w % 2
    tmp = path + ".part.mp4"
    gen = imageio_ffmpeg.write_frames(tmp, (W, H), fps=max(float(fps), 1.0), codec="libx264",
                                      pix_fmt_out="yuv420p", macro_block_size=1, ffmpeg_log_level="error")
    gen.send(None)
    try:
        for im in images:
            if (H, W) != im.shape[:2]:
                im = np.pad(im, ((0, H - h), (0, W - w), (0, 0)), mode="edge")
            gen.send(np.ascontiguousarray(im, dtype=np.uint8))
    finally:
        gen.close()
    os.replace(tmp, path)


def _frames_to_render(run_dir: str, manifest: dict, every: int):
    frames = select_frames(manifest, every)
    if not frames:
        n = len(manifest["frames"])
        raise SceneError(f"lists {n} frame{'s' if n != 1 else ''} but none with files to render (VDB or meshes)"
                         if n else "lists no frames yet: nothing to render", source=os.path.join(run_dir, "run.json"))
    return frames


def _spacing(frames) -> float:
    t = np.array([float(f.get("time", 0.0)) for f in frames])
    return float(np.median(np.diff(t))) if len(t) > 1 else math.inf


def pair_frames(frames_a, frames_b) -> list:
    """[(frame of A, frame of B)]: each frame of A with the frame of B nearest to it in simulated
    time [s], where that is closer than half the larger of the two runs' frame spacings (all
    frames of single-frame runs pair)."""
    if not frames_a or not frames_b:
        return []
    tb = np.array([float(f.get("time", 0.0)) for f in frames_b])
    tol = 0.5 * max(_spacing(frames_a), _spacing(frames_b))
    tol = math.inf if not math.isfinite(tol) else tol * (1 + 1e-6) + 1e-12
    pairs = []
    for fa in frames_a:
        k = int(np.argmin(np.abs(tb - float(fa.get("time", 0.0)))))
        if abs(tb[k] - float(fa.get("time", 0.0))) <= tol:
            pairs.append((fa, frames_b[k]))
    return pairs


def _scene_label(manifest: dict, run_dir: str) -> str:
    scene = manifest.get("scene") if isinstance(manifest.get("scene"), dict) else {}
    name = scene.get("name")
    return name[:64] if isinstance(name, str) and name else os.path.basename(os.path.abspath(run_dir))


def render_run(run_dir: str, out_dir: str | None = None, every: int = 1, size=(800, 600), video: bool = True,
               t_max: float = T_MAX_DEFAULT, gas: str = "both", compare: str | None = None) -> dict:
    """Render the listed frames of a run: PNGs ``NAME_0001.png`` (frame index) and ``NAME.mp4``; with
    ``compare`` (another run directory) side-by-side pairs ``NAME_vs_NAMEB_0001.png`` (each panel
    ``size``, the pair twice as wide) and ``NAME_vs_NAMEB.mp4``, this run's frame indices.

    Returns:
        {"out_dir", "pngs": [paths], "video": path or None, "warnings": [text], "view": View}.
    """
    if gas not in GAS_MODES:
        raise SceneError(f"must be one of {', '.join(GAS_MODES)}", source=f"--gas {gas}")
    manifest = load_run(run_dir)
    frames = _frames_to_render(run_dir, manifest, every)
    name = run_name(manifest, run_dir)
    w, h = size
    warnings: list = []
    if compare is not None:
        manifest_b = load_run(compare)
        frames_b = _frames_to_render(compare, manifest_b, 1)
        pairs = pair_frames(frames, frames_b)
        if not pairs:
            raise SceneError(f"no frame at the times of {os.path.join(run_dir, 'run.json')}'s frames "
                             f"(t = {frames[0].get('time', 0.0):g} .. {frames[-1].get('time', 0.0):g} s)",
                             source=os.path.join(compare, "run.json"))
        name = f"{name}_vs_{run_name(manifest_b, compare)}"
        view = scene_view([(run_dir, manifest, [a for a, _ in pairs]), (compare, manifest_b, [b for _, b in pairs])],
                          w / h, warnings)
        labels = (_scene_label(manifest, run_dir), _scene_label(manifest_b, compare))
    else:
        view = run_camera(run_dir, manifest, frames, w / h, warnings)
    out_dir = out_dir or os.path.join(run_dir, "render")
    os.makedirs(out_dir, exist_ok=True)
    pngs, images = [], []
    for item in (pairs if compare is not None else frames):
        if compare is not None:
            fa, fb = item
            img = np.concatenate([render_frame(d, man, f, size, None, t_max, view, warnings, gas, label)
                                  for d, man, f, label in ((run_dir, manifest, fa, labels[0]),
                                                           (compare, manifest_b, fb, labels[1]))], axis=1)
            img[:, w - 1:w + 1] = np.round(255 * np.asarray(SEPARATOR_COLOR)).astype(np.uint8)
        else:
            fa = item
            img = render_frame(run_dir, manifest, fa, size, None, t_max, view, warnings, gas)
        path = os.path.join(out_dir, f"{name}_{int(fa['index']):04d}.png")
        _write_png(path, img)
        images.append(img)
        pngs.append(path)
    mp4 = None
    if video:
        fps = float(((manifest.get("scene") or {}).get("time") or {}).get("fps", 24.0)) / every
        mp4 = os.path.join(out_dir, f"{name}.mp4")
        write_video(mp4, images, fps)
    return {"out_dir": out_dir, "pngs": pngs, "video": mp4, "warnings": warnings, "view": view}


def offscreen_ok():
    """(works, message): whether pyvista can render off screen here."""
    try:
        import pyvista as pv

        _quiet_vtk()
        pv.OFF_SCREEN = True
        pl = pv.Plotter(off_screen=True, window_size=(32, 32))
        pl.add_mesh(pv.Sphere())
        img = pl.screenshot(return_img=True)
        pl.close()
        return img is not None and img.size > 0, f"pyvista {pv.__version__}"
    except Exception as e:
        return False, f"{type(e).__name__}: {e}"
