"""``minitaxis report``: real PNG and HTML files from real ``minitaxis sim --out`` traces."""

import io
import os
import sys
from html.parser import HTMLParser

import pytest

from minitaxis.cli import main
from sim import report
from sim.report import figures

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SCENARIOS = ("gaussian-orientation", "angled-lamp")


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    argv = ["sim", "--seeds", "1", "--duration", "90", "--out", str(out)]
    for name in SCENARIOS:
        argv += ["--scenario", name]
    assert main(argv) == 0
    return out


class Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.srcs = []
        self.tables = 0

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.srcs.append(dict(attrs)["src"])
        if tag == "table":
            self.tables += 1


def pixels(png_bytes):
    import matplotlib.image

    return matplotlib.image.imread(io.BytesIO(png_bytes), format="png")


def test_report_writes_every_figure_and_a_page_that_shows_them(sim_dir, capsys):
    out = sim_dir / "report"
    assert main(["report", str(sim_dir)]) == 0
    printed = capsys.readouterr()[0].split()
    expected = ["%s-%s.png" % (s, k) for s in SCENARIOS for k in figures.FIGURES]
    for name in expected:
        path = out / name
        assert str(path) in printed
        data = path.read_bytes()
        assert data[:8] == PNG_MAGIC
        img = pixels(data)
        assert img.shape[0] > 100 and img.shape[1] > 100
        assert img.reshape(-1, img.shape[-1]).std(axis=0).max() > 0.01  # not one colour
    page = (out / "index.html").read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    parser = Images()
    parser.feed(page)
    assert sorted(parser.srcs) == sorted(expected)  # every figure, each once
    assert parser.tables == 2 * len(SCENARIOS)  # a summary and a per-run table each
    for name in SCENARIOS:
        assert "<h2>%s</h2>" % name in page
    assert "reached 1 m zone" in page


def test_a_small_plot_is_not_empty(sim_dir):
    """At thumbnail size the runs' lines must still be there, not just the axes."""
    studies = report.load_sim_dir(str(sim_dir))
    study = studies[0]
    study.runs = study.runs[:1]  # one run: its line is colour 0

    def blue_in_plots():
        fig = figures.xy_figure(study, size=(2.4, 1.8))
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        img = pixels(buf.getvalue())[..., :3]
        blue = (abs(img[..., 0] - 31 / 255) < 0.12) & (abs(img[..., 1] - 119 / 255) < 0.12) \
            & (abs(img[..., 2] - 180 / 255) < 0.12)
        total = 0
        for ax in fig.axes[:2]:  # the x(t) and y(t) plots, not the key's handle
            box = ax.get_window_extent()
            h = img.shape[0]
            total += blue[int(h - box.y1):int(h - box.y0), int(box.x0):int(box.x1)].sum()
        return total

    assert blue_in_plots() > 30  # the x(t) and y(t) lines
    study.runs[0].x = study.runs[0].y = study.runs[0].t = []  # an empty plot must fail
    assert blue_in_plots() <= 30


def test_the_simulators_exact_metrics_are_shown(sim_dir):
    import json

    doc = json.loads((sim_dir / "summary.json").read_text())
    exact = dict((r["trace"], r) for r in doc["runs"])
    seen = 0
    for study in report.load_sim_dir(str(sim_dir)):
        assert study.field is not None and study.peak == tuple(doc["scenarios"][study.name]["peak"])
        for run in study.runs:
            ref = exact[run.meta["trace"]]
            for key in ("arrival_s", "crossing_s", "closest_m", "retention"):
                assert run.metrics[key] == ref[key]
            assert sum(run.metrics["action_bins"]["n"]) == sum(
                1 for row in run.rows if row["reading"] != "")  # every decision binned
            seen += 1
    assert seen == len(doc["runs"])


def test_report_from_a_run_log(sim_dir, tmp_path, capsys):
    log = sim_dir / "angled-lamp-start1-seed0.csv"
    out = tmp_path / "log-report"
    assert main(["report", str(log), "--peak", "4.5,5", "--out", str(out)]) == 0
    for kind in figures.FIGURES:
        assert (out / ("angled-lamp-start1-seed0-%s.png" % kind)).read_bytes()[:8] == PNG_MAGIC
    assert "angled-lamp-start1-seed0-actions.png" in (out / "index.html").read_text()
    capsys.readouterr()


