"""sim/bench/wholerun.py: the raw stand-in for the VDB writer writes exactly the frame's arrays'
bytes, and stands in for the runner's writer only while asked to."""
import os

import numpy as np

from sim.bench import wholerun
from sim.output import vdb
from sim.output.vdb import LevelSetGrid


def _frame():
    rng = np.random.default_rng(0)
    fog = {"density": rng.random((5, 4, 3)), "temperature": rng.random((5, 4, 3)).astype(np.float32)}
    vel = rng.random((5, 4, 3, 3))
    ls = {"match": LevelSetGrid(rng.random((2, 3, 4)).astype(np.float32), (1, 2, 3), 0.001, (0.0, 0.0, 0.0), 0.003),
          "plain": rng.random((5, 4, 3))}
    return fog, vel, ls


def test_raw_write_frame_writes_the_arrays_bytes_as_float32(tmp_path):
    fog, vel, ls = _frame()
    path = str(tmp_path / "f_0001.vdb")
    n = wholerun.raw_write_frame(path, (0, 0, 0), 0.01, fog, vel, ls, backgrounds={"temperature": 293.0},
                                 metadata={"frame": 1})
    want = 4 * (2 * 60 + 180 + 24 + 60)  # float32: two fog grids, the velocity, two level sets
    assert n == want == os.path.getsize(path)
    data = np.fromfile(path, dtype=np.float32)
    parts = [np.asarray(a, dtype=np.float32).ravel() for a in (*fog.values(), vel, ls["match"].values, ls["plain"])]
    np.testing.assert_array_equal(data, np.concatenate(parts))
    assert os.listdir(tmp_path) == ["f_0001.vdb"]  # no temporary file left


def test_raw_vdb_stands_in_only_inside(tmp_path):
    saved = vdb.import_openvdb, vdb.write_frame
    with wholerun.raw_vdb():
        assert vdb.write_frame is wholerun.raw_write_frame
        assert vdb.import_openvdb().LIBRARY_VERSION == ()
    assert (vdb.import_openvdb, vdb.write_frame) == saved


def test_compare_is_a_same_run_ratio():
    off = {"wall_s": 10.0, "outside_s": 1.0, "timed_frames": 10, "substeps": 100}
    on = {"wall_s": 10.5, "outside_s": 1.5, "timed_frames": 10, "substeps": 100}
    c = wholerun.compare(on, off)
    assert abs(c["output_adds"] - 0.05) < 1e-12 and abs(c["output_adds_outside"] - 0.05) < 1e-12
    assert c["same_substeps"]
