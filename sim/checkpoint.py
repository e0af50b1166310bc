"""Checkpoints: the typed states of the simulation's parts, saved so that a resumed run continues
bit for bit where the checkpoint was taken.

What is saved is exactly the fields of the parts' state dataclasses (``Simulation.states()``:
``fluid.FluidState``, each ``solid.SolidState``, ``coupling.state.CouplerState`` and each
``coupling.state.CoupledSolidState``), nothing found by walking attributes, so scratch buffers
stay out and renaming a private attribute cannot break resume. A field is a Warp array (restored
in place with ``assign``, which keeps captured CUDA graphs valid), a numpy array, a number, a bool,
or a dict / list of arrays. The file carries ``FORMAT_VERSION``; a checkpoint of another format,
or whose fields or shapes do not match the states (another scene, or a firesim whose states
differ), is refused with a message before anything is restored, and so is a file that is not a
checkpoint at all (empty, truncated, corrupt, another program's npz): every such refusal is a
``CheckpointError`` naming the path. ``sim.runner`` adds the run's identity to the extra values
(frame, time, substeps, the scene's hash) and checks it against ``run.json`` before restoring.
"""
from __future__ import annotations

import dataclasses
import os
import zipfile

import numpy as np
import warp as wp

from .output.files import commit, remove_quietly, temp_path_for

FORMAT_VERSION = 2
"""Version of the checkpoint layout (1: every attribute walked; 2: typed states)."""

_VERSION_KEY = "__format_version__"
_SCALARS = (int, float, np.integer, np.floating)


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: unreadable, of another format, or not this run's."""


class _Sink:
    """The file ``np.savez`` writes to. After a failed write (a full disk, a file size limit) or an
    interruption, writes and seeks only move a position, so the zip writer's own clean-up (its
    ``__del__``, run later) cannot fail a second time on a full or closed file."""

    def __init__(self, fh):
        self.fh, self.dead, self.pos = fh, False, 0

    def write(self, b):
        if not self.dead:
            try:
                self.fh.write(b)
            except BaseException:
                self.dead = True
                raise
        self.pos += len(b)
        return len(b)

    def read(self, *args):  # np.savez tells a file from a path by its read
        return self.fh.read(*args)

    def tell(self):
        if not self.dead:
            self.pos = self.fh.tell()
        return self.pos

    def seek(self, offset, whence=0):
        if not self.dead:
            self.pos = self.fh.seek(offset, whence)
        elif whence == 0:
            self.pos = offset
        elif whence == 1:
            self.pos += offset
        return self.pos

    def flush(self):
        if not self.dead:
            self.fh.flush()


def walk(states: dict):
    """Yield (key, owner, name, value) for every field of the state dataclasses in ``states``
    (prefix -> dataclass), in a fixed order (prefixes as given, fields by name); dict and list
    fields yield their items with ``owner`` the container."""
    for prefix, state in states.items():
        if not dataclasses.is_dataclass(state):
            raise TypeError(f"checkpoint: {prefix} is a {type(state).__name__}, not a state dataclass")
        for f in sorted(dataclasses.fields(state), key=lambda f: f.name):
            value = getattr(state, f.name)
            key = f"{prefix}.{f.name}"
            if isinstance(value, (dict, list, tuple)):
                items = sorted(value.items()) if isinstance(value, dict) else enumerate(value)
                for i, item in items:
                    yield f"{key}[{i}]", value, i, item
            else:
                yield key, state, f.name, value


class HostStates(dict):
    """key -> numpy array: every field of the states as ``save`` writes it, copied to the host at
    one moment (``host_states``), so that it can be written later, on another thread, while the
    simulation goes on changing the states."""


def _host_arrays(states: dict, copy: bool) -> dict:
    out = {}
    for key, _, _, value in walk(states):
        if isinstance(value, wp.array):
            a = value.numpy()  # on the CPU a view of the array's memory, on a GPU a fresh host copy
            out[key] = a.copy() if copy and value.device.is_cpu else a
        elif isinstance(value, (np.ndarray, bool) + _SCALARS):
            out[key] = np.array(value) if copy else np.asarray(value)
        else:
            raise TypeError(f"checkpoint: state field {key} holds a {type(value).__name__}")
    return out


def host_states(states: dict) -> HostStates:
    """The states (prefix -> dataclass, as ``save`` takes them) copied to the host now: what
    ``save`` writes, as arrays that nothing else shares."""
    return HostStates(_host_arrays(states, copy=True))


def save(path: str, states: dict, extra: dict) -> None:
    """Write the states (prefix -> state dataclass, or a ``HostStates`` copy taken earlier) and the
    ``extra`` numbers to ``path`` atomically (a temporary file renamed into place: an interrupted
    save leaves the previous checkpoint intact)."""
    data = {_VERSION_KEY: np.asarray(FORMAT_VERSION)}
    data.update(states if isinstance(states, HostStates) else _host_arrays(states, copy=False))
    for k, v in extra.items():
        data[f"__extra__.{k}"] = np.asarray(v)
    tmp = temp_path_for(path)
    sink = None
    try:
        with open(tmp, "wb") as fh:
            sink = _Sink(fh)
            np.savez(sink, **data)
            fh.flush()
        commit(tmp, path)
    except BaseException:
        if sink is not None:
            sink.dead = True
        remove_quietly(tmp)
        raise


