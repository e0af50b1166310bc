"""The benchmark's Poisson problem, shared by our solve (``sim.bench.run``) and the peer's process
(``sim.bench.peer``), which must never import Warp: numpy only.

The 3-D problem of Taichi's MGPCG example: unit spacing, x = 0 outside the R^3 box,
rhs 5 prod_k cos(5 pi i_k / R).
"""
import math

MARKER = "BENCH_PEER_JSON "
"""Prefix of the one JSON line a peer process prints."""


def poisson_rhs(n: int):
    """Taichi's MGPCG example right-hand side, 5 prod_k cos(5 pi i_k / n), float32 (n, n, n)."""
    import numpy as np

    c = np.cos(5.0 * math.pi * np.arange(n) / n)
    return (5.0 * c[:, None, None] * c[None, :, None] * c[None, None, :]).astype(np.float32)


def poisson_residual(x, b) -> float:
    """||b - A x|| / ||b|| with A = -Laplacian (unit spacing, x = 0 outside), on the host."""
    import numpy as np

    x = np.asarray(x, dtype=np.float64)
    p = np.pad(x, 1)
    ax = 6.0 * x - (p[2:, 1:-1, 1:-1] + p[:-2, 1:-1, 1:-1] + p[1:-1, 2:, 1:-1] + p[1:-1, :-2, 1:-1]
                    + p[1:-1, 1:-1, 2:] + p[1:-1, 1:-1, :-2])
    return float(np.linalg.norm(b - ax) / np.linalg.norm(b))
