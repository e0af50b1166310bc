"""Load a firesim run directory into the Blender application (4.5): the same scene as
``firesim blender`` builds, with the same options after ``--``.

    blender --python scripts/blender_setup.py -- out/match_bend
    blender -b --python scripts/blender_setup.py -- out/match_bend --blend out/match_bend/blender/match_bend.blend
    blender -b --python scripts/blender_setup.py -- out/match_bend --render 60,120 --samples 128

What it builds is described in docs/blender.md and in sim/blender/scene.py. This file only puts
firesim's source folder on Blender's module path and calls ``sim.blender.run``: the scene code
needs Blender's own ``bpy`` and numpy (and OpenVDB's module, which Blender bundles, to measure the
flame), not the rest of firesim, so Blender's Python runs it as it is. It also runs with the bpy
module from PyPI: ``python scripts/blender_setup.py -- DIR ...``.
"""
import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from sim.blender import add_arguments, run  # noqa: E402  (after the path above)


def main() -> int:
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="blender --python scripts/blender_setup.py --")
    add_arguments(p)
    p.add_argument("--save", dest="blend", metavar="FILE.blend", help=argparse.SUPPRESS)  # the former name of --blend
    args = p.parse_args(argv)
    return run(args, quiet=False)


if __name__ == "__main__":
    rc = main()
    import bpy

    if rc and bpy.app.background:  # in the application's window the error is printed and Blender stays open
        sys.exit(rc)
