"""What a set of several-robot runs says: counts with Wilson intervals, medians with bootstrap ones.

:func:`summarize` takes the rows of :func:`sim.swarm.simulate_swarm` (one room, one
controller, one sharing mode, one team size) and returns, JSON-compatible:

========================= ===========================================================
key                       meaning
========================= ===========================================================
``runs``, ``n_robots``    swarm runs, robots per run
``robot_runs``            ``runs * n_robots``: each robot's run counted once
``first_reached``         runs in which some robot reached the target's zone, with
                          ``first_reached_ci`` (Wilson 95 %, shares)
``k_reached``             runs in which ``k = ceil(N/2)`` robots did (``k_reached_ci``)
``reached``               robot-runs that reached it (``reach_ci``)
``at_target_end``         robot-runs that ended in the target's zone (``at_target_ci``)
``at_decoy_end``          robot-runs that ended in a decoy's zone (``at_decoy_ci``)
``first_arrival_median_s`` the median first arrival over all runs, a run where none
                          arrived ranking after every arrival (None when more than half
                          never did), with ``first_arrival_ci_s`` (percentile bootstrap)
``k_arrival_median_s``    the same for the k-th arrival (``k_arrival_ci_s``)
``retention_median``      over the robot-runs that arrived
``messages_per_run``,     the team messages and their bytes on the wire, per run, per
``bytes_per_run``,        robot-hour (``robot_hours`` = robot-runs x duration / 3600 s)
``messages_per_robot_hour``, ``bytes_per_robot_hour``
``contacts_per_robot_hour`` contacts between robots
``rejected``              team messages dropped by a receiver, all reasons
========================= ===========================================================

The bootstrap draws from a ``random.Random`` seeded from the master seed and the
cell's name (:func:`sim.compare.bootstrap_median`), so the same command prints the
same numbers. :func:`flat_robots` turns runs into one row per robot, the rows
:func:`sim.tune.score` and :func:`sim.metrics.summarize` take.
"""

import math
import random
import statistics

from sim.compare import DEFAULT_BOOTSTRAP, bootstrap_median
from sim.intervals import format_count, wilson_interval

__all__ = ["summarize", "flat_robots", "format_table", "COLUMNS"]


def flat_robots(rows):
    """One row per robot of every run (its ``robots`` entries, ``scenario`` kept)."""
    return [r for row in rows for r in row["robots"]]


def _finite(v):
    return None if v is None or math.isinf(v) else v


def _median_ci(values, resamples, rng):
    med, lo, hi = bootstrap_median(values, resamples, rng)
    return _finite(med), [_finite(lo), _finite(hi)]


def summarize(rows, duration_s, seed=0, cell="", resamples=DEFAULT_BOOTSTRAP):
    """The summary of one cell's swarm runs (see the module docstring)."""
    runs = len(rows)
    n = rows[0]["n_robots"] if rows else 0
    robots = flat_robots(rows)
    robot_runs = len(robots)
    hours = robot_runs * duration_s / 3600.0

    first = sum(1 for r in rows if r["first_arrival_s"] is not None)
    kth = sum(1 for r in rows if r["k_arrival_s"] is not None)
    reached = sum(1 for r in robots if r["arrival_s"] is not None)
    at_target = sum(r["at_target_end"] for r in rows)
    at_decoy = sum(r["at_decoy_end"] for r in rows)

    def boot(key, metric):
        rng = random.Random("minitaxis-swarm/%d/%s/%s" % (seed, cell, metric))
        return _median_ci([math.inf if r[key] is None else r[key] for r in rows], resamples, rng)

    f_med, f_ci = boot("first_arrival_s", "first")
    k_med, k_ci = boot("k_arrival_s", "k")
    retention = [r["retention"] for r in robots if r["retention"] is not None]
    messages = sum(r["messages"] for r in rows)
    nbytes = sum(r["bytes"] for r in rows)
    contacts = sum(r["contacts"] for r in robots)
    return {
        "runs": runs, "n_robots": n, "robot_runs": robot_runs,
        "first_reached": first, "first_reached_ci": wilson_interval(first, runs),
        "k": (n + 1) // 2, "k_reached": kth, "k_reached_ci": wilson_interval(kth, runs),
        "reached": reached, "reach_ci": wilson_interval(reached, robot_runs),
        "at_target_end": at_target, "at_target_ci": wilson_interval(at_target, robot_runs),
        "at_decoy_end": at_decoy, "at_decoy_ci": wilson_interval(at_decoy, robot_runs),
        "first_arrival_median_s": f_med, "first_arrival_ci_s": f_ci,
        "k_arrival_median_s": k_med, "k_arrival_ci_s": k_ci,
        "retention_median": statistics.median(retention) if retention else None,
        "messages_per_run": messages / runs if runs else None,
        "bytes_per_run": nbytes / runs if runs else None,
        "robot_hours": hours,
        "messages_per_robot_hour": messages / hours if hours else None,
        "bytes_per_robot_hour": nbytes / hours if hours else None,
        "contacts_per_robot_hour": contacts / hours if hours else None,
        "rejected": sum(sum(r["team"]["rejected"].values()) for r in rows),
    }


def _s(v, fmt):
    return "n.r." if v is None else fmt % v


def _median_cell(med, ci):
    text = _s(med, "%.1f")
    if ci[0] is None and ci[1] is None:
        return text
    return "%s [%s, %s]" % (text, _s(ci[0], "%.1f"), _s(ci[1], "%.1f"))


COLUMNS = ("first reached", "k reached", "first arrival s", "k-th arrival s",
           "at target (robots)", "at decoy (robots)", "msgs/robot-h", "kB/robot-h")


def row_cells(s):
    """The table cells of one summary, in :data:`COLUMNS` order."""
    kb = s["bytes_per_robot_hour"]
    return (format_count(s["first_reached"], s["runs"]), format_count(s["k_reached"], s["runs"]),
            _median_cell(s["first_arrival_median_s"], s["first_arrival_ci_s"]),
            _median_cell(s["k_arrival_median_s"], s["k_arrival_ci_s"]),
            format_count(s["at_target_end"], s["robot_runs"]),
            format_count(s["at_decoy_end"], s["robot_runs"]),
            "%.0f" % s["messages_per_robot_hour"], "%.1f" % (kb / 1000.0))


def format_table(title, labelled, label="controller"):
    """An aligned table: ``title``, then one row per ``(label, summary)`` of ``labelled``."""
    header = (label,) + COLUMNS
    rows = [(name,) + row_cells(s) for name, s in labelled]
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
    fmt = "  ".join(["%%-%ds" % widths[0]] + ["%%%ds" % w for w in widths[1:]])
    return "\n".join([title, (fmt % header).rstrip()] + [fmt % r for r in rows]) + "\n"
