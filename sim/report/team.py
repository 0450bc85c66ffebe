"""The report's figure of several robots in one room: every robot's path of a run on one map.

One panel per run (the first :data:`MAX_PANELS` runs of a study): the field's
heat map, each robot's path in its own colour, its start (a triangle pointing
along its heading) and where it ended (a disc the size of its body), the
target's capture zone (dashed) and each decoy lamp's (dotted). Drawn from the
traces ``minitaxis sim --robots N --out DIR`` writes.
"""

import math

from minitaxis.robot import FOOTPRINT_RADIUS_M
from sim.report.figures import (DPI, HEAT_GAMMA, _color, _extent, _figure, _heat, colour_scale,
                                matplotlib_classes, room_frame)

__all__ = ["team_figure", "MAX_PANELS"]

MAX_PANELS = 6
COLUMNS = 3


def _panel(ax, study, team, extent, norm):
    from matplotlib.patches import Circle

    if study.field is not None:
        ax.imshow(_heat(study.field, study.peak, extent), origin="lower", extent=extent,
                  cmap="magma", alpha=0.85, aspect="equal", interpolation="bilinear", norm=norm)
    line = "white" if study.field is not None else "black"
    ended = {"target": 0, "decoy": 0}
    for k, i in enumerate(team):
        run = study.runs[i]
        colour = _color(k)
        ax.plot(run.x, run.y, color=colour, linewidth=0.9, alpha=0.9)
        if run.x:
            h = math.radians(float(run.rows[0]["heading"] or 0.0))
            ax.plot(run.x[0], run.y[0], marker=(3, 0, math.degrees(h) - 90.0), markersize=8,
                    color=colour, markeredgecolor="white", linestyle="none")
            ax.add_patch(Circle((run.x[-1], run.y[-1]), FOOTPRINT_RADIUS_M, color=colour, zorder=5,
                                ec="white", linewidth=0.6))
        where = run.meta.get("ended_at")
        if where in ended:
            ended[where] += 1
    ax.add_patch(Circle(study.peak, study.capture_radius, fill=False, color=line,
                        linestyle="--", linewidth=1.4))
    for d in study.decoys:
        ax.add_patch(Circle(d, study.capture_radius, fill=False, color=line, linestyle=":",
                            linewidth=1.4))
    ax.plot(*study.peak, marker="*", markersize=12, color="yellow", zorder=7,
            markeredgecolor="black", linestyle="none")
    room_frame(ax, study, extent)
    seed = study.runs[team[0]].meta.get("seed")
    ax.set_title("seed %s: %d of %d robots ended at the target, %d at a decoy"
                 % (seed, ended["target"], len(team), ended["decoy"]), fontsize=8)
    ax.tick_params(labelsize=7)


def team_figure(study, size=(11.0, 7.2)):
    """Every robot's path on one map, a panel per run (see the module docstring)."""
    Figure, Canvas = matplotlib_classes()
    teams = study.teams[:MAX_PANELS]
    cols = min(COLUMNS, len(teams))
    rows = -(-len(teams) // cols)
    fig = _figure(Figure, Canvas, (size[0], size[1] * rows / 2.0 + 0.6), constrained=True)
    extent = _extent(study)
    norm = None
    if study.field is not None:
        from matplotlib.colors import PowerNorm

        vmin, vmax, _ = colour_scale(_heat(study.field, study.peak, extent))
        norm = PowerNorm(gamma=HEAT_GAMMA, vmin=vmin, vmax=vmax)
    for k, team in enumerate(teams):
        _panel(fig.add_subplot(rows, cols, k + 1), study, team, extent, norm)
    fig.suptitle("%s: every robot's path, %d robots a run (%d of %d runs shown)"
                 % (study.name, len(study.teams[0]), len(teams), len(study.teams)))
    return fig
