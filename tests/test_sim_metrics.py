"""Metrics on hand-made traces and exact pieces of motion (arrival, crossing, retention...)."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from sim.kinematics import arc
from sim.metrics import ActionBins, Metrics, _Piece, from_trace, summarize

PEAK = (3.5, 3.5)


def rows(*points, heading=0.0, action=0):
    """Trace rows (t, x, y, heading, reading, phase, state, action, reward, hazard)."""
    return [(t, x, y, heading, 1.0, 1, 3, action, 0.0, None) for t, x, y in points]


def test_a_run_that_never_arrives_has_no_arrival_time():
    m = from_trace(rows((0, 0, 0), (10, 1, 0), (20, 2, 0)), PEAK)
    assert m["arrival_s"] is None and m["crossing_s"] is None and m["retention"] is None
    assert m["closest_m"] == pytest.approx(math.hypot(1.5, 3.5))
    assert summarize([m])["reached"] == 0
    assert summarize([m])["arrival_median_s"] is None


def test_arrival_between_samples_is_exact():
    # straight towards the peak along y = 3.5, 0.1 m/s: reaches 1 m at x = 2.5, t = 25
    m = from_trace(rows((0, 0, 3.5), (40, 4, 3.5)), PEAK)
    assert m["arrival_s"] == pytest.approx(25.0)
    assert m["crossing_s"] == pytest.approx(34.0)


def test_a_crossing_between_two_decisions_is_not_missed():
    # two samples 1 m either side of the peak: neither is within 0.1 m, the segment is
    m = from_trace(rows((0, 2.5, 3.45), (10, 4.5, 3.45)), PEAK)
    assert m["crossing_s"] == pytest.approx(5.0 - 10 * math.sqrt(0.1 ** 2 - 0.05 ** 2) / 2)
    assert m["closest_m"] == pytest.approx(0.05)


def test_retention_counts_time_inside_after_arrival():
    # arrive at t = 0 (inside), stay 30 s, leave along x, out until 100 s
    trace = rows((0, 3.5, 3.5), (30, 3.5, 3.5), (31, 4.5, 3.5), (32, 5.5, 3.5), (100, 5.5, 3.5))
    m = from_trace(trace, PEAK)
    assert m["arrival_s"] == 0.0
    assert m["retention"] == pytest.approx(31.0 / 100.0)


def test_last_pose_is_held_until_the_duration():
    m = from_trace(rows((0, 3.5, 3.5), (10, 3.5, 3.5)), PEAK, duration=40.0)
    assert m["retention"] == 1.0
    m = from_trace(rows((0, 0, 3.5), (25, 2.5, 3.5)), PEAK, duration=25.0)
    assert m["arrival_s"] == pytest.approx(25.0) and m["retention"] == 1.0  # arrived at the end


def test_hazard_rows_and_string_cells_are_understood():
    trace = [
        {"t": "0", "x": "0", "y": "3.5", "heading": "0", "reading": "1", "action": "0"},
        {"t": "1", "x": "0.5", "y": "3.5", "heading": "0", "reading": "", "action": "",
         "hazard": "bump"},
        {"t": "2", "x": "", "y": "", "heading": "", "reading": "1", "action": "1"},
    ]
    m = from_trace(trace, PEAK)
    assert m["closest_m"] == pytest.approx(3.0)
    assert sum(m["action_bins"]["n"]) == 1  # only the first row is a decision with a pose


def test_bad_traces():
    with pytest.raises(ValueError, match="no rows"):
        from_trace([], PEAK)
    with pytest.raises(ValueError, match="increasing"):
        from_trace(rows((1, 0, 0), (1, 1, 0)), PEAK)


def test_action_bins_by_heading_error():
    bins = ActionBins(None, PEAK, width_deg=90.0)
    bins.add(0.0, 3.5, 0.0, 0)  # facing the peak: error 0 -> bin [0, 90)
    bins.add(0.0, 3.5, math.radians(-30), 0)  # -30 -> bin [-90, 0)
    bins.add(0.0, 3.5, math.radians(-30), 1)
    bins.add(0.0, 3.5, math.pi, 1)  # 180 -> [-180, -90)
    r = bins.result()
    assert r["n"] == [1, 2, 1, 0]
    assert r["action0"] == [0, 1, 1, 0]
    assert r["share"] == [0.0, 0.5, 1.0, None]


def test_summary_counts_and_averages_only_arrivals():
    results = [{"arrival_s": a, "crossing_s": c, "retention": r, "closest_m": d}
               for a, c, r, d in ((100.0, 150.0, 0.9, 0.01), (200.0, None, 0.7, 0.2),
                                  (None, None, None, 2.0))]
    s = summarize(results)
    assert (s["runs"], s["reached"], s["crossed"]) == (3, 2, 1)
    assert s["arrival_median_s"] == 150.0 and s["arrival_mean_s"] == 150.0
    assert s["arrival_sd_s"] == pytest.approx(math.sqrt(5000))
    assert s["retention_median"] == pytest.approx(0.8)
    assert s["closest_median_m"] == 0.2


pieces = st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-4, 4),
                   st.floats(-0.3, 0.3).filter(lambda v: abs(v) > 1e-3),
                   st.one_of(st.just(0.0), st.floats(-10, 10)), st.floats(0.1, 4.0))


@settings(max_examples=150, deadline=None)
@given(pieces, st.floats(0.05, 1.5))
def test_exact_piece_geometry_agrees_with_dense_sampling(piece, radius):
    x0, y0, h0, v, w, dt = piece
    n = 3000
    ds = [math.hypot(*arc(x0, y0, h0, v, w, dt * i / n)[:2]) for i in range(n + 1)]
    p = _Piece(x0, y0, h0, v, w, dt, 0.0, 0.0)
    step = abs(v) * dt / n  # distance moves at most this much between samples
    assert p.min_distance(ds[0], ds[-1]) <= min(ds) + 1e-9
    assert p.min_distance(ds[0], ds[-1]) >= min(ds) - step
    first = p.first_within(radius)
    sampled = next((i * dt / n for i, d in enumerate(ds) if d <= radius), None)
    if sampled is not None:
        assert first is not None and first <= sampled + 1e-9
        assert first >= sampled - dt / n - 1e-9
    if first is None:
        assert min(ds) > radius - step
    inside = sum(d <= radius for d in ds) / (n + 1) * dt
    assert p.time_within(radius) == pytest.approx(inside, abs=3 * dt / n + 1e-9)


def test_metrics_from_exact_arcs_see_a_pass_through_the_peak():
    # a circle of radius 0.5 centred 0.5 m from the peak passes through it after half a turn
    m = Metrics(PEAK, (3.5, 2.5))
    x, y, h = 3.5, 2.5, 0.0
    t = 0.0
    for _ in range(8):  # eight decisions of 0.5 s along the circle
        x1, y1, h1 = arc(x, y, h, 0.5, 1.0, 0.5)
        m.add_motion(t, x, y, h, 0.5, 1.0, 0.5, x1, y1)
        x, y, h, t = x1, y1, h1, t + 0.5
    r = m.result()
    assert r["crossing_s"] is not None
    # the circle's point nearest the peak is the peak itself, reached at t = pi s
    assert r["closest_m"] == pytest.approx(0.0, abs=1e-9)
    assert r["arrival_s"] == 0.0  # started on the zone's edge
    assert r["crossing_s"] == pytest.approx(math.pi - 2 * math.asin(0.1 / 1.0), abs=1e-9)
