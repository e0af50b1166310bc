"""docs/scenes.md, generated from the scene schema (``firesim docs > docs/scenes.md``)."""
from __future__ import annotations

from .scene import BurnerConfig, IgnitionConfig, Keyframe, Scene, SolidConfig
from .schema import describe

INTRO = """# Scene files

A scene is one TOML file that describes a whole run. Every key has a default; units are SI.
This page is generated from the schema by `firesim docs` (a test checks that it is current).

- Solids are tables under `[solids.NAME]`, hot regions under `[ignition.NAME]`, gas burners under
  `[burner.NAME]`.
- `[ffd]` holds FFD defaults for every solid; `[solids.NAME.ffd]` overrides single keys.
- Any key can be overridden on the command line: `firesim run SCENE --set domain.resolution=32
  --set solids.match.ffd.alpha=0.5`. Values are read as TOML (`--set domain.gravity=[0,0,-9.81]`).
- Mistakes (syntax, unknown keys, wrong types, values out of range, missing mesh files) are
  reported on stderr with file, line and key, exit code 2: `firesim validate SCENE` checks a
  scene without running it.

## Limits

Beyond each key's own bounds (the tables below), `firesim validate` and `firesim run` refuse, with
exit code 2 and the key named:

- Names that end up in file names (the scene's `name`, and those of `[solids.NAME]`,
  `[ignition.NAME]` and `[burner.NAME]`) other than
  {name_rule}: no paths, dots, spaces or control characters.
  A name taken from the scene file's name has other characters replaced by `_`. A solid may not
  be named like a gas grid ({gas_grids}) or start with `char_`.
- Tables and arrays nested more than {nesting} deep (in the file or through `--set`).
- Numbers that are not finite, or other than 0 and smaller than {min_mag:g} or larger than {max_mag:g}
  in magnitude (a float32 holds them); integers beyond {max_int} in magnitude.
- A temperature the scene sets (ambient, igniters, burners, initial, flame, ignition and pyrolysis
  temperatures) that is not below `domain.max_temperature`; during a run, a gas or solid
  temperature above it stops the run at that frame, as a NaN does (exit code 1).
- A solid larger than the domain along an axis, or entirely outside it; an igniter entirely
  outside the domain. Allowed with a warning: a solid partly outside the domain, an igniter that
  touches no solid (in a scene with solids), an igniter or burner that turns on after the last
  frame.
- A scene whose grids and lattices need more memory than the machine has: the estimate (bytes per
  fluid cell, per local solid cell, per FFD lattice cell) is checked before anything is allocated,
  naming the key of the largest part (`domain.resolution`, `solids.NAME.cell_size`,
  `solids.NAME.ffd.segments`, `sheet_dims` or `box_dims`) and the estimate.
- A frame that would make a solid sub-cycle more than {solid_steps:,} times (`firesim run` only:
  the solid is built first).
- `firesim run --frames N` beyond the bound of `time.frames`.
"""


BURNER_INTRO = """A gas burner injects fuel gas at `heat_release_rate / fluid.heat_of_combustion` [kg/s],
spread over the gas cells it covers by each cell's share of its volume (the total is exact, also for
a burner smaller than a cell). A disc lies perpendicular to `domain.gravity`, whichever way that
points. The fluid model burns fuel only above `fluid.ignition_temperature` and has no flame speed,
so nothing lights the fuel at the outlet but the pilot, which holds the burner's cells (those at
least about half covered) at least at `pilot_temperature` (its heat adds to the burner's;
`python -m sim.bench.plume` reports it).
The mean flame height against Heskestad's correlation: [validation.md](validation.md).
"""


def _table(rows) -> str:
    out = ["| key | type | default | unit | allowed | meaning |", "|---|---|---|---|---|---|"]
    for key, tp, default, unit, allowed, doc in rows:
        out.append(f"| `{key}` | {tp} | `{default}` | {unit} | {allowed} | {doc} |")
    return "\n".join(out) + "\n"


def scene_reference() -> str:
    from .resources import MAX_SOLID_SUBSTEPS_PER_FRAME
    from .scene import GAS_GRIDS
    from .schema import MAX_INT, MAX_MAGNITUDE, MAX_NESTING, MIN_MAGNITUDE, NAME_RULE

    parts = [INTRO.format(name_rule=NAME_RULE, gas_grids=", ".join(f"`{g}`" for g in GAS_GRIDS),
                          nesting=MAX_NESTING, min_mag=MIN_MAGNITUDE, max_mag=MAX_MAGNITUDE, max_int=MAX_INT,
                          solid_steps=MAX_SOLID_SUBSTEPS_PER_FRAME)]
    rows = describe(Scene, "")
    top = [r for r in rows if "." not in r[0] and r[0] not in ("solids", "ignition", "burner")]
    parts.append("\n## Top level\n\n" + _table(top))
    for section in ("domain", "time", "fluid", "ffd", "rigid", "output"):
        sec = [r for r in rows if r[0].startswith(section + ".")]
        parts.append(f"\n## [{section}]\n\n" + _table(sec))
    parts.append("\n## [solids.NAME]\n\n" + _table(describe(SolidConfig, "solids.NAME")))
    parts.append("\nA scripted pose's `keyframes` is an array of tables with these keys:\n\n"
                 + _table(describe(Keyframe, "keyframes[]")))
    parts.append("\n## [ignition.NAME]\n\n" + _table(describe(IgnitionConfig, "ignition.NAME")))
    parts.append("\n## [burner.NAME]\n\n" + BURNER_INTRO + "\n" + _table(describe(BurnerConfig, "burner.NAME")))
    return "".join(parts)
