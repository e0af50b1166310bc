"""The sub-grid gas temperature (coupling/subgrid.py): a gas cell's excess heat over the ambient is
shared among the surface points that read it by the sub-grid flame's weight: burning and charred
surface keeps the trilinear reading, unburnt surface under the same gas cells reads its share, and
where the weights agree every point reads the trilinear value."""
import numpy as np
import warp as wp

from coupling import subgrid

AMB = 300.0
DX = 0.004  # m: fluid cell
SHAPE = (4, 4, 4)


def _run(device, gas_t, points, area, rate, charred, attachment):
    """T_seen of len(points) surface cells (a 1-D solid grid of shape (n, 1, 1)) reading the fluid
    temperature ``gas_t`` at the world ``points``."""
    n = len(points)
    sh = (n, 1, 1)

    def col(v, dtype=float):
        return wp.array(np.asarray(v, dtype=np.float32 if dtype is float else np.int32).reshape(sh), dtype=dtype,
                        device=device)

    a, r, c, att = col(area), col(rate), col(charred), col(attachment)
    pts = wp.array(np.asarray(points, dtype=np.float32).reshape(sh + (3,)), dtype=wp.vec3, device=device)
    temp = wp.array(gas_t.astype(np.float32), dtype=float, device=device)
    sw = wp.zeros(SHAPE, dtype=float, device=device)
    sa = wp.zeros(SHAPE, dtype=float, device=device)
    weight = wp.zeros(sh, dtype=float, device=device)
    out = wp.zeros(sh, dtype=float, device=device)
    grid = (wp.vec3(0.0, 0.0, 0.0), DX, *SHAPE)
    wp.launch(subgrid.splat_weights, sh, [a, r, c, att, pts, float(subgrid.FLOOR), *grid, weight, sw, sa],
              device=device)
    wp.launch(subgrid.read_temperature, sh, [a, weight, pts, AMB, *grid, temp, sw, sa, out],
              device=device)
    wp.launch(subgrid.clear_sums, sh, [a, pts, *grid, sw, sa], device=device)
    return out.numpy().ravel(), sw.numpy(), sa.numpy()


def _trilinear(gas_t, p):
    g = np.asarray(p) / DX - 0.5
    i = np.floor(g).astype(int)
    f = g - i
    t = 0.0
    for q in range(8):
        o = np.array([q & 1, (q >> 1) & 1, (q >> 2) & 1])
        b = np.prod(np.where(o == 1, f, 1.0 - f))
        t += b * gas_t[tuple(i + o)]
    return t


def _scene():
    """One hot gas cell (1200 K) in ambient air, and six surface points of equal area under it
    along x, all reading inside the stencils around it."""
    gas_t = np.full(SHAPE, AMB)
    gas_t[1, 1, 1] = 1200.0
    gas_t[2, 1, 1] = 900.0
    xs = np.linspace(0.0045, 0.0105, 6)
    points = [(x, 0.0062, 0.0058) for x in xs]
    return gas_t, points


def test_uniform_weights_give_the_trilinear_reading(device):
    gas_t, points = _scene()
    n = len(points)
    t, sw, sa = _run(device, gas_t, points, np.full(n, 1.0e-6), np.zeros(n), np.zeros(n), np.zeros(n))
    ref = np.array([_trilinear(gas_t, p) for p in points])
    np.testing.assert_allclose(t, ref, rtol=1e-5)
    # the accumulators are clear for the next substep
    assert not sw.any() and not sa.any()


def test_unburnt_wood_beside_a_burning_zone_reads_its_share(device):
    gas_t, points = _scene()
    n = len(points)
    area = np.full(n, 1.0e-6)
    rate = np.zeros(n)
    rate[:2] = 0.01  # the first two points burn
    attachment = np.array([0.0, 0.0, 0.6, 0.2, 0.0, 0.0])  # falling ahead of them
    t, _, _ = _run(device, gas_t, points, area, rate, np.zeros(n), attachment)
    ref = np.array([_trilinear(gas_t, p) for p in points])
    # the burning points keep the trilinear reading
    np.testing.assert_allclose(t[:2], ref[:2], rtol=1e-5)
    # the unburnt ones read less of the gas cells' excess, the less the farther from the flame:
    # the attachment orders them, and beyond it they keep about FLOOR / (mean weight) of it
    share = (t - AMB) / (ref - AMB)
    assert 1.0 > share[2] > share[3] > share[4] > 0.0, share
    assert share[5] < 0.5 and share[4] < 0.5, share
    # shared, never made: no point reads hotter than the trilinear value
    assert np.all(t <= ref + 1e-3)


def test_char_counts_as_burnt(device):
    """A charred point beside unburnt ones with no attachment: the charred point keeps the trilinear
    reading and the unburnt ones that share gas cells with it read less (char, pyrolysing or not, is
    where the flame stood); the last point, whose gas cells the charred one does not read, keeps its
    reading: the share is local to the gas cells."""
    gas_t, points = _scene()
    n = len(points)
    charred = np.zeros(n)
    charred[0] = 1.0
    t, _, _ = _run(device, gas_t, points, np.full(n, 1.0e-6), np.zeros(n), charred, np.zeros(n))
    ref = np.array([_trilinear(gas_t, p) for p in points])
    np.testing.assert_allclose(t[0], ref[0], rtol=1e-5)
    assert np.all(t[1:4] < ref[1:4] - 50.0), t - ref
    np.testing.assert_allclose(t[5], ref[5], rtol=1e-5)