@pytest.mark.parametrize("make, argv, word", [
    (lambda d: None, ["--peak", "1,2"], "does not exist"),
    (lambda d: d.mkdir(), [], "summary.json"),
    (lambda d: d.write_text("a,b\n1,2\n"), ["--peak", "1,2"], "not a minitaxis trace"),
    (lambda d: d.write_text("t,x,y,heading,reading,phase,state,action,reward,hazard\n"),
     [], "needs --peak"),
    (lambda d: d.write_text("t,x,y,heading,reading,phase,state,action,reward,hazard\n"
                            "0.0,,,,1.0,1,2,0,0.0,\n"), ["--peak", "1,2"], "no poses"),
    (lambda d: d.write_text("t,x,y,heading,reading,phase,state,action,reward,hazard\n"),
     ["--peak", "x"], "--peak 'x' is malformed"),
])
def test_bad_input_is_a_one_line_usage_error(tmp_path, capsys, make, argv, word):
    target = tmp_path / "input"
    make(target)
    assert main(["report", str(target)] + argv) == 2
    err = capsys.readouterr()[1]
    assert word in err and err.count("\n") == 1


def test_missing_matplotlib_names_the_plot_extra(sim_dir, monkeypatch, capsys):
    for name in list(sys.modules):
        if name == "matplotlib" or name.startswith("matplotlib."):
            monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    out = sim_dir / "no-plot"
    assert main(["report", str(sim_dir), "--out", str(out)]) == 2
    assert "pip install -e '.[plot]'" in capsys.readouterr()[1]
    assert not os.path.exists(out)


def _lamp(sim_dir):
    return next(s for s in report.load_sim_dir(str(sim_dir)) if s.name == "angled-lamp")


def _legend_of(fig):
    """The figure's key: the one legend drawn anywhere in it."""
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    legends += list(fig.legends)
    assert len(legends) == 1, legends
    return legends[0]


def test_the_trajectory_legend_hides_no_start_marker_and_no_label(sim_dir):
    study = _lamp(sim_dir)
    fig = figures.trajectories_figure(study)
    fig.canvas.draw()
    ax = fig.axes[0]
    legend = _legend_of(fig).get_window_extent()
    for x, y, _ in study.starts:  # (1.5, 5) sits where an upper-left legend was
        px, py = ax.transData.transform((x, y))
        assert not legend.contains(px, py)
    assert legend.y1 <= ax.get_window_extent().y0  # below the map, not on it
    for a in fig.axes[:2]:  # the map and the zoom: their x labels stay clear of the key
        assert legend.y1 < a.xaxis.label.get_window_extent().y0


def test_a_robot_logs_key_does_not_run_into_the_x_label(sim_dir):
    """A robot log's map is wide and low: the key used to overlap its x label."""
    study = report.load_log(str(sim_dir / "angled-lamp-start1-seed0.csv"), (4.5, 5))[0]
    for make in (figures.trajectories_figure, figures.xy_figure, figures.bars_figure,
                 figures.actions_figure):
        fig = make(study)
        fig.canvas.draw()
        if make is figures.bars_figure:  # one run: its tick label names it, no key
            assert [t.get_text() for t in fig.axes[-1].get_xticklabels()] == [study.runs[0].label]
            continue
        key = _legend_of(fig).get_window_extent()
        for ax in fig.axes:
            label = ax.xaxis.label
            if label.get_text() and label.get_visible():
                assert not key.overlaps(label.get_window_extent()), (make.__name__, label)
            for tick in ax.get_xticklabels():
                if tick.get_text():
                    assert not key.overlaps(tick.get_window_extent()), make.__name__


