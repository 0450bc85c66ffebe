"""Every loader against hostile files, built by a generator (hypothesis), not from examples.

Files a user or another run can hand us: ``summary.json`` (``report DIR``), presets and
config TOML, light-profile CSV, traces (``report LOG``, ``run --resume``), and JSON in
general (the strict reader). The generators keep a file close to a real one and change
what a hostile or damaged file changes: NaN and infinities, integers of hundreds of
digits, deep nesting, strings where numbers go, names that are paths (``/abs``,
``../x``), huge counts. The property: the file loads (and its values are in range) or
it is refused with one short line; a name read from a file never becomes a path outside
the output folder; nothing hangs, nothing grows without bound.
"""

import json
import math
import os
import shutil

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from minitaxis import files
from minitaxis.errors import BadParameter

pytest.importorskip("numpy")

HOSTILE_NUMBERS = st.one_of(
    st.floats(), st.just(float("nan")), st.just(float("inf")), st.just(-float("inf")),
    st.integers(-10 ** 400, 10 ** 400), st.just(10 ** 400), st.integers(-5, 5),
    st.sampled_from([1e-300, 1e300, -1.0, 0.0, 1e-9]))
HOSTILE_STRINGS = st.sampled_from(["/abs/path", "../x", "a/b", "..", ".", "", "\x00", "x" * 300,
                                   "ü", "index", "summary.json", "con", "-rf"])
LEAF = st.one_of(HOSTILE_NUMBERS, HOSTILE_STRINGS, st.none(), st.booleans())
TREE = st.recursive(LEAF, lambda kids: st.lists(kids, max_size=3)
                    | st.dictionaries(HOSTILE_STRINGS, kids, max_size=3), max_leaves=10)


def _dumps(value):
    """JSON as a careless writer makes it: NaN and Infinity literals allowed."""
    return json.dumps(value, allow_nan=True)


def _one_line(e):
    text = str(e)
    assert "\n" not in text and len(text) < 1200, text
    return text


# -- JSON: the strict reader -------------------------------------------------------------------

@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=TREE, depth=st.integers(0, 3000))
def test_the_strict_json_reader_loads_only_finite_bounded_shallow_documents(tmp_path_factory,
                                                                            doc, depth):
    path = tmp_path_factory.mktemp("json") / "f.json"
    path.write_text("[" * depth + _dumps(doc) + "]" * depth)
    try:
        got = files.load_json(str(path), "summary")
    except BadParameter as e:
        _one_line(e)
        return
    files.check_tree(got, "x")  # what loads is finite, within 2**63 and shallow
    assert depth < files.MAX_DEPTH


# -- summary.json: report DIR -------------------------------------------------------------------

@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory):
    from minitaxis.cli import main

    out = tmp_path_factory.mktemp("simdir") / "s"
    assert main(["sim", "--duration", "3", "--scenario", "gaussian-orientation", "--seeds", "1",
                 "--out", str(out)]) == 0
    return out


