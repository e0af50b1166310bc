"""Checkpoints save exactly the parts' typed states, and those states are complete: a coupled run
resumed from a checkpoint holds every array of every part bit for bit equal to the uninterrupted
run's, scratch included (an array that carries information across substeps but is missing from
its part's state makes this fail)."""
import dataclasses
import os

import numpy as np
import pytest
import warp as wp

from sim import checkpoint, load_scene
from sim.simulation import Simulation

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MATCH = os.path.join(ROOT, "scenes", "match_bend.toml")
TINY = ["domain.resolution=12", "time.fps=30", "time.max_substeps=4"]


def all_arrays(obj, prefix="", seen=None):
    """Every Warp array reachable from ``obj`` through attributes, lists, tuples and dicts of
    firesim's own objects (the parts, their stages and their states), by path."""
    seen = set() if seen is None else seen
    out = {}
    if id(obj) in seen:
        return out
    seen.add(id(obj))
    if isinstance(obj, wp.array):
        out[prefix] = obj
        return out
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, (list, tuple)):
        items = enumerate(obj)
    elif type(obj).__module__.split(".")[0] in ("fluid", "solid", "coupling", "sim") and hasattr(obj, "__dict__"):
        items = vars(obj).items()
    else:
        return out
    for k, v in items:
        out.update(all_arrays(v, f"{prefix}.{k}", seen))
    return out


def parts(sim):
    return {"fluid": sim.fluid, "bodies": sim.bodies, "coupler": sim.coupler}


def test_checkpoint_holds_exactly_the_state_fields_and_its_format(tmp_path):
    sim = Simulation(load_scene(MATCH, TINY))
    sim.advance_frame()
    path = str(tmp_path / "c.npz")
    checkpoint.save(path, sim.states(), {"frame": 1})
    with np.load(path) as z:
        keys = set(z.files)
    expected = {k for k, *_ in checkpoint.walk(sim.states())}
    assert {k for k in keys if not k.startswith("__")} == expected
    assert int(np.load(path)["__format_version__"]) == checkpoint.FORMAT_VERSION
    # the fluid's checkpointed arrays are its FluidState fields, no scratch
    fluid_keys = {k.split(".", 1)[1] for k in expected if k.startswith("fluid.")}
    assert fluid_keys == {f.name for f in dataclasses.fields(sim.fluid.state)}
    assert not any("scratch" in k or "_adv" in k for k in expected)


def test_a_checkpoint_of_another_format_or_scene_is_refused_untouched(tmp_path):
    sim = Simulation(load_scene(MATCH, TINY))
    path = str(tmp_path / "c.npz")
    checkpoint.save(path, sim.states(), {})
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    data["__format_version__"] = np.asarray(1)
    old = str(tmp_path / "old.npz")
    np.savez(old, **data)
    before = sim.fluid.temperature.numpy().copy()
    with pytest.raises(ValueError, match="format 1"):
        checkpoint.load(old, sim.states())
    data["__format_version__"] = np.asarray(checkpoint.FORMAT_VERSION)
    del data["fluid.pressure"]
    np.savez(old, **data)
    with pytest.raises(ValueError, match=r"missing \['fluid.pressure'\]"):
        checkpoint.load(old, sim.states())
    assert np.array_equal(sim.fluid.temperature.numpy(), before)


def test_fluid_arrays_are_state_scratch_or_stage_buffers():
    """Every Warp array a FluidSolver holds is in its state, its scratch, or a stage object's own
    buffers (advector, projector, pressure solver: rewritten before being read in every
    substep); none hangs off the solver unclassified."""
    sim = Simulation(load_scene(MATCH, TINY))
    f = sim.fluid
    arrays = all_arrays(f)
    allowed = (".state.", ".scratch.", ".advector.", ".projector.", ".pressure_solver.", ".port.")
    stray = [k for k in arrays if not k.startswith(allowed)]
    assert stray == [], f"arrays neither state nor scratch: {stray}"


def test_resumed_coupled_run_equals_the_uninterrupted_run_in_every_array(tmp_path):
    scene = load_scene(MATCH, TINY)
    a = Simulation(scene)
    for _ in range(2):
        a.advance_frame()
    path = str(tmp_path / "checkpoint.npz")
    checkpoint.save(path, a.states(), {})
    b = Simulation(scene)
    b.advance_frame()  # b's arrays now hold another history (frame 1 only)
    checkpoint.load(path, b.states())  # a's frame-2 states into b, as --resume does
    b.time, b.frame, b.substeps_total = a.time, a.frame, a.substeps_total
    b.restored()
    for _ in range(2):
        a.advance_frame()
        b.advance_frame()
    arr_a, arr_b = all_arrays(parts(a)), all_arrays(parts(b))
    assert arr_a.keys() == arr_b.keys()
    def same(x, y):
        return np.array_equal(x, y, equal_nan=x.dtype.kind == "f")

    differ = [k for k in arr_a if not same(arr_a[k].numpy(), arr_b[k].numpy())]
    assert differ == [], f"arrays that differ after resuming: {differ[:10]}"
