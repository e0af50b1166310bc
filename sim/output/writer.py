"""The background frame writer: one thread that writes a run's files while the next frame simulates.

The runner copies each frame's output to the host on the main thread (numpy arrays, surfaces, the
checkpoint's arrays) and hands it over as a job, a function of no arguments; the writer runs the
jobs one at a time in the order given, so a frame's files, its listing in ``run.json`` and its
checkpoint keep their order. At most ``depth`` jobs are in flight (queued or being written):
``submit`` blocks while the writer is that far behind, so the host memory held for output stays
bounded (``depth`` frames).

A job that raises stops the writer: the jobs queued after it are dropped, and the exception is
raised again on the main thread by the next ``submit`` or ``wait``. ``stop`` (for a run that ends
on an error or an interruption) lets the writer finish what it was handed, or stop at the first
error, and never raises.
"""
from __future__ import annotations

import collections
import threading

DEPTH = 2
"""Frames in flight by default: the one being written and one waiting."""


class FrameWriter:
    def __init__(self, depth: int = DEPTH, name: str = "firesim-writer"):
        if depth < 1:
            raise ValueError(f"FrameWriter: depth {depth} must be >= 1")
        self.depth = int(depth)
        self._cond = threading.Condition()
        self._jobs = collections.deque()
        self._busy = False
        self._closed = False
        self._error = None  # the exception of the job that stopped the writer
        self._thread = threading.Thread(target=self._main, name=name, daemon=True)
        self._thread.start()

    # -- the main thread ---------------------------------------------------------------------------
    def submit(self, job) -> None:
        """Queue ``job`` (waits while ``depth`` jobs are in flight); raises a failed job's exception."""
        with self._cond:
            while self._error is None and not self._closed and len(self._jobs) + self._busy >= self.depth:
                self._cond.wait(0.5)
            self._raise()
            if self._closed:
                raise RuntimeError("FrameWriter: submit after stop")
            self._jobs.append(job)
            self._cond.notify_all()

    def wait(self) -> None:
        """Wait until every job handed over is written; raises a failed job's exception."""
        with self._cond:
            while self._error is None and (self._jobs or self._busy):
                self._cond.wait(0.5)
            self._raise()

    def stop(self) -> None:
        """Finish the jobs handed over (up to the first that fails), end the thread; never raises."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        while self._thread.is_alive():
            self._thread.join(0.5)

    @property
    def error(self):
        """The exception of the job that stopped the writer, or None."""
        return self._error

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    # -- the writer thread -------------------------------------------------------------------------
    def _main(self) -> None:
        while True:
            with self._cond:
                while not self._jobs and not self._closed:
                    self._cond.wait()
                if not self._jobs:
                    return
                job = self._jobs.popleft()
                self._busy = True
            try:
                job()
            except BaseException as e:  # noqa: BLE001 - handed to the main thread
                with self._cond:
                    self._error = e
                    self._jobs.clear()
                    self._busy = False
                    self._cond.notify_all()
                return
            with self._cond:
                self._busy = False
                self._cond.notify_all()
