"""``firesim``: the command line, a thin layer over the Python API (sim.load_scene, sim.Simulation).

Exit codes: 0 success, 1 a run that failed (NaN, a temperature above domain.max_temperature, a
lattice that could not be kept valid), 2 a user mistake or a problem with files (bad scene, bad
flag, output directory in the way or locked by another run, a file that cannot be read or
written, a corrupt or foreign run.json or checkpoint, a scene too large for the memory here), 130
interrupted (Ctrl-C; continue with --resume). Every exit other than 0 prints one line on stderr,
never a traceback, for anything a user or the machine can cause.
"""
from __future__ import annotations

import argparse
import json
import os
import sys


CUDA_DRIVER_WARNING = "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver"
"""What Warp's native library prints on stderr, at initialisation, on a machine without a GPU."""


def _warp_setup(cuda: bool = False):
    """Initialise Warp quietly: no banner, and no CUDA-driver warning unless ``cuda`` (a CUDA
    device was asked for). Warp prints that warning from C, so stderr is captured while it starts
    and everything else it printed is passed on."""
    os.environ.setdefault("WARP_CACHE_PATH", os.path.expanduser("~/.cache/firesim/warp"))
    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    try:
        from warp._src import context

        if getattr(context, "runtime", None) is not None:  # initialised already: nothing to print
            return wp
    except ImportError:  # another Warp layout: initialise under the capture all the same
        pass
    import tempfile

    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no stderr to capture
        wp.init()
        return wp
    with tempfile.TemporaryFile() as cap:
        os.dup2(cap.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        cap.seek(0)
        text = cap.read().decode("utf-8", "replace")
    kept = [line for line in text.splitlines(True) if cuda or not line.startswith(CUDA_DRIVER_WARNING)]
    if kept:
        sys.stderr.write("".join(kept))
    return wp


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse exits 2 already; keep its message short and on stderr
        self.print_usage(sys.stderr)
        print(f"firesim: error: {message}", file=sys.stderr)
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="firesim", description="Coupled fire-solid simulator on NVIDIA Warp.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run a scene file")
    r.add_argument("scene")
    r.add_argument("--out", help="output directory (default: the scene's output.directory, else out/<name>)")
    r.add_argument("--device", help="cpu, cuda or cuda:N (default: the scene's device)")
    r.add_argument("--frames", type=int, help="stop after this many frames (default: time.frames)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key, e.g. --set domain.resolution=32 (repeatable)")
    r.add_argument("--force", action="store_true",
                   help="start over in a non-empty output directory: removes only firesim's own files there, and "
                        "refuses (exit 2, naming them) when vdb/, meshes/, render/ or plots/ hold others")
    r.add_argument("--resume", action="store_true", help="continue the run in the output directory")

    v = sub.add_parser("validate", help="check a scene file without running it")
    v.add_argument("scene")
    v.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")

    sub.add_parser("info", help="versions, devices, OpenVDB and off-screen rendering")

    d = sub.add_parser("docs", help="print the scene reference (docs/scenes.md) generated from the schema")
    d.add_argument("--check", metavar="FILE", help="exit 1 if FILE differs from the generated text")
    for mod in _command_modules():
        mod.add_parser(sub)
    return p


#: Sub-commands that live in their own modules; each has ``add_parser(sub)`` and ``main(args) -> int``
#: and imports its heavy dependencies (pyvista, matplotlib, dask) only inside ``main``.
COMMAND_MODULES = ("render", "plot", "bench", "sweep", "usd", "blender")


