"""The report's figures (the thesis's figures 4-10, section 5.2), one function per kind.

Matplotlib is optional (the ``plot`` extra) and imported only here, with the
Agg backend: no display needed. Each ``*_figure(study)`` returns a matplotlib
``Figure``; :data:`MAKERS` maps a kind of :data:`FIGURES` to its function and
:func:`figures_of` says which kinds a study gets.

The key stays short at any number of runs: up to :data:`MAX_RUN_KEYS` runs it
names each run; beyond that it names each start, ``(x, y) heading° (n runs)``,
and every run from one start is drawn in that start's colour
(:func:`run_groups`). Keys sit outside the plots, where they hide no data and
no axis label.
"""

import math

from minitaxis.errors import BadParameter
from sim.report.loading import ReportError

__all__ = ["FIGURES", "MAKERS", "figures_of", "trajectories_figure", "xy_figure",
           "bars_figure", "actions_figure", "colour_scale", "run_label", "run_groups",
           "zoom_extent", "action_bins"]

FIGURES = ("trajectories", "xy", "bars", "actions")
DPI = 110
HEAT_CELLS = 160  # heat-map resolution per axis
HEAT_GAMMA = 0.5  # the heat map's PowerNorm exponent: spreads out the low readings
COLORBAR_TICKS = 6  # ticks on the heat map's colourbar, evenly spaced along the bar
MAX_RUN_KEYS = 10  # up to this many runs the figures' key names each run, beyond it each start
MIN_BAR_SLOTS = 6  # the bars' axis spans at least this many runs' width
MAX_BAR_LABELS = 40  # up to this many runs the bars are labelled one by one
ZOOM_CROSSINGS = 5.0  # the zoom panel spans the crossing radius times this, each side
DISC_ON_MAP = "#39ff14"  # the 0.1 m disc on the heat map: a green no run colour is near
_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")



