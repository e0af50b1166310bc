"""How the index decode of a flat launch limits a 7-point stencil (the smoother's inner loop).

    python scripts/decode_bench.py [cuda|cpu] [R ...]

Times one Jacobi-style 7-point stencil y = (b + sum of neighbours of x) / diag over R^3 float32
cells with four ways of finding (i, j, k) of a flat thread id: signed integer division (what the
solver's kernels do), a float32 reciprocal with a one-step correction, shift/mask (R a power of
two), and a 3-D launch. Prints GB/s (16 bytes per cell: x, b, diag read, y written) and the
share of a flat copy kernel measured in the same run. Medians of 50 launches.
"""
import statistics
import sys
import time

import warp as wp


@wp.kernel
def copy_flat(src: wp.array(dtype=float), dst: wp.array(dtype=float)):
    i = wp.tid()
    dst[i] = src[i]


@wp.func
def stencil_at(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=float),
               c: int, i: int, j: int, k: int, n: int) -> float:
    si = n * n
    s = float(0.0)
    if i > 0:
        s += x[c - si]
    if i < n - 1:
        s += x[c + si]
    if j > 0:
        s += x[c - n]
    if j < n - 1:
        s += x[c + n]
    if k > 0:
        s += x[c - 1]
    if k < n - 1:
        s += x[c + 1]
    return (b[c] + s) / diag[c]


@wp.kernel
def st_div(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=float),
           y: wp.array(dtype=float), n: int):
    c = wp.tid()
    i = c // (n * n)
    rem = c - i * n * n
    j = rem // n
    k = rem - j * n
    y[c] = stencil_at(x, b, diag, c, i, j, k, n)


@wp.func
def fdiv(a: int, d: int, inv: float) -> int:
    q = int(float(a) * inv)
    r = a - q * d
    if r < 0:
        q -= 1
    elif r >= d:
        q += 1
    return q


@wp.kernel
def st_rcp(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=float),
           y: wp.array(dtype=float), n: int, inv_n: float):
    c = wp.tid()
    row = fdiv(c, n, inv_n)
    k = c - row * n
    i = fdiv(row, n, inv_n)
    j = row - i * n
    y[c] = stencil_at(x, b, diag, c, i, j, k, n)


@wp.kernel
def st_shift(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=float),
             y: wp.array(dtype=float), n: int, sh: int):
    c = wp.tid()
    m = n - 1
    k = c & m
    j = (c >> sh) & m
    i = c >> (2 * sh)
    y[c] = stencil_at(x, b, diag, c, i, j, k, n)


@wp.kernel
def st_3d(x: wp.array(dtype=float), b: wp.array(dtype=float), diag: wp.array(dtype=float),
          y: wp.array(dtype=float), n: int):
    i, j, k = wp.tid()
    c = (i * n + j) * n + k
    y[c] = stencil_at(x, b, diag, c, i, j, k, n)


def timed(device, fn, count=50):
    fn()
    wp.synchronize_device(device)
    samples = []
    for _ in range(count):
        t0 = time.perf_counter()
        fn()
        wp.synchronize_device(device)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples) * 1e3


def main():
    wp.config.log_level = wp.LOG_ERROR
    wp.init()
    device = sys.argv[1] if len(sys.argv) > 1 else "cuda"
    sizes = [int(a) for a in sys.argv[2:]] or [128, 256]
    print(f"device {wp.get_device(device).name}, Warp {wp.__version__}")
    for n in sizes:
        cells = n ** 3
        x = wp.full(cells, 1.0, dtype=float, device=device)
        b = wp.full(cells, 1.0, dtype=float, device=device)
        diag = wp.full(cells, 6.0, dtype=float, device=device)
        y = wp.zeros(cells, dtype=float, device=device)
        ms_copy = timed(device, lambda: wp.launch(copy_flat, cells, [x, y], device=device))
        copy_gbps = 8 * cells / (ms_copy * 1e6)
        print(f"{n}^3: flat copy {ms_copy * 1e3:.1f} us, {copy_gbps:.0f} GB/s")
        variants = {
            "integer division": lambda: wp.launch(st_div, cells, [x, b, diag, y, n], device=device),
            "float reciprocal": lambda: wp.launch(st_rcp, cells, [x, b, diag, y, n, 1.0 / n], device=device),
            "3-D launch": lambda: wp.launch(st_3d, (n, n, n), [x, b, diag, y, n], device=device),
        }
        if n & (n - 1) == 0:
            variants["shift/mask"] = lambda: wp.launch(st_shift, cells, [x, b, diag, y, n, n.bit_length() - 1],
                                                       device=device)
        for name, fn in variants.items():
            ms = timed(device, fn)
            gbps = 16 * cells / (ms * 1e6)
            print(f"  {name:17s} {ms * 1e3:8.1f} us  {gbps:6.0f} GB/s  {100 * gbps / copy_gbps:5.1f} % of the copy")


if __name__ == "__main__":
    main()