def _command_modules():
    import importlib

    mods = []
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(f"sim.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"sim.{name}":
                continue
            raise
        if hasattr(mod, "add_parser") and hasattr(mod, "main"):
            mods.append(mod)
    return mods


def main(argv=None) -> int:
    from .schema import SceneError

    os.environ.setdefault("WARP_CACHE_PATH", os.path.expanduser("~/.cache/firesim/warp"))
    import warp as wp

    # before anything initialises Warp: no start-up banner, no CUDA-driver warning on a CPU machine
    wp.config.log_level = wp.LOG_ERROR

    args = build_parser().parse_args(argv)
    import warnings

    shown = warnings.showwarning
    warnings.showwarning = _show_warning  # one line each, as firesim's own warnings are printed
    try:
        return _dispatch(args)
    except SceneError as e:
        print(f"firesim: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("firesim: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("firesim: error: out of memory (the scene asks for more than this machine has: lower "
              "domain.resolution, or use larger solid cells)", file=sys.stderr)
        return 2
    except OSError as e:  # a file a command reads or writes outside the run directory's own handling
        where = f"{e.filename}: " if e.filename else ""
        from .runner import os_reason

        print(f"firesim: error: {where}{os_reason(e)}", file=sys.stderr)
        return 2
    finally:
        warnings.showwarning = shown


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """A Python warning (a lattice leaving the domain, a graph capture that failed) as one line."""
    text = str(message)
    text = text[len("firesim: "):] if text.startswith("firesim: ") else text
    print(f"firesim: warning: {text}", file=sys.stderr if file is None else file)


def _print_warnings(scene, frames=None) -> None:
    from .scene import scene_warnings

    for w in scene_warnings(scene, frames):
        print(f"firesim: warning: {w}", file=sys.stderr)


def _dispatch(args) -> int:
    if args.command == "validate":
        from .scene import load_scene

        scene = load_scene(args.scene, args.overrides)
        from .resources import check_memory

        if scene.device == "cpu":
            check_memory(scene, "cpu")
        elif _warp_setup(cuda=True).is_cuda_available():  # a GPU scene checked on a machine without one: no memory to compare
            check_memory(scene, _cuda_device(scene.device))
        _print_warnings(scene)
        d = scene.domain
        print(f"{args.scene}: valid; grid {'x'.join(map(str, d.grid_shape()))} cells of {d.cell_size() * 1000:.3g} mm, "
              f"{scene.time.frames} frames at {scene.time.fps:g} fps, solids: {', '.join(scene.solids) or 'none'}")
        return 0
    if args.command == "info":
        return _info()
    if args.command == "docs":
        from .docs import scene_reference

        text = scene_reference()
        if args.check:
            with open(args.check) as fh:
                if fh.read() != text:
                    print(f"{args.check} is out of date: regenerate it with 'firesim docs > {args.check}'",
                          file=sys.stderr)
                    return 1
            return 0
        sys.stdout.write(text)
        return 0
    if args.command == "run":
        return _run(args)
    for mod in _command_modules():
        if args.command == mod.__name__.split(".")[-1]:
            return mod.main(args)
    raise AssertionError(args.command)


def _run(args) -> int:
    from .runner import RunError, Runner
    from .scene import load_scene
    from .schema import SceneError

    from .runner import MAX_FRAMES

    if args.frames is not None and not 1 <= args.frames <= MAX_FRAMES:
        raise SceneError(f"must be between 1 and {MAX_FRAMES} (the bound of time.frames)", source=f"--frames {args.frames}")
    if args.device is not None:
        args.overrides = list(args.overrides) + [f"device={json.dumps(args.device)}"]
    scene = load_scene(args.scene, args.overrides)
    out_dir = args.out or scene.output.directory or os.path.join("out", scene.name)
    if "\0" in out_dir:
        raise SceneError(f"--out {out_dir!r}: a path cannot hold a NUL character")
    scene.output.directory = out_dir
    _print_warnings(scene, args.frames)
    _warp_setup(cuda=scene.device != "cpu")
    progress = _Progress(scene, args.frames or scene.time.frames)
    try:
        runner = Runner(scene, out_dir, frames=args.frames, force=args.force, resume=args.resume,
                        progress=progress.update)
        progress.start(runner.sim.frame)
        runner.run()
    except RunError as e:
        progress.close()
        print(f"firesim: {e}", file=sys.stderr)
        return e.exit_code
    progress.close()
    print(f"output: {os.path.abspath(out_dir)} (run.json, vdb/, meshes/)")
    return 0


class _Progress:
    """A rich progress bar on a terminal; one plain line per frame otherwise."""

    def __init__(self, scene, frames):
        self.frames = frames
        self.tty = sys.stdout.isatty()
        self.bar = None
        if self.tty:
            try:
                import rich.progress  # noqa: F401
            except ImportError:  # e.g. a bare GPU machine: plain lines instead of a bar
                self.tty = False

    def start(self, done):
        if self.tty:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("frame"), MofNCompleteColumn(), BarColumn(), TimeRemainingColumn(),
                                TextColumn("{task.fields[info]}"))
            self.task = self.bar.add_task("run", total=self.frames, completed=done, info="")
            self.bar.start()

    def update(self, rec):
        info = _frame_line(rec)
        if self.bar is not None:
            self.bar.update(self.task, completed=rec["index"], info=info)
        else:
            print(f"frame {rec['index']}/{self.frames} {info}", flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def _frame_line(rec) -> str:
    fl = rec["fluid"]
    sub = f"substeps={rec['substeps']}" + (" (max_substeps: dt longer than cfl/max_dt ask)"
                                           if rec.get("substeps_limited") else "")
    parts = [f"t={rec['time']:.3f}s", sub, f"wall={rec['wall_s']:.2f}s"]
    if fl.get("max_temperature") is not None:
        parts.append(f"Tmax={fl['max_temperature']:.0f}K")
    mass = [s.get("mass") for s in rec.get("solids", {}).values() if s.get("mass") is not None]
    if mass:
        parts.append(f"solid mass={sum(mass) * 1e6:.3f}mg")
    return " ".join(parts)


def _cuda_device(name: str) -> str:
    """The CUDA device a scene asks for, resolved (SceneError where there is none)."""
    from .simulation import resolve_device

    return resolve_device(name)


def _info() -> int:
    import platform

    wp = _warp_setup()
    from .runner import versions

    v = versions()
    print(f"firesim {v['firesim']}  python {v['python']}  warp {v['warp']}  numpy {v['numpy']}")
    print("devices: " + ", ".join(str(d) for d in wp.get_devices())
          + ("" if wp.is_cuda_available() else " (no CUDA driver found: no GPU here)"))
    print(f"kernel cache: {wp.config.kernel_cache_dir}")
    print(f"OpenVDB: {v['openvdb'] or 'not available (apt-get install python3-openvdb; see README)'}")
    print(f"USD (run.usda): {v.get('usd') or 'not available (pip install -e .[usd])'}")
    try:
        from .render import offscreen_ok

        ok, msg = offscreen_ok()
    except Exception as e:  # pragma: no cover - reported, not raised
        ok, msg = False, str(e)
    print(f"off-screen rendering: {'works' if ok else 'unavailable'} ({msg})")
    print(f"platform: {platform.platform()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
