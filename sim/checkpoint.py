"""Checkpoints: every Warp array and plain number held by the simulation's objects, saved so that
a resumed run continues bit for bit where the checkpoint was taken.

State is gathered by walking the attributes of the fluid solver, the solids and the coupler (and
the firesim objects they own), so a new array in any of them is checkpointed without a list to
keep in step. Arrays are restored in place (``assign``), which keeps captured CUDA graphs valid.
"""
from __future__ import annotations

import os

import numpy as np
import warp as wp

from .output.files import commit, temp_path_for

_OWN_PACKAGES = ("fluid", "solid", "coupling", "sim")
_SCALARS = (int, float, np.integer, np.floating)


def _owned(obj) -> bool:
    mod = type(obj).__module__.split(".")[0]
    return mod in _OWN_PACKAGES and hasattr(obj, "__dict__")


def walk(objs: dict):
    """Yield (key, owner, attribute, value) for every array and number reachable from ``objs``."""
    seen = set()

    def visit(prefix, obj):
        if id(obj) in seen:
            return
        seen.add(id(obj))
        for name, value in sorted(vars(obj).items()):
            key = f"{prefix}.{name}"
            if isinstance(value, wp.array):
                yield key, obj, name, value
            elif isinstance(value, np.ndarray) and value.dtype != object:
                yield key, obj, name, value
            elif isinstance(value, _SCALARS) and not isinstance(value, bool):
                yield key, obj, name, value
            elif isinstance(value, bool):
                yield key, obj, name, value
            elif _owned(value):
                yield from visit(key, value)
            elif isinstance(value, (list, tuple, dict)):
                items = value.items() if isinstance(value, dict) else enumerate(value)
                for i, item in items:
                    if isinstance(item, wp.array):
                        yield f"{key}[{i}]", value, i, item
                    elif _owned(item):
                        yield from visit(f"{key}[{i}]", item)

    for prefix, obj in objs.items():
        yield from visit(prefix, obj)


def save(path: str, objs: dict, extra: dict) -> None:
    data = {}
    for key, _, _, value in walk(objs):
        data[key] = value.numpy() if isinstance(value, wp.array) else np.asarray(value)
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


def load(path: str, objs: dict) -> dict:
    """Restore ``objs`` from ``path``; returns the extra values. Raises ValueError on a mismatch."""
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    for key, owner, name, value in walk(objs):
        if key not in data:
            raise ValueError(f"checkpoint {path} has no entry {key!r}: it was written by a different scene "
                             f"or by another version of firesim; use --force to start over")
        saved = data[key]
        if isinstance(value, wp.array):
            if tuple(saved.shape) != tuple(value.numpy().shape):
                raise ValueError(f"checkpoint {path}: {key} has shape {saved.shape}, expected {value.shape}")
            value.assign(wp.array(saved, dtype=value.dtype, device="cpu"))
        elif isinstance(value, np.ndarray):
            setattr(owner, name, saved.copy())
        elif isinstance(value, bool):
            setattr(owner, name, bool(saved))
        elif isinstance(value, (int, np.integer)):
            setattr(owner, name, int(saved))
        else:
            setattr(owner, name, float(saved))
    return {k[len("__extra__."):]: data[k] for k in data if k.startswith("__extra__.")}


_FLOAT_SCALARS = (wp.float16, wp.float32, wp.float64)


def nonfinite(objs: dict):
    """(key) of the first float array holding a NaN or Inf, or None.

    The test runs on each array's device (``fluid.reduce.flag_nonfinite``, one flag per array)
    and the host reads the flags once, so a GPU run does not copy its fields to the host every
    frame; host (numpy) arrays are tested on the host."""
    from fluid.reduce import flag_nonfinite

    checked = []  # (key, Warp array or None, host verdict), in walk order
    for key, _, _, value in walk(objs):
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
