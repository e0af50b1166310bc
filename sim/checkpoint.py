"""Checkpoints: the typed states of the simulation's parts, saved so that a resumed run continues
bit for bit where the checkpoint was taken.

What is saved is exactly the fields of the parts' state dataclasses (``Simulation.states()``:
``fluid.FluidState``, each ``solid.SolidState``, ``coupling.state.CouplerState`` and each
``coupling.state.CoupledSolidState``), nothing found by walking attributes, so scratch buffers
stay out and renaming a private attribute cannot break resume. A field is a Warp array (restored
in place with ``assign``, which keeps captured CUDA graphs valid), a numpy array, a number, a bool,
or a dict / list of arrays. The file carries ``FORMAT_VERSION``; a checkpoint of another format,
or whose fields or shapes do not match the states (another scene, or a firesim whose states
differ), is refused with a message before anything is restored.
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import warp as wp

from .output.files import commit, temp_path_for

FORMAT_VERSION = 2
"""Version of the checkpoint layout (1: every attribute walked; 2: typed states)."""

_VERSION_KEY = "__format_version__"
_SCALARS = (int, float, np.integer, np.floating)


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


def save(path: str, states: dict, extra: dict) -> None:
    """Write the states and the ``extra`` numbers to ``path`` atomically (a temporary file renamed
    into place: an interrupted save leaves the previous checkpoint intact)."""
    data = {_VERSION_KEY: np.asarray(FORMAT_VERSION)}
    for key, _, _, value in walk(states):
        if isinstance(value, wp.array):
            data[key] = value.numpy()
        elif isinstance(value, (np.ndarray, bool) + _SCALARS):
            data[key] = np.asarray(value)
        else:
            raise TypeError(f"checkpoint: state field {key} holds a {type(value).__name__}")
    for k, v in extra.items():
        data[f"__extra__.{k}"] = np.asarray(v)
    tmp = temp_path_for(path)
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, **data)
        commit(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def load(path: str, states: dict) -> dict:
    """Restore ``states`` from ``path``; returns the extra values. Raises ValueError, before
    changing anything, when the file is of another format or does not match the states."""
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    version = int(data[_VERSION_KEY]) if _VERSION_KEY in data else 1
    if version != FORMAT_VERSION:
        raise ValueError(f"checkpoint {path} has format {version}, this firesim reads format {FORMAT_VERSION}; "
                         f"use --force to start over")
    entries = list(walk(states))
    expected = {key for key, *_ in entries}
    saved = {k for k in data if not k.startswith("__")}
    if expected != saved:
        missing, unknown = sorted(expected - saved), sorted(saved - expected)
        raise ValueError(f"checkpoint {path} does not match this scene: "
                         + (f"missing {missing[:5]}" if missing else "")
                         + ("; " if missing and unknown else "")
                         + (f"unexpected {unknown[:5]}" if unknown else "")
                         + "; it was written by a different scene or by another version of firesim; "
                           "use --force to start over")
    for key, _, _, value in entries:
        if isinstance(value, (wp.array, np.ndarray)) and tuple(data[key].shape) != _host_shape(value):
            raise ValueError(f"checkpoint {path}: {key} has shape {data[key].shape}, expected {_host_shape(value)}")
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
    return {k[len("__extra__."):]: data[k] for k in data if k.startswith("__extra__.")}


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
