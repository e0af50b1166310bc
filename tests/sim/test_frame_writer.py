"""The background frame writer (sim/output/writer.py): jobs in order on one thread, at most
``depth`` in flight, the first failure stops it and is raised on the caller's thread."""
import threading
import time

import pytest

from sim.output.writer import FrameWriter


def test_jobs_run_in_order_on_one_other_thread():
    w = FrameWriter()
    seen = []
    for i in range(10):
        w.submit(lambda i=i: seen.append((i, threading.current_thread().name)))
    w.wait()
    w.stop()
    assert [i for i, _ in seen] == list(range(10))
    assert {name for _, name in seen} == {"firesim-writer"}


def test_submit_waits_while_depth_jobs_are_in_flight():
    w = FrameWriter(depth=2)
    gate = threading.Event()
    w.submit(gate.wait)  # being written
    w.submit(lambda: None)  # waiting
    t = threading.Thread(target=w.submit, args=(lambda: None,))
    t.start()
    time.sleep(0.3)
    assert t.is_alive()  # the third waits for a slot
    gate.set()
    t.join(10)
    assert not t.is_alive()
    w.wait()
    w.stop()


def test_a_failed_job_drops_the_rest_and_is_raised_on_the_next_call():
    w = FrameWriter(depth=3)
    done = []
    gate = threading.Event()

    def fail():
        gate.wait()
        raise OSError(28, "No space left on device")

    w.submit(fail)
    w.submit(lambda: done.append(2))
    gate.set()
    with pytest.raises(OSError, match="No space"):
        w.wait()
    with pytest.raises(OSError):
        w.submit(lambda: done.append(3))
    w.stop()  # never raises
    assert done == [] and isinstance(w.error, OSError)


def test_stop_finishes_what_was_handed_over():
    w = FrameWriter(depth=2)
    done = []
    w.submit(lambda: (time.sleep(0.2), done.append(1)))
    w.submit(lambda: done.append(2))
    w.stop()
    assert done == [1, 2]
    with pytest.raises(RuntimeError, match="after stop"):
        w.submit(lambda: None)
