"""The batch engine's world, sensor, metrics and random streams against the scalar simulator.

Each vectorised part is checked against the scalar part it mirrors, on random
inputs: :class:`sim.batch_world.SinCos` against libm, a step of
:class:`sim.batch_world.BatchWorld` against :func:`sim.kinematics.arc` and
against :class:`sim.world.World` with walls (the same contacts, the same end
poses), :class:`sim.batch_metrics.BatchMetrics` against
:class:`sim.metrics.Metrics` fed the same arcs, the fields' ``sample_many``
against ``sample``, and the counter-based streams against SplitMix64.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from minitaxis.robot import BODY_RADIUS_M
from sim.batch_metrics import BatchActionBins, BatchMetrics
from sim.batch_rng import Words, keys, normal_pair, word
from sim.batch_world import BatchSensor, BatchWorld, SinCos
from sim.kinematics import arc
from sim.metrics import ActionBins, Metrics
from sim.scenarios import NAMES, scenario
from sim.world import World

ARENA = (0.0, 0.0, 6.0, 6.0)


class Recorder:
    """A BatchMetrics stand-in that keeps the pieces it is given."""

    def __init__(self, px=3.5, py=3.5):
        self.px, self.py = px, py
        self.pieces = []

    def add_motion(self, t0, x0, y0, h0, v, w, dt, x1, y1, d1, dot0, dot1, idx=None, c0=None,
                   s0=None):
        self.pieces.append((t0, x0.copy(), y0.copy(), np.broadcast_to(dt, x0.shape).copy(),
                            x1.copy(), y1.copy(), idx))


@pytest.mark.parametrize("dt", [0.1, 0.5, 1.5, 4.0, 10.0])
def test_sincos_matches_libm(dt):
    amax = 0.5 * 1.9 * dt
    trig = SinCos(amax)
    a = np.concatenate([np.linspace(-amax, amax, 20001), [0.0, -0.0, 1e-300, 1e-9]])
    sinc, s, c = trig(a)
    tol = 5e-16 if amax < 1.5 else 2e-15  # a few ulps; more after more doublings
    assert np.allclose(s, np.sin(a), rtol=0, atol=tol)
    assert np.allclose(c, np.cos(a), rtol=0, atol=tol)
    ref = np.where(a == 0.0, 1.0, np.sin(a) / np.where(a == 0.0, 1.0, a))
    assert np.allclose(sinc, ref, rtol=tol, atol=0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.sampled_from([0.3, 0.5, 1.5, 3.0]))
def test_open_world_step_is_the_exact_arc(seed, dt):
    rng = np.random.default_rng(seed)
    n = 300
    x, y = rng.uniform(-5, 10, n), rng.uniform(-5, 10, n)
    h = rng.uniform(-math.pi, math.pi, n)
    world = BatchWorld(x, y, h, dt)
    v = rng.uniform(0.0, 0.306, n)
    w = np.where(rng.random(n) < 0.1, 0.0, rng.uniform(-1.9, 1.9, n))
    world.command(v, w)
    rec = Recorder()
    for step in range(3):
        x0, y0, h0 = world.x.copy(), world.y.copy(), world.h.copy()
        world.advance(step * dt, dt, rec)
        for i in range(0, n, 7):
            ex, ey, eh = arc(x0[i], y0[i], h0[i], v[i], w[i], dt)
            assert abs(world.x[i] - ex) < 1e-12 and abs(world.y[i] - ey) < 1e-12
            assert abs(math.remainder(world.h[i] - eh, 2 * math.pi)) < 1e-12
            assert abs(world.c[i] - math.cos(eh)) < 1e-12
            assert abs(world.s[i] - math.sin(eh)) < 1e-12
    world.finish()
    assert ((world.h > -math.pi) & (world.h <= math.pi)).all()


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2 ** 32 - 1))
def test_walls_stop_the_robot_where_the_scalar_world_does(seed):
    rng = np.random.default_rng(seed)
    n = 200
    r = BODY_RADIUS_M
    lo, hi = r, 6.0 - r
    # starts near the walls and corners (some touching them), every direction
    x = np.clip(np.where(rng.random(n) < 0.5, rng.uniform(lo, lo + 0.4, n),
                         rng.uniform(hi - 0.4, hi, n)), lo, hi)
    y = np.clip(rng.uniform(lo - 0.1, hi + 0.1, n), lo, hi)
    swap = rng.random(n) < 0.5
    x, y = np.where(swap, y, x), np.where(swap, x, y)
    h = rng.uniform(-math.pi, math.pi, n)
    v = rng.uniform(0.05, 0.306, n)
    w = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(-1.9, 1.9, n))
    dt = float(rng.choice([0.5, 1.5, 3.0]))
    world = BatchWorld(x, y, h, dt, arena=ARENA)
    world.command(v, w)
    world.advance(0.0, dt, Recorder())
    for i in range(n):
        ref = World(x[i], y[i], h[i], arena=ARENA)
        ref.v, ref.w = float(v[i]), float(w[i])
        ref.advance(dt)
        assert bool(world.bumped[i]) == ref.bumped, i
        assert abs(world.x[i] - ref.x) < 1e-9 and abs(world.y[i] - ref.y) < 1e-9, i
        assert abs(math.remainder(world.h[i] - ref.heading, 2 * math.pi)) < 1e-9, i
        if ref.bumped:
            assert world.v[i] == 0.0 and world.w[i] == 0.0


def test_contact_pieces_cover_the_interval():
    world = BatchWorld(np.array([5.8, 3.0]), np.array([3.0, 3.0]), np.array([0.0, 0.0]), 1.5,
                       arena=ARENA)
    world.command(np.array([0.2, 0.2]), np.array([0.0, 0.0]))
    rec = Recorder()
    world.advance(0.0, 1.5, rec)
    (t0, _, _, dt, x1, _, idx), (t1, _, _, rest, _, _, idx2) = rec.pieces
    assert dt[0] == pytest.approx(0.25) and dt[1] == 1.5 and x1[0] == pytest.approx(5.85)
    assert list(idx2) == [0] and t1[0] == pytest.approx(0.25) and rest[0] == pytest.approx(1.25)
    assert list(world.bumped) == [True, False] and list(world.bumps) == [1, 0]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.sampled_from([0.5, 1.5]), st.sampled_from([None, 1]))
def test_batch_metrics_equal_scalar_metrics_on_the_same_arcs(seed, dt, queue):
    rng = np.random.default_rng(seed)
    n = 60
    peak = (3.5, 3.5)
    x = rng.uniform(1.0, 6.0, n)
    y = rng.uniform(1.0, 6.0, n)
    h = rng.uniform(-math.pi, math.pi, n)
    world = BatchWorld(x, y, h, dt)
    metrics = BatchMetrics(peak, world.x, world.y, 1.0, 0.1)
    if queue is not None:  # solve the queue after every piece instead of at the end
        metrics.queue_limit = queue
    refs = [Metrics(peak, (x[i], y[i]), 1.0, 0.1) for i in range(n)]
    steps = 120
    for k in range(steps):
        # heading for the peak more often than not, so zones are entered and left
        bearing = np.arctan2(peak[1] - world.y, peak[0] - world.x)
        err = np.remainder(bearing - world.h + math.pi, 2 * math.pi) - math.pi
        v = np.where(rng.random(n) < 0.6, 0.2, 0.0)
        w = np.clip(err / dt + rng.normal(0, 0.5, n), -1.9, 1.9)
        w = np.where(rng.random(n) < 0.05, 0.0, w)
        world.command(v, w)
        x0, y0, h0 = world.x.copy(), world.y.copy(), world.h.copy()
        world.advance(k * dt, dt, metrics)
        for i in range(n):
            refs[i].add_motion(k * dt, x0[i], y0[i], h0[i], float(v[i]), float(w[i]), dt,
                        float(world.x[i]), float(world.y[i]))
    metrics.t = steps * dt
    for i in range(n):
        got, want = metrics.result(i), refs[i].result()
        for key in ("arrival_s", "crossing_s", "retention"):
            if want[key] is None:
                assert got[key] is None, (i, key)
            else:
                assert got[key] == pytest.approx(want[key], abs=1e-9), (i, key)
        assert got["closest_m"] == pytest.approx(want["closest_m"], abs=1e-9), i


def test_action_bins_equal_scalar_bins():
    rng = np.random.default_rng(3)
    n = 500
    x, y = rng.uniform(0, 7, n), rng.uniform(0, 7, n)
    h = rng.uniform(-math.pi, math.pi, n)
    a = rng.integers(0, 2, n)
    bins = BatchActionBins(n, (3.5, 3.5))
    bins.add(x, y, h, a)
    ref = ActionBins(None, (3.5, 3.5))
    for i in range(n):
        ref.add(x[i], y[i], h[i], int(a[i]))
    total = [sum(bins.result(i)["n"][b] for i in range(n)) for b in range(36)]
    zeros = [sum(bins.result(i)["action0"][b] for i in range(n)) for b in range(36)]
    assert total == ref.n and zeros == ref.action0


@pytest.mark.parametrize("name", NAMES)
def test_fields_sample_many_equals_sample(name):
    field = scenario(name).field
    rng = np.random.default_rng(5)
    n = 3000
    x, y = rng.uniform(-2, 9, n), rng.uniform(-2, 9, n)
    h = rng.uniform(-math.pi, math.pi, n)
    xi = rng.normal(size=n)
    x[:2], y[:2] = field.peak  # the peak itself: orientation factor at d = 0
    got = field.sample_many(x, y, np.cos(h), np.sin(h), xi)
    want = np.array([field.sample(*args) for args in zip(x, y, h, xi)])
    assert np.allclose(got, want, rtol=1e-13, atol=0)
    got0 = field.sample_many(x, y, np.cos(h), np.sin(h))
    assert np.allclose(got0, [field.value(*args) for args in zip(x, y, h)], rtol=1e-13, atol=0)


def test_profile_curve_evaluate_equals_call():
    curve = scenario("light-profile").field.curve
    d = np.concatenate([np.linspace(0.0, 12.0, 5001), curve.distances])
    assert np.allclose(curve.evaluate(d), [curve(v) for v in d], rtol=1e-13, atol=1e-300)


@pytest.mark.parametrize("name", NAMES)
def test_sensor_reads_the_field_at_the_sensor_point(name):
    scen = scenario(name, sensor_noise=0.5)
    rng = np.random.default_rng(9)
    n = 400
    x, y = rng.uniform(0.5, 5.5, n), rng.uniform(0.5, 5.5, n)
    h = rng.uniform(-math.pi, math.pi, n)
    world = BatchWorld(x, y, h, 1.5)
    sensor = BatchSensor(scen.field, scen.sensor_offset, scen.sensor_noise, scen.quantum)
    normals = [rng.normal(size=n) for _ in range(sensor.normals_per_reading)]
    got = sensor.read(world, normals)
    off = scen.sensor_offset
    for i in range(n):
        xi = normals[0][i] if scen.field.noisy else 0.0
        c = scen.field.sample(x[i] + off * math.cos(h[i]), y[i] + off * math.sin(h[i]), h[i], xi)
        c += scen.sensor_noise * normals[-1][i]
        if scen.quantum:
            q = scen.quantum
            exact = c / q + 0.5
            if abs(exact - round(exact)) < 1e-9:
                continue  # on a rounding boundary: the last bit decides
            c = q * math.floor(exact)
        assert got[i] == pytest.approx(c, rel=1e-12, abs=1e-12)


def test_streams_are_splitmix64():
    # SplitMix64 from state 0: the first outputs of the reference implementation
    z = word(np.array([0], dtype=np.uint64), 0)
    assert int(z[0]) == 0xE220A8397B1DCDAF
    z = word(np.array([0], dtype=np.uint64), 1)
    assert int(z[0]) == 0x6E789E6AA1B965F4


def test_uniforms_and_normals_are_in_range_and_shaped():
    k = keys(range(20000), "decide")
    assert len(set(k.tolist())) == 20000  # distinct keys per seed
    assert not set(k.tolist()) & set(keys(range(20000), "world").tolist())
    words = Words(k)
    words.draw(7)
    for u in (words.u_explore(), words.u_switch(), words.u_rate(), words.u_action(),
              words.u_sign()):
        assert u.min() >= 0.0 and u.max() < 1.0 and abs(u.mean() - 0.5) < 0.01
    assert np.array_equal(words.action_coin(), words.u_action() < 0.5)
    assert np.array_equal(words.sign_coin(), words.u_sign() < 0.5)
    z0, z1 = normal_pair(word(keys(range(20000), "world"), 3))
    z = np.concatenate([z0, z1])
    assert abs(z.mean()) < 0.03 and abs(z.std() - 1.0) < 0.03
    assert abs(np.corrcoef(z0, z1)[0, 1]) < 0.03


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.sampled_from([0.2, 0.5, 1.0]))
def test_watchdog_lapses_the_command_as_the_scalar_world(seed, watchdog):
    rng = np.random.default_rng(seed)
    n = 100
    x, y = rng.uniform(0.5, 5.5, n), rng.uniform(0.5, 5.5, n)
    h = rng.uniform(-math.pi, math.pi, n)
    v, w = rng.uniform(0.0, 0.306, n), rng.uniform(-1.9, 1.9, n)
    arena = ARENA if rng.random() < 0.5 else None
    world = BatchWorld(x, y, h, 1.5, arena=arena, watchdog=watchdog)
    world.command(v, w)
    world.advance(0.0, 1.5, Recorder())
    for i in range(n):
        ref = World(x[i], y[i], h[i], arena=arena, watchdog=watchdog)
        ref.v, ref.w, ref.command_t = float(v[i]), float(w[i]), 0.0
        ref.advance(1.5)
        assert abs(world.x[i] - ref.x) < 1e-9 and abs(world.y[i] - ref.y) < 1e-9
        assert abs(math.remainder(world.h[i] - ref.heading, 2 * math.pi)) < 1e-9
        assert bool(world.bumped[i]) == ref.bumped
