"""Rigid pose of a solid's local frame in the world: ``x_world = R x_local + t``.

Kinds:
  * ``"fixed"``: constant position [m] and rotation.
  * ``"held"``: fixed, and ``held_end`` ("tail": local x = 0, or "head": local x = length) names the
    end that coupling anchors in the FFD lattice.
  * ``"scripted"``: keyframes (time [s], position [m], rotation); position is linear in time, rotation
    is slerped; before the first and after the last keyframe the pose holds still.
  * ``"free"``: a rigid body (``solid.rigid``): ``position``, ``rotation``, ``velocity`` (of its centre
    of mass [m/s]) and ``angular_velocity`` [rad/s, world axes] are its state at t = 0; from then on
    the rigid-body solver moves it on the device, and this host object knows only the start.

A rotation is given as ``(axis_x, axis_y, axis_z, angle_deg)`` (the scene's convention), as a mapping
``{"axis": (x, y, z), "angle": deg}`` or ``{"quaternion": (w, x, y, z)}``, or as a 3x3 matrix.
All of this is host math: a fixed, held or scripted pose depends on time only; a free pose's
motion lives in ``DevicePose`` (written by ``solid.rigid.RigidWorld``).
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

POSE_KINDS = ("fixed", "held", "scripted", "free")
HELD_ENDS = ("tail", "head")


def quat_from_axis_angle(axis, angle_deg: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation by ``angle_deg`` degrees about ``axis``."""
    a = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(a)
    if n == 0.0:
        if angle_deg == 0.0:
            return np.array([1.0, 0.0, 0.0, 0.0])
        raise ValueError("rotation: the rotation axis must not be zero")
    h = 0.5 * math.radians(angle_deg)
    return np.concatenate([[math.cos(h)], math.sin(h) * a / n])


def quat_to_matrix(q) -> np.ndarray:
    """3x3 rotation matrix of the unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_from_matrix(R) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
        raise ValueError("rotation: a 3x3 rotation matrix must be orthonormal with determinant +1")
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product a * b of quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def slerp(q0, q1, s: float) -> np.ndarray:
    """Spherical linear interpolation between unit quaternions (shortest arc), s in [0, 1]."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    d = float(np.dot(q0, q1))
    if d < 0.0:
        q1, d = -q1, -d
    if d > 0.9999995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    th = math.acos(min(d, 1.0))
    q = (math.sin((1 - s) * th) * q0 + math.sin(s * th) * q1) / math.sin(th)
    return q / np.linalg.norm(q)


def parse_rotation(rot) -> np.ndarray:
    """A unit quaternion (w, x, y, z) from any accepted rotation form (see the module docstring)."""
    if rot is None:
        return np.array([1.0, 0.0, 0.0, 0.0])
    if isinstance(rot, Mapping):
        if "quaternion" in rot:
            q = np.asarray(rot["quaternion"], dtype=np.float64)
            if q.shape != (4,) or np.linalg.norm(q) == 0:
                raise ValueError("rotation.quaternion must be 4 numbers (w, x, y, z), not all zero")
            return q / np.linalg.norm(q)
        if "axis" in rot:
            return quat_from_axis_angle(rot["axis"], float(rot.get("angle", 0.0)))
        raise ValueError("rotation: give 'axis' and 'angle' [deg] or 'quaternion' (w, x, y, z)")
    a = np.asarray(rot, dtype=np.float64)
    if a.shape == (3, 3):
        return quat_from_matrix(a)
    if a.shape == (4,):
        return quat_from_axis_angle(a[:3], float(a[3]))
    raise ValueError(f"rotation {rot!r}: expected (axis_x, axis_y, axis_z, angle_deg), a mapping or a 3x3 matrix")


def _get(obj, name, default=None):
    if isinstance(obj, Mapping):
        return obj.get(name, default)
    return getattr(obj, name, default)