def matplotlib_classes():
    """``(Figure, FigureCanvasAgg)``, or :class:`ReportError` naming the ``plot`` extra."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        from minitaxis.errors import install_hint

        raise ReportError("the report needs matplotlib, which is not installed: "
                          + install_hint("plot"))
    return Figure, FigureCanvasAgg


def figures_of(study):
    """The figure kinds drawn for ``study``: every one of :data:`FIGURES`, except the
    action panel for a controller without actions (its registry entry says so; a name
    the registry does not know gets every figure)."""
    from minitaxis import controllers

    try:
        has_actions = controllers.get(study.controller).has_actions
    except BadParameter:
        has_actions = True
    kinds = FIGURES if has_actions else tuple(k for k in FIGURES if k != "actions")
    if study.teams:  # several robots a run: every robot's path on one map
        kinds += ("team",)
    return kinds



def _extent(study):
    if study.arena:
        x0, y0, x1, y1 = study.arena
        return x0, x1, y0, y1
    xs = [study.peak[0]] + [s[0] for s in study.starts]
    ys = [study.peak[1]] + [s[1] for s in study.starts]
    for run in study.runs:
        xs.extend(run.x)
        ys.extend(run.y)
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    pad = max(0.5, 0.08 * max(x1 - x0, y1 - y0))
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def _heat(field, peak, extent):
    x0, x1, y0, y1 = extent
    n = HEAT_CELLS
    grid = []
    for j in range(n):
        y = y0 + (j + 0.5) * (y1 - y0) / n
        row = []
        for i in range(n):
            x = x0 + (i + 0.5) * (x1 - x0) / n
            facing = math.atan2(peak[1] - y, peak[0] - x)  # the reading facing the source
            row.append(field.value(x, y, facing))
        grid.append(row)
    return grid


def _nice(value, rounding=round):
    """``value`` to two significant digits with the second one 0 or 5 (``rounding``
    ``round`` to the nearest, ``math.floor`` down); values <= 0 give 0."""
    if not value > 0.0:
        return 0.0
    step = 0.5 * 10.0 ** math.floor(math.log10(value))
    return float(rounding(value / step)) * step


def colour_scale(grid, gamma=HEAT_GAMMA, n=COLORBAR_TICKS):
    """``(vmin, vmax, ticks)`` for a heat map drawn with ``PowerNorm(gamma)``.

    The ticks are round values evenly spaced along the colourbar (not along the
    readings, which would leave the stretched low end bare): ``vmin``, then
    ``vmin + (vmax - vmin) * (k / (n - 1)) ** (1 / gamma)`` rounded by
    :func:`_nice`. ``vmin`` is 0 when the lowest reading is below 1 % of the highest,
    else the lowest reading rounded down; ``vmax`` the highest reading, or the
    top tick if that rounded up. A flat grid gives ``(lo, hi, None)``.
    """
    lo = min(min(row) for row in grid)
    hi = max(max(row) for row in grid)
    vmin = 0.0 if lo <= 0.01 * hi else _nice(lo, math.floor)
    if not hi > vmin:
        return lo, hi, None
    ticks = []
    for k in range(n):
        t = _nice(vmin + (hi - vmin) * (k / (n - 1.0)) ** (1.0 / gamma)) if k else vmin
        if t not in ticks:
            ticks.append(t)
    return vmin, max(hi, ticks[-1]), ticks


def run_label(run):
    """A short label of a run for crowded axes: ``(x,y) heading° s<seed>``, or its label."""
    m = run.meta
    start, seed = m.get("start"), m.get("seed")
    if start is None or seed is None:
        return run.label
    return "(%g,%g) %g° s%d" % (start[0], start[1], m.get("heading_deg", 0.0), seed)


def _figure(Figure, Canvas, size, constrained=False):
    fig = Figure(figsize=size, dpi=DPI, layout="constrained" if constrained else None)
    Canvas(fig)
    return fig


def _color(i):
    return _COLORS[i % len(_COLORS)]


def _start_key(run):
    """``"(x, y) heading°"`` of a simulated run's start; a robot log's own label."""
    m = run.meta
    start = m.get("start")
    if start is None:
        return run.label
    return "(%g, %g) %g°" % (start[0], start[1], m.get("heading_deg", 0.0))


def run_groups(study):
    """``[(label, colour, [run indices])]``: what the figures colour and name in their key.

    Up to :data:`MAX_RUN_KEYS` runs, one entry per run (its own label and colour);
    beyond that one entry per start, ``"(x, y) heading° (n runs)"``, every run
    from that start in its colour, so the key stays short at any number of runs.
    """
    runs = study.runs
    if len(runs) <= MAX_RUN_KEYS:
        return [(run.label, _color(i), [i]) for i, run in enumerate(runs)]
    by_start = {}
    for i, run in enumerate(runs):
        by_start.setdefault(_start_key(run), []).append(i)
    return [("%s (%d run%s)" % (key, len(idx), "" if len(idx) == 1 else "s"), _color(k), idx)
            for k, (key, idx) in enumerate(by_start.items())]


def _line_alpha(count):
    """Line opacity for ``count`` overlaid runs of one colour: they stay distinguishable."""
    return 0.9 if count <= 1 else max(0.12, min(0.9, 3.0 / count))


def _key(handles, labels, ax, ncol):
    """The figure's key in ``ax`` (an axes of its own below the plots, frame and ticks off)."""
    ax.set_axis_off()
    if handles:
        ax.legend(handles, labels, loc="upper center", ncol=ncol, fontsize=7, frameon=False,
                  borderaxespad=0.0, handlelength=1.6, columnspacing=1.2)