def test_the_zoom_panel_shows_the_crossing_disc_larger_than_the_source_marker(sim_dir):
    study = _lamp(sim_dir)
    fig = figures.trajectories_figure(study)
    fig.canvas.draw()
    zoom = fig.axes[1]
    x0, x1 = zoom.get_xlim()
    assert x0 < study.peak[0] - study.crossing_radius and x1 > study.peak[0] + study.crossing_radius
    assert x1 - x0 <= 12 * study.crossing_radius  # zoomed: the disc is a sizeable part
    disc_px = abs(zoom.transData.transform((study.crossing_radius, 0))[0]
                  - zoom.transData.transform((0, 0))[0])
    star = [l for l in zoom.get_lines() if l.get_marker() == "*"][0]
    star_px = star.get_markersize() * fig.dpi / 72.0 / 2  # its radius
    assert disc_px > 2.5 * star_px  # the disc shows around the marker, not under it
    whole = fig.axes[0]  # at arena scale the disc was under the marker
    assert abs(whole.transData.transform((study.crossing_radius, 0))[0]
               - whole.transData.transform((0, 0))[0]) < disc_px / 3


def test_the_colourbar_has_ticks_along_the_whole_bar(sim_dir):
    import math

    fig = figures.trajectories_figure(_lamp(sim_dir))
    bar = next(a for a in fig.axes if a.get_ylabel() == "reading facing the source")
    lo, hi = bar.get_ylim()
    where = sorted(((t - lo) / (hi - lo)) ** figures.HEAT_GAMMA for t in bar.get_yticks()
                   if lo <= t <= hi)  # positions along the bar, 0..1
    assert where[0] < 0.05 and where[-1] > 0.95
    assert max(b - a for a, b in zip(where, where[1:])) < 0.3  # no bare stretch
    labels = [t.get_text() for t in bar.get_yticklabels()]
    assert all(label and not label.endswith(".0") for label in labels)
    vmin, vmax, ticks = figures.colour_scale([[20.0, 30.0], [500.0, 1020.0]])
    assert (vmin, vmax) == (20.0, 1020.0) and ticks[0] == 20.0 and ticks[-1] == 1000.0
    assert figures.colour_scale([[0.0, 1e-9], [3.0, 39.99]])[:2] == (0.0, 40.0)
    assert figures.colour_scale([[5.0, 5.0]])[2] is None
    assert all(math.isfinite(t) for t in ticks)


def test_bars_are_labelled_with_start_heading_and_seed(sim_dir):
    study = _lamp(sim_dir)
    fig = figures.bars_figure(study)
    labels = [t.get_text() for t in fig.axes[-1].get_xticklabels()]
    assert labels == ["(%g,%g) %g° s%d" % (r.meta["start"][0], r.meta["start"][1],
                                          r.meta["heading_deg"], r.meta["seed"])
                      for r in study.runs]
    assert labels[1] == "(1.5,5) 180° s1"
    many = report.Study(study.name, study.description, study.peak, study.capture_radius,
                        study.crossing_radius, study.runs * 4)
    rotated = figures.bars_figure(many).axes[-1].get_xticklabels()
    assert rotated[0].get_rotation() == 60  # 20 labels do not fit side by side


# ----- every figure at 1, 5, 20 and 200 runs ------------------------------------------------

@pytest.fixture(scope="module")
def many_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("many")
    assert main(["sim", "--seeds", "40", "--duration", "300", "--scenario", "gaussian-orientation",
                 "--out", str(out)]) == 0  # 200 short runs, 40 from each of 5 starts
    return out


