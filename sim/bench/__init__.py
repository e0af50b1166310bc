"""The benchmark of firesim, outside the physics: ``firesim bench`` (``run``), the Taichi peer in a
process of its own (``peer``), the Poisson problem both solve (``poisson``), and the GPU kernel
variants (``python -m sim.bench.variants``). The physics knows nothing of timing: the benchmark
times the named stages that ``Simulation.iter_substep`` yields. Method and figures:
docs/performance.md.
"""
from .run import add_parser, main

__all__ = ["add_parser", "main"]