def _draw_map(ax, study, extent, groups, norm, zoom=False):
    """Heat map, paths, start markers, zones and source on ``ax`` over ``extent``; the image."""
    from matplotlib.patches import Circle

    im = None
    if study.field is not None:
        im = ax.imshow(_heat(study.field, study.peak, extent), origin="lower", extent=extent,
                       cmap="magma", alpha=0.85, aspect="equal", interpolation="bilinear",
                       norm=norm)
    for _, colour, idx in groups:
        alpha = _line_alpha(len(idx)) * (0.6 if zoom else 1.0)  # the zoom: many crossings
        for i in idx:
            run = study.runs[i]
            ax.plot(run.x, run.y, color=colour, linewidth=0.6 if zoom else 1.0, alpha=alpha)
            if run.x and not zoom:
                h = math.radians(float(run.rows[0]["heading"] or 0.0))
                ax.plot(run.x[0], run.y[0], marker=(3, 0, math.degrees(h) - 90.0), markersize=10,
                        color=colour, markeredgecolor="white", linestyle="none")
    on_map = study.field is not None  # light lines on the dark map, dark ones on white
    ax.add_patch(Circle(study.peak, study.capture_radius, fill=False,
                        color="white" if on_map else "black", linestyle="--", linewidth=1.5))
    ax.add_patch(Circle(study.peak, study.crossing_radius, fill=False, zorder=6,
                        color=DISC_ON_MAP if on_map else "#008080", linewidth=2.0 if zoom else 1.0))
    ax.plot(*study.peak, marker="*", markersize=6 if zoom else 15, color="yellow", zorder=7,
            markeredgecolor="black", markeredgewidth=0.5 if zoom else 1.0, linestyle="none")
    room_frame(ax, study, extent)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return im


def room_frame(ax, study, extent):
    """The room's walls (when it has an arena) on ``ax``, its limits ``extent`` and an equal
    aspect: the frame of every map (the runs' and the team's)."""
    from matplotlib.patches import Rectangle

    if study.arena:
        x0, y0, x1, y1 = study.arena
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="black",
                               linewidth=2))
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")


def zoom_extent(study):
    """The zoom panel's square around the source: :data:`ZOOM_CROSSINGS` crossing radii each
    side (0.5 m by default), so the 0.1 m disc is a fifth of its width."""
    half = ZOOM_CROSSINGS * study.crossing_radius
    px, py = study.peak
    return px - half, px + half, py - half, py + half


def trajectories_figure(study, size=(11.0, 6.4)):
    """Paths over the heat map, source, zones and starts, beside a zoom on the source (the
    0.1 m disc and the last metres); the key below both, one entry per run or per start."""
    Figure, Canvas = matplotlib_classes()
    from matplotlib.lines import Line2D

    groups = run_groups(study)
    ncol = 3 if len(groups) + 3 > 4 else len(groups) + 3
    rows = -(-(len(groups) + 3) // ncol)
    extent = _extent(study)
    height = size[1] if (extent[3] - extent[2]) >= 0.8 * (extent[1] - extent[0]) \
        else 0.75 * size[1]  # a wide map (a robot's log): no empty band above and below
    fig = _figure(Figure, Canvas, (size[0], height + 0.17 * rows), constrained=True)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.55, 1.0),
                            height_ratios=(height, 0.2 + 0.17 * rows))
    ax = fig.add_subplot(grid[0, 0])
    norm = ticks = None
    if study.field is not None:
        from matplotlib.colors import PowerNorm

        vmin, vmax, ticks = colour_scale(_heat(study.field, study.peak, extent))
        norm = PowerNorm(gamma=HEAT_GAMMA, vmin=vmin, vmax=vmax)
    im = _draw_map(ax, study, extent, groups, norm)
    ax.set_title("%s: trajectories" % study.name)
    zoom = fig.add_subplot(grid[0, 1])
    _draw_map(zoom, study, zoom_extent(study), groups, norm, zoom=True)
    zoom.set_title("within %g m of the source: the %g m disc"
                   % (ZOOM_CROSSINGS * study.crossing_radius, study.crossing_radius), fontsize=9)
    if im is not None:
        fig.colorbar(im, ax=[ax, zoom], shrink=0.8, label="reading facing the source",
                     ticks=ticks, format="%g")
    on_map = study.field is not None
    handles = [Line2D([], [], color=colour, linewidth=1.5) for _, colour, _ in groups]
    handles += [Line2D([], [], color="black", linestyle="--", linewidth=1.5),
                Line2D([], [], color=DISC_ON_MAP if on_map else "#008080", linewidth=1.5),
                Line2D([], [], marker="*", markersize=10, color="yellow",
                       markeredgecolor="black", linestyle="none")]
    labels = [label for label, _, _ in groups]
    labels += ["%g m zone" % study.capture_radius, "%g m disc" % study.crossing_radius, "source"]
    _key(handles, labels, fig.add_subplot(grid[1, :]), ncol)
    return fig