def read(path: str) -> dict:
    """The arrays of a checkpoint file, or CheckpointError naming the path and what is wrong with
    it (missing, unreadable, empty, truncated, not an npz, holding objects)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise CheckpointError(f"checkpoint {path} does not exist") from None
    except OSError as e:
        raise CheckpointError(f"checkpoint {path} cannot be read: {e.strerror or e}") from None
    except (ValueError, EOFError, KeyError, zipfile.BadZipFile, zipfile.LargeZipFile, AttributeError) as e:
        what = "empty" if _size(path) == 0 else f"not a readable checkpoint ({type(e).__name__}: {e})"
        raise CheckpointError(f"checkpoint {path} is {what}; use --force to start over") from None


def _size(path):
    try:
        return os.path.getsize(path)
    except OSError:
        return -1


def extras(data: dict) -> dict:
    """The extra values of checkpoint arrays ``data`` (as ``read`` returns them)."""
    return {k[len("__extra__."):]: data[k] for k in data if k.startswith("__extra__.")}


def load(path: str, states: dict, verify=None) -> dict:
    """Restore ``states`` from ``path``; returns the extra values. Raises CheckpointError (a
    ValueError), before changing anything, when the file cannot be read, is of another format or
    does not match the states; ``verify(extras)``, when given, is called before anything is
    restored and may refuse the file by raising."""
    data = read(path)
    try:
        version = int(data[_VERSION_KEY]) if _VERSION_KEY in data else 1
    except (TypeError, ValueError):
        version = -1
    if version != FORMAT_VERSION:
        kind = f"has format {version}" if version >= 1 else "has no valid format number"
        raise CheckpointError(f"checkpoint {path} {kind}, this firesim reads format {FORMAT_VERSION} "
                              f"(it was written by another version of firesim, or is not a firesim checkpoint); "
                              f"use --force to start over")
    entries = list(walk(states))
    expected = {key for key, *_ in entries}
    saved = {k for k in data if not k.startswith("__")}
    if expected != saved:
        missing, unknown = sorted(expected - saved), sorted(saved - expected)
        raise CheckpointError(f"checkpoint {path} does not match this scene: "
                              + (f"missing {missing[:5]}" if missing else "")
                              + ("; " if missing and unknown else "")
                              + (f"unexpected {unknown[:5]}" if unknown else "")
                              + "; it was written by a different scene or by another version of firesim; "
                                "use --force to start over")
    for key, _, _, value in entries:
        if data[key].dtype.kind not in "biuf":
            raise CheckpointError(f"checkpoint {path}: {key} holds {data[key].dtype} values, not numbers; "
                                  f"use --force to start over")
        if isinstance(value, (wp.array, np.ndarray)) and tuple(data[key].shape) != _host_shape(value):
            raise CheckpointError(f"checkpoint {path}: {key} has shape {data[key].shape}, expected "
                                  f"{_host_shape(value)}; use --force to start over")
        if not isinstance(value, (wp.array, np.ndarray)) and data[key].shape != ():
            raise CheckpointError(f"checkpoint {path}: {key} has shape {data[key].shape}, expected a number; "
                                  f"use --force to start over")
    if verify is not None:
        verify(extras(data))
    for key, owner, name, value in entries:
        saved_value = data[key]
        if isinstance(value, wp.array):
            value.assign(wp.array(saved_value, dtype=value.dtype, device="cpu"))
            continue
        if isinstance(value, np.ndarray):
            new = saved_value.copy()
        elif isinstance(value, bool):
            new = bool(saved_value)
        elif isinstance(value, (int, np.integer)):
            new = int(saved_value)
        else:
            new = float(saved_value)
        if isinstance(owner, (dict, list)):
            owner[name] = new
        else:
            setattr(owner, name, new)
    return extras(data)


def _host_shape(value) -> tuple:
    """The numpy shape of a Warp or numpy array (a Warp vector or matrix dtype adds its axes)."""
    if isinstance(value, np.ndarray):
        return tuple(value.shape)
    return tuple(value.shape) + tuple(getattr(value.dtype, "_shape_", ()))


_FLOAT_SCALARS = (wp.float16, wp.float32, wp.float64)


def nonfinite(states: dict):
    """The key of the first float array (in ``walk`` order) holding a NaN or Inf, or None.

    The test runs on each array's device (``fluid.reduce.flag_nonfinite``, one flag per array)
    and the host reads the flags once, so a GPU run does not copy its fields to the host every
    frame; host (numpy) arrays are tested on the host."""
    from fluid.reduce import flag_nonfinite

    checked = []  # (key, Warp array or None, host verdict), in walk order
    for key, _, _, value in walk(states):
        if isinstance(value, wp.array):
            scalar = getattr(value.dtype, "_wp_scalar_type_", value.dtype)  # a vector's or matrix's scalar
            if scalar in _FLOAT_SCALARS and value.size > 0:
                checked.append((key, value, False))
        elif isinstance(value, np.ndarray) and value.dtype.kind == "f":
            checked.append((key, None, not np.isfinite(value).all()))
    flags = {}
    for n, (key, value, _) in enumerate(checked):
        if value is None:
            continue
        dev = str(value.device)
        if dev not in flags:
            flags[dev] = wp.zeros(len(checked), dtype=wp.int32, device=value.device)
        flat = value.flatten() if value.is_contiguous else wp.clone(value).flatten()
        wp.launch(flag_nonfinite, flat.size, [flat, flags[dev], n], device=value.device)
    hits = np.array([bad for _, _, bad in checked], dtype=bool)
    for f in flags.values():
        hits |= f.numpy() != 0
    for n, (key, _, _) in enumerate(checked):
        if hits[n]:
            return key
    return None
