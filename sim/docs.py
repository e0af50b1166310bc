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
    parts = [INTRO]
    rows = describe(Scene, "")
    top = [r for r in rows if "." not in r[0] and r[0] not in ("solids", "ignition", "burner")]
    parts.append("\n## Top level\n\n" + _table(top))
    for section in ("domain", "time", "fluid", "ffd", "output"):
        sec = [r for r in rows if r[0].startswith(section + ".")]
        parts.append(f"\n## [{section}]\n\n" + _table(sec))
    parts.append("\n## [solids.NAME]\n\n" + _table(describe(SolidConfig, "solids.NAME")))
    parts.append("\nA scripted pose's `keyframes` is an array of tables with these keys:\n\n"
                 + _table(describe(Keyframe, "keyframes[]")))
    parts.append("\n## [ignition.NAME]\n\n" + _table(describe(IgnitionConfig, "ignition.NAME")))
    parts.append("\n## [burner.NAME]\n\n" + BURNER_INTRO + "\n" + _table(describe(BurnerConfig, "burner.NAME")))
    return "".join(parts)