def xy_figure(study, size=(8.6, 5.0)):
    """x(t) and y(t) with the peak's coordinates dashed; the key right of the plots."""
    Figure, Canvas = matplotlib_classes()
    from matplotlib.lines import Line2D

    fig = _figure(Figure, Canvas, size, constrained=True)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 0.36))
    axes = [fig.add_subplot(grid[k, 0]) for k in (0, 1)]
    groups = run_groups(study)
    for ax, coord, target in ((axes[0], "x", study.peak[0]), (axes[1], "y", study.peak[1])):
        for _, colour, idx in groups:
            alpha = _line_alpha(len(idx))
            for i in idx:
                run = study.runs[i]
                ax.plot(run.t, getattr(run, coord), color=colour, linewidth=1.0, alpha=alpha)
        ax.axhline(target, color="black", linestyle="--", linewidth=1.2)
        ax.set_ylabel("%s (m)" % coord)
        ax.grid(alpha=0.3)
    axes[0].set_title("%s: position over time" % study.name)
    axes[1].set_xlabel("t (s)")
    handles = [Line2D([], [], color=colour, linewidth=1.5) for _, colour, _ in groups]
    handles.append(Line2D([], [], color="black", linestyle="--", linewidth=1.2))
    labels = [label for label, _, _ in groups]
    labels.append("peak (%g, %g) m" % study.peak)
    key = fig.add_subplot(grid[:, 1])
    key.set_axis_off()
    key.legend(handles, labels, loc="upper left", fontsize=7, frameon=False, borderaxespad=0.0)
    return fig