class Pose:
    """Rigid pose of a local frame, fixed, held or scripted (host math).

    Args:
        kind: "fixed", "held" or "scripted".
        position: world position of the local origin [m] (fixed/held).
        rotation: rotation of the local frame (fixed/held), any accepted form.
        held_end: "tail" or "head" (held).
        keyframes: for scripted, a sequence of objects or mappings with ``time`` [s], ``position`` [m]
            and ``rotation``.
    """

    def __init__(self, kind: str = "fixed", position=(0.0, 0.0, 0.0), rotation=None, held_end: str = "tail",
                 keyframes: Sequence = (), velocity=(0.0, 0.0, 0.0), angular_velocity=(0.0, 0.0, 0.0)):
        if kind not in POSE_KINDS:
            raise ValueError(f"pose kind {kind!r} is not one of {list(POSE_KINDS)}")
        if held_end not in HELD_ENDS:
            raise ValueError(f"held_end {held_end!r} is not one of {list(HELD_ENDS)}")
        self.kind = kind
        self.held_end = held_end
        p = np.asarray(position, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"position {position!r} must be 3 finite numbers [m]")
        q = parse_rotation(rotation)
        self.initial_velocity = np.zeros(3)
        self.initial_angular_velocity = np.zeros(3)
        for name, val in (("velocity", velocity), ("angular_velocity", angular_velocity)):
            a = np.asarray(val if val is not None else (0.0, 0.0, 0.0), dtype=np.float64)
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} {val!r} must be 3 finite numbers")
            if kind != "free" and np.any(a != 0.0):
                raise ValueError(f"{name}: an initial velocity is for kind = free (this pose is {kind!r})")
            setattr(self, "initial_" + name, a)
        if kind == "scripted":
            if len(keyframes) < 1:
                raise ValueError("keyframes: a scripted pose needs at least one keyframe")
            kf = sorted(((float(_get(k, "time", 0.0)), np.asarray(_get(k, "position", (0, 0, 0)), dtype=np.float64),
                          parse_rotation(_get(k, "rotation"))) for k in keyframes), key=lambda e: e[0])
            times = [e[0] for e in kf]
            if any(b <= a for a, b in zip(times, times[1:])):
                raise ValueError(f"keyframes: times {times} must be distinct")
            for e in kf:
                if e[1].shape != (3,):
                    raise ValueError("keyframes: each position must be 3 numbers [m]")
            self.times = np.array(times)
            self.positions = np.stack([e[1] for e in kf])
            self.quaternions = np.stack([e[2] for e in kf])
        else:
            self.times = np.zeros(1)
            self.positions = p[None, :]
            self.quaternions = q[None, :]

    @classmethod
    def from_spec(cls, spec) -> "Pose":
        """A pose from a mapping or an object with ``kind``, ``position``, ``rotation``, ``held_end`` and
        ``keyframes`` (e.g. sim's ``PoseConfig``)."""
        return cls(kind=_get(spec, "kind", "fixed"), position=_get(spec, "position", (0.0, 0.0, 0.0)),
                   rotation=_get(spec, "rotation"), held_end=_get(spec, "held_end", "tail"),
                   keyframes=_get(spec, "keyframes", ()) or (),
                   velocity=_get(spec, "velocity", (0.0, 0.0, 0.0)),
                   angular_velocity=_get(spec, "angular_velocity", (0.0, 0.0, 0.0)))

    def _segment(self, t: float):
        ts = self.times
        if len(ts) == 1 or t <= ts[0]:
            return 0, 0, 0.0
        if t >= ts[-1]:
            n = len(ts) - 1
            return n, n, 0.0
        i = int(np.searchsorted(ts, t, side="right")) - 1
        return i, i + 1, (t - ts[i]) / (ts[i + 1] - ts[i])

    def quaternion(self, t: float) -> np.ndarray:
        """Unit quaternion (w, x, y, z) of the rotation at time ``t`` [s]."""
        i, j, s = self._segment(float(t))
        return slerp(self.quaternions[i], self.quaternions[j], s) if i != j else self.quaternions[i].copy()

    def at(self, t: float):
        """(R (3, 3), translation (3,)) at time ``t`` [s]: x_world = R x_local + translation [m]."""
        i, j, s = self._segment(float(t))
        pos = (1.0 - s) * self.positions[i] + s * self.positions[j]
        return quat_to_matrix(self.quaternion(t)), pos

    def velocity(self, t: float):
        """(linear velocity of the local origin [m/s], angular velocity [rad/s]) at time ``t``, both world
        vectors; zero outside the keyframes and for fixed/held poses. At a keyframe time the segment
        that starts there is used. A free pose gives its initial velocities (those of the centre of
        mass, which the rigid-body solver turns into the origin's)."""
        if self.kind == "free":
            return self.initial_velocity.copy(), self.initial_angular_velocity.copy()
        i, j, _ = self._segment(float(t))
        if i == j:
            return np.zeros(3), np.zeros(3)
        dt = self.times[j] - self.times[i]
        v = (self.positions[j] - self.positions[i]) / dt
        q0, q1 = self.quaternions[i], self.quaternions[j]
        if np.dot(q0, q1) < 0:
            q1 = -q1
        dq = quat_mul(q1, q0 * np.array([1.0, -1.0, -1.0, -1.0]))  # q1 q0^-1, world frame
        dq = dq / np.linalg.norm(dq)
        if dq[0] < 0:
            dq = -dq
        ang = 2.0 * math.atan2(np.linalg.norm(dq[1:]), dq[0])
        n = np.linalg.norm(dq[1:])
        w = dq[1:] / n * ang / dt if n > 0 else np.zeros(3)
        return v, w

    def point_velocity(self, x_local, t: float) -> np.ndarray:
        """World velocity [m/s] of local points ``x_local`` (..., 3) [m] at time ``t``: v + w x (R x)."""
        R, _ = self.at(t)
        v, w = self.velocity(t)
        r = np.asarray(x_local, dtype=np.float64) @ R.T
        return v + np.cross(w, r)

    def transform(self, x_local, t: float) -> np.ndarray:
        """World positions of local points (..., 3) [m] at time ``t``."""
        R, p = self.at(t)
        return np.asarray(x_local, dtype=np.float64) @ R.T + p


class DevicePose:
    """A ``Pose`` on the device: the copies that kernels read, so a kernel never needs a host
    value that changes in time. ``R`` is a (1,) mat33 array (rotation, local -> world); ``v`` a
    (3,) vec3 array: translation [m], linear velocity [m/s], angular velocity [rad/s].
    ``upload(t)`` copies the pose at time t [s] (host -> device only, no host read). This is
    where the rigid state of a solid lives on the device, for every pose kind."""

    def __init__(self, pose: Pose, device):
        import warp as wp

        self.pose = pose
        self.R = wp.zeros(1, dtype=wp.mat33, device=device)
        self.v = wp.zeros(3, dtype=wp.vec3, device=device)

    def upload(self, t: float) -> None:
        import warp as wp

        R, x = self.pose.at(t)
        v, w = self.pose.velocity(t)
        self.R.assign(wp.array([wp.mat33(*R.reshape(-1).tolist())], dtype=wp.mat33, device="cpu"))
        self.v.assign(wp.array(np.stack([x, v, w]).astype(np.float32), dtype=wp.vec3, device="cpu"))

    def world(self, points_local: np.ndarray) -> np.ndarray:
        """(N, 3) deformed-local points [m] -> world [m] with the uploaded pose (host read)."""
        R = self.R.numpy()[0]
        t = self.v.numpy()[0]
        return np.asarray(points_local) @ R.T + t