def _subset(study, n):
    """``n`` of the study's runs spread over its starts (runs are stored start by start)."""
    runs = study.runs[::len(study.runs) // n][:n]
    return report.Study(study.name, study.description, study.peak, study.capture_radius,
                        study.crossing_radius, runs, study.field, study.arena, study.starts,
                        controller=study.controller)


def _rendered(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return pixels(buf.getvalue())[..., :3]


def _ink(img, box, height):
    """Share of non-white pixels of ``img`` inside the display box ``box`` (y from below)."""
    x0, x1 = int(max(0, box.x0)), int(min(img.shape[1], box.x1))
    y0, y1 = int(max(0, height - box.y1)), int(min(img.shape[0], height - box.y0))
    region = img[y0:y1, x0:x1]
    assert region.size, box
    return float((region.min(axis=-1) < 0.6).mean())


@pytest.mark.parametrize("n", [1, 5, 20, 200])
@pytest.mark.parametrize("kind", figures.FIGURES)
def test_every_figure_has_a_short_readable_key_and_its_data_at_any_number_of_runs(
        many_dir, kind, n):
    study = _subset(report.load_sim_dir(str(many_dir))[0], n)
    assert len(study.runs) == n
    fig = figures.MAKERS[kind](study)
    img = _rendered(fig)
    if kind == "bars" and n <= figures.MAX_RUN_KEYS:  # each bar named below, no key
        labels = [t.get_text() for t in fig.axes[-1].get_xticklabels()]
        assert labels == [figures.run_label(r) for r in study.runs]
        for ax in fig.axes:  # every run: a bar, or its n.r. mark
            marks = sum(1 for t in ax.texts if t.get_text() == "n.r.")
            assert _data_drawn(kind, ax) + marks == n
        return
    legend = _legend_of(fig)
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts and len(texts) <= figures.MAX_RUN_KEYS + 3  # past 10 runs: one per start
    if kind != "actions" and n > figures.MAX_RUN_KEYS:
        assert sum("runs)" in t for t in texts) == 5  # the five starts, with their counts
    box = legend.get_window_extent()
    assert _ink(img, box, img.shape[0]) > 0.01  # the key is drawn: text and handles
    main_ax = fig.axes[0] if kind != "bars" else fig.axes[1]  # bars: the arrival panel
    assert _data_drawn(kind, main_ax) >= (n if kind in ("trajectories", "xy") else 1)
    box = main_ax.get_window_extent()
    if kind == "trajectories":  # a heat map: the image varies, whatever the paths
        h = img.shape[0]
        region = img[int(h - box.y1):int(h - box.y0), int(box.x0):int(box.x1)]
        assert region.reshape(-1, 3).std(axis=0).max() > 0.05
    elif kind != "xy":  # (thin lines: the paths' count above is xy's check)
        assert _ink(img, box, img.shape[0]) > 0.025  # the data, not just the frame


def _data_drawn(kind, ax):
    """How many runs' worth of data ``ax`` holds: paths/series with points, or bars > 0."""
    if kind in ("trajectories", "xy"):
        return sum(1 for line in ax.get_lines() if len(line.get_xdata()) > 2)  # not a rule
    return sum(1 for patch in ax.patches if patch.get_height() > 0)


def test_an_empty_plot_or_a_missing_key_fails_the_image_check(many_dir):
    """The checks above can fail: no runs' data, or a key that is not drawn."""
    study = _subset(report.load_sim_dir(str(many_dir))[0], 5)
    for run in study.runs:
        run.x, run.y, run.t = [], [], []
    fig = figures.xy_figure(study)
    ax = fig.axes[0]
    img = _rendered(fig)
    assert _ink(img, ax.get_window_extent(), img.shape[0]) < 0.025
    assert _data_drawn("xy", ax) == 0
    assert _data_drawn("trajectories", figures.trajectories_figure(study).axes[0]) == 0
    legend = _legend_of(fig)
    legend.set_visible(False)
    img = _rendered(fig)
    assert _ink(img, legend.get_window_extent(), img.shape[0]) < 0.01


def test_no_action_figure_for_a_controller_without_actions(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--seeds", "1", "--duration", "30", "--controller", "braitenberg",
                 "--controller", "run-tumble", "--scenario", "angled-lamp", "--out",
                 str(out)]) == 0
    capsys.readouterr()
    for controller, has_actions in (("braitenberg", False), ("run-tumble", True)):
        assert main(["report", str(out / controller)]) == 0
        written = capsys.readouterr()[0]
        assert ("angled-lamp-actions.png" in written) == has_actions
        page = (out / controller / "report" / "index.html").read_text()
        assert ("angled-lamp-actions.png" in page) == has_actions
        assert "angled-lamp-bars.png" in page