def bars_figure(study, size=(8.0, 6.0)):
    """Arrival, first crossing and retention per run (labelled with start, heading and
    seed up to :data:`MAX_BAR_LABELS` runs; coloured by start past :data:`MAX_RUN_KEYS`);
    never-reached runs marked."""
    Figure, Canvas = matplotlib_classes()
    from matplotlib.patches import Patch

    groups = run_groups(study)
    order = [i for _, _, idx in groups for i in idx]  # runs of one start side by side
    colour_of = dict((i, colour) for _, colour, idx in groups for i in idx)
    runs = [study.runs[i] for i in order]
    labels = [run_label(run) for run in runs]
    ticks = list(range(len(labels)))
    named = len(labels) <= MAX_BAR_LABELS
    longest = max([len(t) for t in labels] + [1])
    rotate = named and len(labels) * longest * 0.06 > 0.85 * size[0]  # ~0.06 in per character
    if rotate:
        size = (size[0], size[1] + 0.055 * longest)
    grouped = len(study.runs) > MAX_RUN_KEYS
    if grouped:
        size = (size[0], size[1] + 0.2 * -(-len(groups) // 3))
    fig = _figure(Figure, Canvas, size, constrained=True)
    key_rows = -(-len(groups) // 3) if grouped else 0
    grid = fig.add_gridspec(4 if grouped else 3, 1,
                            height_ratios=(1, 1, 1, 0.12 * key_rows) if grouped else (1, 1, 1))
    if grouped:  # made first, so fig.axes[-1] stays the last panel
        _key([Patch(color=colour) for _, colour, _ in groups], [label for label, _, _ in groups],
             fig.add_subplot(grid[3, 0]), 3)
    panels = (("arrival_s", "arrival in %g m zone (s)" % study.capture_radius, 1.0),
              ("crossing_s", "first %g m crossing (s)" % study.crossing_radius, 1.0),
              ("retention", "retention after arrival (%)", 100.0))
    width = 0.8 if len(runs) <= 60 else 1.0  # many runs: bars touch, no gaps to alias
    axes = []
    for k, (key, title, scale) in enumerate(panels):
        ax = fig.add_subplot(grid[k, 0])
        axes.append(ax)
        values = [run.metrics[key] for run in runs]
        heights = [0.0 if v is None else v * scale for v in values]
        ax.bar(ticks, heights, width=width, color=[colour_of[i] for i in order],
               edgecolor="black" if len(runs) <= 60 else "none", linewidth=0.5)
        top = max(heights + [1.0])
        never = [i for i, v in enumerate(values) if v is None]
        if never and named:
            for i in never:
                ax.text(i, 0.02 * top, "n.r.", ha="center", va="bottom", fontsize=7,
                        rotation=90)
        elif never:
            ax.plot(never, [0.0] * len(never), linestyle="none", marker="|", markersize=6,
                    color="black", clip_on=False)
        ax.set_ylabel(title, fontsize=8)
        pad = max(0.5, (MIN_BAR_SLOTS - len(runs)) / 2.0)  # a few runs: narrow bars, centred
        ax.set_xlim(-pad, len(runs) - 1 + pad)
        ax.set_xticks(ticks if named else [])
        if k == len(panels) - 1 and named:  # the labels once, under the last
            ax.set_xticklabels(labels, fontsize=7, rotation=60 if rotate else 0,
                               ha="right" if rotate else "center", rotation_mode="anchor")
        elif named:
            ax.set_xticklabels([""] * len(labels))
        ax.set_ylim(0, 105 if key == "retention" else 1.05 * top)  # no negative times
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_title("%s: per run (%s = never)" % (study.name,
                                                     "n.r." if named else "tick at 0"))
    axes[-1].set_xlabel("run: start (x,y), heading, seed" if named else
                        "%d runs, grouped by start" % len(runs))
    return fig


def action_bins(study):
    """``(width_deg, n, action0)`` summed over the study's runs."""
    width = None
    n = action0 = None
    for run in study.runs:
        b = run.metrics["action_bins"]
        if n is None:
            width, n, action0 = b["width_deg"], list(b["n"]), list(b["action0"])
        else:
            n = [p + q for p, q in zip(n, b["n"])]
            action0 = [p + q for p, q in zip(action0, b["action0"])]
    return width, n, action0


def actions_figure(study, size=(7.0, 4.2)):
    """Action-0 share per heading-error bin (and the number of decisions per bin); the key
    above the plot, where no bar can reach."""
    Figure, Canvas = matplotlib_classes()
    fig = _figure(Figure, Canvas, size, constrained=True)
    ax = fig.add_subplot(1, 1, 1)
    width, n, action0 = action_bins(study)
    centres = [-180.0 + (i + 0.5) * width for i in range(len(n))]
    share = [100.0 * a / c if c else 0.0 for a, c in zip(action0, n)]
    ax.bar(centres, share, width=0.9 * width, color="#1f77b4", edgecolor="black",
           linewidth=0.4, label="action 0 (no forced switch)")
    ax.set_xlim(-180, 180)
    ax.set_ylim(0, 105)
    ax.set_xticks(list(range(-180, 181, 45)))
    ax.set_xlabel("heading error (deg): heading minus bearing to the peak")
    ax.set_ylabel("decisions choosing action 0 (%)")
    ax.grid(axis="y", alpha=0.3)
    twin = ax.twinx()
    twin.plot(centres, n, color="#d62728", linewidth=1.2, marker=".", label="decisions")
    twin.set_ylabel("decisions per bin", color="#d62728")
    twin.set_ylim(0, max(n + [1]) * 1.1)
    ax.set_title("%s: action use by heading error (%d run%s)"
                 % (study.name, len(study.runs), "" if len(study.runs) == 1 else "s"))
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="lower center", ncol=2, fontsize=8,
              bbox_to_anchor=(0.5, 1.07), frameon=False, borderaxespad=0.0)  # above, on no bar
    return fig


MAKERS = {"trajectories": trajectories_figure, "xy": xy_figure, "bars": bars_figure,
           "actions": actions_figure}