def _paths(node, prefix=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


def _set(doc, keys, value):
    node = doc
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_any_field_of_summary_json_loads_checked_or_is_one_line(sim_dir, tmp_path_factory, data):
    from sim.report import ReportError, load_sim_dir

    good = json.loads((sim_dir / "summary.json").read_text())
    keys = data.draw(st.sampled_from(list(_paths(good))))
    doc = json.loads(json.dumps(good))
    _set(doc, keys, data.draw(TREE))
    d = tmp_path_factory.mktemp("sum")
    for name in os.listdir(sim_dir):
        if name.endswith(".csv"):
            shutil.copy(sim_dir / name, d / name)
    (d / "summary.json").write_text(_dumps(doc))
    try:
        studies = load_sim_dir(str(d))
    except ReportError as e:
        _one_line(e)
        return
    for study in studies:  # what loaded is what the figures can draw
        assert all(math.isfinite(v) for v in study.peak)
        for run in study.runs:
            for key in ("arrival_s", "crossing_s", "retention"):
                v = run.metrics.get(key)
                assert v is None or (isinstance(v, (int, float)) and math.isfinite(v))


@pytest.mark.parametrize("name", ["/abs/escape", "a/../../escape", "..", "<script>ü" + "x" * 300])
def test_names_from_summary_json_never_lead_out_of_the_report(sim_dir, tmp_path, name):
    """The hostile pass's case: a scenario named "/abs/path" or "../x" wrote PNGs outside."""
    pytest.importorskip("matplotlib")
    from sim.report import load_sim_dir, write_report

    work = tmp_path / "work"
    d = work / "dir"
    shutil.copytree(sim_dir, d)
    doc = json.loads((d / "summary.json").read_text())
    scen = doc["scenarios"].pop("gaussian-orientation")
    doc["scenarios"][name] = scen
    for r in doc["runs"]:
        r["scenario"] = name
    (d / "summary.json").write_text(json.dumps(doc))
    before = sorted(os.listdir(work))
    written = write_report(load_sim_dir(str(d)), str(work / "out"))
    assert sorted(os.listdir(work)) == sorted(before + ["out"])  # nothing beside the report
    out = os.path.realpath(work / "out")
    assert written and all(os.path.dirname(p) == out for p in written)
    assert not os.path.exists("/abs/escape")
    html = (work / "out" / "index.html").read_text()
    assert "<script>" not in html and "&lt;script&gt;" in html or "<script>" not in name


@pytest.mark.parametrize("trace", ["/etc/passwd", "../../summary.json", "sub/x.csv", "", None,
                                   5, "/dev/zero"])
def test_a_trace_named_in_summary_json_is_a_plain_file_inside_the_folder(sim_dir, tmp_path,
                                                                         trace):
    from sim.report import ReportError, load_sim_dir

    d = tmp_path / "dir"
    shutil.copytree(sim_dir, d)
    doc = json.loads((d / "summary.json").read_text())
    doc["runs"][0]["trace"] = trace
    (d / "summary.json").write_text(json.dumps(doc))
    with pytest.raises(ReportError) as e:
        load_sim_dir(str(d))
    _one_line(e.value)


def test_a_fifo_or_dev_zero_as_a_trace_is_refused_without_hanging(sim_dir, tmp_path):
    from sim.report import ReportError, load_sim_dir

    d = tmp_path / "dir"
    shutil.copytree(sim_dir, d)
    doc = json.loads((d / "summary.json").read_text())
    os.unlink(d / doc["runs"][0]["trace"])
    os.mkfifo(d / doc["runs"][0]["trace"])
    with pytest.raises(ReportError, match="not a regular file"):
        load_sim_dir(str(d))
    os.unlink(d / doc["runs"][0]["trace"])
    os.symlink("/dev/zero", d / doc["runs"][0]["trace"])
    with pytest.raises(ReportError, match="not a regular file"):
        load_sim_dir(str(d))


# -- TOML: presets and config -----------------------------------------------------------------

TOML_NAMES = st.sampled_from(["interval", "epsilon", "learning_rate", "discount",
                              "passive_penalty", "filter_window", "active_speed",
                              "turn_rate_min", "turn_rate_max", "p_stop", "p_go", "bogus",
                              "reward_rule"])
TOML_VALUES = st.one_of(
    st.floats(allow_nan=True), st.integers(-10 ** 30, 10 ** 30), st.booleans(),
    st.sampled_from(["nan", "inf", "x", "", "thesis"]), st.just(1e-9), st.just(1e300))


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == math.inf else "-inf" if v == -math.inf
                                     else repr(v))
    if isinstance(v, int):
        return str(v)
    return json.dumps(v)


