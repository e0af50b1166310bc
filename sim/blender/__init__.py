"""``firesim blender DIR``: a run directory as a Blender 4.5 scene, rendered with Cycles or saved
as a .blend.

    firesim blender out/demo --render 60,120 --size 960,540 --samples 64
    firesim blender out/demo --blend out/demo/blender/match_bend.blend

It needs Blender's Python module ``bpy`` (``pip install -e .[blender]``: bpy 4.5 from PyPI, for
Python 3.11), imported only inside the command. The scene (``sim.blender.scene``) is worked out by
``sim.blender.plan`` (frames, camera, shading strengths) and built by ``sim.blender.scene``; the
same code runs inside the Blender application through ``scripts/blender_setup.py``, which takes the
same options after ``--``. This package imports only the standard library at import time.

PNGs go to ``DIR/blender/NAME_0001.png`` (NAME the scene's name), the only folder this command
writes in the run directory; ``--blend FILE`` writes the .blend where it is told.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile

INSTALL_HINT = ("firesim blender needs Blender's Python module bpy (Blender 4.5 for Python 3.11): "
                "pip install -e .[blender]")
RENDER_DIR = "blender"


def _size(text: str):
    try:
        w, h = (int(p) for p in text.lower().replace("x", ",").split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size {text!r}: expected W,H in pixels, e.g. 960,540") from None
    if not (16 <= w <= 16384 and 16 <= h <= 16384):
        raise argparse.ArgumentTypeError(f"--size {text!r}: width and height must be 16 to 16384 pixels")
    return w, h


def _samples(text: str):
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--samples {text!r}: not an integer") from None
    if not 1 <= n <= 1 << 16:
        raise argparse.ArgumentTypeError(f"--samples {n}: must be 1 to 65536")
    return n


def _scale(text: str):
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: not a number") from None
    if not 0.0 <= x <= 1e6:
        raise argparse.ArgumentTypeError(f"{text}: must be 0 to 1e6")
    return x


def add_arguments(p) -> None:
    """The options of ``firesim blender`` (and of scripts/blender_setup.py after ``--``)."""
    p.add_argument("dir", help="run directory (holds run.json)")
    p.add_argument("--render", metavar="FRAMES",
                   help="render these frames with Cycles to DIR/blender/NAME_0001.png ...: e.g. 60, 1,5, 1-10 or all")
    p.add_argument("--blend", metavar="FILE", help="save the scene as this .blend file")
    p.add_argument("--size", type=_size, default=(960, 540), metavar="W,H",
                   help="image size in pixels (default 960,540)")
    p.add_argument("--samples", type=_samples, default=64, metavar="N", help="Cycles samples per pixel (default 64)")
    p.add_argument("--flame-scale", type=_scale, default=1.0, metavar="F",
                   help="multiply the flame's emission strength (default 1: the brightest flame column at "
                        "radiance 8)")
    p.add_argument("--smoke-scale", type=_scale, default=1.0, metavar="F",
                   help="multiply the smoke's density (default 1: optical depth 1 through the thickest smoke)")
    p.add_argument("--no-meshes", dest="meshes", action="store_false", help="leave the solid meshes out")


def add_parser(sub) -> None:
    p = sub.add_parser("blender", help="a run as a Blender scene: render frames with Cycles or save a .blend (bpy)")
    add_arguments(p)


@contextlib.contextmanager
def _quiet():
    """Send what Blender prints (C-level stdout and stderr: render progress, importer timings) to a
    temporary file; yield a function that prints a line to the real stdout. The tail of Blender's
    output is shown on stderr only when the block fails unexpectedly (not for the errors that
    ``run`` reports in one line)."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = os.dup(1), os.dup(2)
    except OSError:  # no descriptors to redirect
        yield print
        return
    real = os.fdopen(os.dup(saved[0]), "w")

    def say(text):
        real.write(text + "\n")
        real.flush()

    with tempfile.TemporaryFile() as cap:
        os.dup2(cap.fileno(), 1)
        os.dup2(cap.fileno(), 2)
        failed = False
        try:
            yield say
        except (ValueError, RuntimeError):  # reported in one line by the caller (RunDirError, a bpy operator's error)
            raise
        except BaseException:
            failed = True
            raise
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            real.close()
            if failed:
                cap.seek(0)
                tail = cap.read().decode("utf-8", "replace").splitlines()[-20:]
                if tail:
                    sys.stderr.write("blender's output before the error:\n" + "\n".join(tail) + "\n")


def render_dir(run_dir: str) -> str:
    """``DIR/blender``, refused (RunDirError) when it is a link or resolves outside the run."""
    from .plan import RunDirError, inside

    path = os.path.join(run_dir, RENDER_DIR)
    if os.path.islink(path) or (os.path.lexists(path) and not os.path.isdir(path)):
        raise RunDirError(f"{path}: not a directory of the run (a link or a file): move it away")
    return inside(run_dir, RENDER_DIR)


def run(args, quiet: bool = True) -> int:
    """Build the scene of ``args.dir`` in the current Blender session, then render and save as
    asked. Returns the exit code (2 with a one-line message for a bad run directory or option)."""
    from . import plan

    try:
        manifest = plan.load_manifest(args.dir)
        vdb, meshes = plan.frame_files(args.dir, manifest)
        listed = sorted({i for i, _ in vdb} | {i for items in meshes.values() for i, _ in items})
        if not listed:
            raise plan.RunDirError(f"{args.dir}: run.json lists no frame with files yet")
        frames = plan.parse_frames(args.render, listed[0], listed[-1]) if args.render else []
        out_dir = render_dir(args.dir) if frames else None
        blend = os.path.abspath(args.blend) if args.blend else None
        if blend and not blend.endswith(".blend"):
            raise plan.RunDirError(f"--blend {args.blend}: the file name must end in .blend")
        if blend and os.path.realpath(os.path.dirname(blend)) == os.path.realpath(os.path.join(args.dir, RENDER_DIR)):
            os.makedirs(render_dir(args.dir), exist_ok=True)  # the run's own folder for it: made as the PNGs' is
        if blend and not os.path.isdir(os.path.dirname(blend)):
            raise plan.RunDirError(f"--blend {args.blend}: no such directory {os.path.dirname(blend)}")
    except (plan.RunDirError, ValueError) as e:
        print(f"firesim: error: {e}", file=sys.stderr)
        return 2
    from . import scene

    ctx = _quiet() if quiet else contextlib.nullcontext(print)
    warnings = []
    try:
        with ctx as say:
            built = scene.build(args.dir, size=args.size, samples=args.samples, flame_scale=args.flame_scale,
                                smoke_scale=args.smoke_scale, meshes=args.meshes, log=say)
            if blend:
                scene.save(blend)
                say(f"blender: saved {blend}")
            if frames:
                _, warnings = scene.render(frames, out_dir, built["name"], log=say, gas=built["gas"])
    except plan.RunDirError as e:
        print(f"firesim: error: {e}", file=sys.stderr)
        return 2
    except RuntimeError as e:  # what a bpy operator reports (a file it cannot read or write)
        text = " ".join(str(e).split())[:300]
        print(f"firesim: error: blender: {text}", file=sys.stderr)
        return 2
    for w in warnings:
        print(f"firesim: warning: {w}", file=sys.stderr)
    return 0


def main(args) -> int:
    try:
        import bpy  # noqa: F401
    except ImportError as e:
        reason = "" if getattr(e, "name", None) == "bpy" else f" ({e})"
        print(f"firesim: error: {INSTALL_HINT}{reason}", file=sys.stderr)
        return 2
    return run(args)
