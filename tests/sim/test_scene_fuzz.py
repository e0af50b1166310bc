"""Property-based: random and broken scenes either load or raise SceneError, never anything else."""
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.scene import load_scene, scene_from_dict
from sim.schema import SceneError

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENES = [os.path.join(ROOT, "scenes", f) for f in sorted(os.listdir(os.path.join(ROOT, "scenes")))
          if f.endswith(".toml")]
KEYS = ["domain", "time", "fluid", "ffd", "solids", "ignition", "output", "device", "seed", "name",
        "size", "resolution", "gravity", "cfl", "fps", "frames", "shape", "kind", "material", "pose",
        "boundary", "x_min", "temperature", "start", "end", "alpha", "beta", "segments", "match", "a"]
scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
values = st.recursive(scalars, lambda c: st.one_of(st.lists(c, max_size=4),
                                                   st.dictionaries(st.sampled_from(KEYS), c, max_size=4)),
                      max_leaves=12)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(KEYS), values, max_size=5))
def test_random_scene_dicts_load_or_raise_scene_error(data):
    data = {k: v for k, v in data.items() if v is not None}
    try:
        scene_from_dict(data)
    except SceneError as e:
        assert str(e)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(st.sampled_from(SCENES), st.integers(0, 10**6), st.integers(0, 40),
       st.sampled_from(["", "=", "[", "]", "\"", "x", "-1", "1e9", "{", "\n", "nan", "[[a]]"]))
def test_mutated_scene_files_load_or_raise_scene_error(tmp_path, path, pos, cut, insert):
    text = open(path).read()
    pos = pos % (len(text) + 1)
    broken = text[:pos] + insert + text[pos + cut:]
    p = tmp_path / "broken.toml"
    p.write_text(broken)
    try:
        load_scene(str(p))
    except SceneError as e:
        assert str(e)