@st.composite
def presets_text(draw):
    tables = draw(st.dictionaries(st.sampled_from(["learner", "run-tumble", "random-walk",
                                                   "nobody"]),
                                  st.dictionaries(TOML_NAMES, TOML_VALUES, max_size=4),
                                  min_size=1, max_size=3))
    lines = []
    for name, table in tables.items():
        lines.append("[%s]" % json.dumps(name))
        lines += ["%s = %s" % (k, _toml_value(v)) for k, v in table.items()]
    if draw(st.booleans()):
        lines.append("deep = " + "[" * 100 + "]" * 100)
    return "\n".join(lines) + "\n"


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=presets_text())
def test_presets_load_valid_or_are_one_line(tmp_path_factory, text):
    from minitaxis import controllers
    from sim import presets

    path = tmp_path_factory.mktemp("presets") / "p.toml"
    path.write_text(text)
    try:
        tables = presets.load(str(path))
    except BadParameter as e:
        _one_line(e)
        return
    for controller, table in tables.items():  # what loads is a valid setting set
        full = controllers.get(controller).full_settings(table)
        if "interval" in full:
            assert 0.001 <= full["interval"] <= 86400


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(settings_=st.dictionaries(TOML_NAMES, TOML_VALUES, max_size=5))
def test_a_config_file_of_hostile_values_runs_or_is_one_line(tmp_path_factory, settings_):
    from minitaxis.cli import main

    path = tmp_path_factory.mktemp("config") / "c.toml"
    path.write_text("".join("%s = %s\n" % (k, _toml_value(v)) for k, v in settings_.items()))
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = main(["sim", "--duration", "3", "--scenario", "gaussian-orientation",
                       "--seeds", "1", "--config", str(path), "--format", "json"])
    assert status in (0, 2), err.getvalue()
    if status == 2:
        assert len(err.getvalue().splitlines()) == 1, err.getvalue()


# -- CSV: profiles and traces -------------------------------------------------------------------

CELL = st.one_of(st.floats(allow_nan=True).map(repr), st.integers(-10 ** 30, 10 ** 30).map(str),
                 st.sampled_from(["", "nan", "inf", "1e400", "x", "-0", " 1", "1,2", "\x00"]))


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=st.lists(st.lists(CELL, min_size=1, max_size=5), max_size=12),
       many=st.sampled_from([0, 0, 0, 2001, 5000]))
def test_a_profile_csv_loads_a_usable_curve_or_is_one_line(tmp_path_factory, rows, many):
    from sim.profile import load_profile

    path = tmp_path_factory.mktemp("profile") / "p.csv"
    body = ["distance_m,reading"] + [",".join(r) for r in rows]
    body += ["%g,%g" % (i * 0.001, 1000 - i * 0.1) for i in range(many)]
    path.write_text("\n".join(body) + "\n")
    try:
        curve = load_profile(str(path))
    except BadParameter as e:
        _one_line(e)
        return
    assert 3 <= len(curve.readings) <= 2000
    assert all(math.isfinite(v) for v in curve.readings)


TRACE_HEADER = "t,x,y,heading,reading,phase,state,action,reward,hazard"


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=st.lists(st.lists(CELL, min_size=10, max_size=10), max_size=6),
       good=st.integers(0, 5), torn=st.booleans())
def test_a_trace_loads_checked_rows_or_is_one_line(tmp_path_factory, rows, good, torn):
    from minitaxis.trace import TraceError, read_rows

    path = tmp_path_factory.mktemp("trace") / "t.csv"
    body = [TRACE_HEADER] + ["%.6f,0.0,0.0,0.0,1.0,0,0,0,0.0," % (0.1 * i) for i in range(good)]
    body += [",".join(r) for r in rows]
    path.write_text("\n".join(body) + ("" if torn else "\n"))
    try:
        got, valid, tail = read_rows(str(path))
    except TraceError as e:
        _one_line(e)
        return
    for row in got:
        assert math.isfinite(row.t) and 0 <= row.t <= 8.64e11
        for v in (row.x, row.y, row.reading, row.reward):
            assert v is None or math.isfinite(v)
