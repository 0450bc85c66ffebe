"""Controllers side by side: the same scenarios, starts and seeds for each, medians with CIs.

Controllers: the registry's (:mod:`minitaxis.controllers`, in its order), each
run through :func:`sim.engine.simulate`, i.e. the core's ``run_loop``.

Runs: every controller runs every scenario from each of its starts ``seeds``
times, run ``k`` from start ``i`` with seed ``seed + i*seeds + k`` (the layout
of ``minitaxis sim``, so the ``learner`` row is the ``sim`` study). A run is a
:class:`sim.engine.Job` naming its controller. A seed fixes the world's noise
stream (``minitaxis.seeding.stream(seed, "world")``) for every controller; the
controller's own random source is ``"learner"`` and the motion primitives draw
from ``"motion"`` (:mod:`sim.controllers`).

Summary per scenario and controller (:func:`summarize`):

* ``reached`` / ``crossed``: runs that entered the 1 m zone / the 0.1 m disc;
  ``reach_ci`` the Wilson 95 % interval of the reach share
  (:func:`sim.intervals.wilson_interval`); ``ended_at_decoy``: runs that ended
  in a decoy lamp's zone (a room with decoys);
* arrival: the median over *all* runs with a run that never arrived ranked
  after every arrival (as if at +infinity, never as a number): when more than
  half never arrived the median is "not reached" (``None`` in JSON), and so is
  an interval bound that falls on such runs;
* retention: the median over the runs that arrived (its definition needs an
  arrival);
* closest approach: the median over all runs;
* 95 % intervals: percentile bootstrap of the median (:func:`bootstrap_median`),
  ``B`` resamples drawn with a ``random.Random`` seeded from the master seed,
  the scenario, the controller and the metric: the same command prints the same
  numbers, byte for byte.
"""

import dataclasses
import math
import random
import statistics

from minitaxis import controllers as registry
from minitaxis.errors import BadParameter
from minitaxis.motion import Motion
from sim.intervals import format_count, wilson_interval
from sim.metrics import legend

__all__ = ["plan", "run_one", "run_comparison", "bootstrap_median", "summarize", "summaries",
           "format_tables", "trace_dir_name", "trace_name", "DEFAULT_BOOTSTRAP"]

DEFAULT_BOOTSTRAP = 2000  # resamples per interval
LEVEL = 0.95


# -- building the runs --------------------------------------------------------------------

def trace_dir_name(controller):
    """The directory name of ``controller``'s traces under ``compare --out`` (no ``:``)."""
    return controller.replace(":", "-")


def trace_name(job):
    """A run's trace file name, as ``minitaxis sim --out`` names it."""
    return "%s-start%d-seed%d.csv" % (job.scenario, job.start_index + 1, job.seed)


def plan(controllers, scenarios, seeds, seed=0, duration=800.0, interval=None, shared=None,
         motion=None, scenario_settings=None, own=None, out=None):
    """The :class:`~sim.engine.Job` list for ``controllers`` x ``scenarios`` (dict name ->
    Room), in that order.

    ``shared``: settings for every controller whose settings are plain (the learner's,
    under each variant's own); ``motion``: the motion primitives' (for every controller
    that drives them); ``interval``: the loop's decision interval (None: the default)
    for every controller without one of its own; ``scenario_settings``:
    ``{scenario: {name: value}}``; ``own``: ``{controller: {name: value}}``, a
    controller's own settings (over ``shared``); ``out``: a directory under which each
    run's trace goes to ``<controller>/<scenario>-start<i>-seed<s>.csv``.
    """
    import os

    from sim.engine import Job

    shared = dict(shared or {})
    motion = dict(motion or {})
    Motion(**motion)  # validate
    scenario_settings = scenario_settings or {}
    own = own or {}
    for name, settings in own.items():
        registry.get(name).check(settings)  # validate
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise BadParameter("seeds=%r is invalid: expected an integer >= 1" % (seeds,))
    runs = []
    for controller in controllers:
        entry = registry.get(controller)
        settings = dict(shared) if entry.plain else {}
        settings.update(own.get(controller, {}))
        entry.check(settings)
        step = float(entry.interval(settings, interval))
        settings = entry.merged(settings)
        for name, scen in scenarios.items():
            for i in range(len(scen.starts)):
                for k in range(seeds):
                    job = Job(name, start_index=i, seed=seed + i * seeds + k,
                              duration_s=float(duration), interval_s=step,
                              controller_settings=settings, motion_settings=motion,
                              scenario_settings=dict(scenario_settings.get(name, {})),
                              controller=controller)
                    if out is not None:
                        job = dataclasses.replace(job, trace_path=os.path.join(
                            out, trace_dir_name(controller), trace_name(job)))
                    runs.append(job)
    return runs


def run_one(job, scen):
    """Run one job through :func:`sim.engine.simulate` (its trace to ``job.trace_path``
    when set); the result has ``controller``."""
    from sim.engine import run_job

    result = run_job(job, scen)
    result["controller"] = job.controller
    return result


def run_comparison(jobs, scenarios, progress=None, engine=None):
    """Results of every job, in order, each with ``controller``. ``engine``: an engine
    function (:func:`sim.engine.get_engine`) for the jobs whose controller has a batch form
    (the registry's ``batch``); the others, and every job when ``engine`` is None, run on
    the scalar engine one at a time through :func:`run_one`. ``progress(done, total, job)``
    is called after each run (or batch)."""
    results = [None] * len(jobs)
    total = len(jobs)
    done = 0
    if engine is not None:
        idx = [i for i, j in enumerate(jobs) if registry.get(j.controller).batch is not None]
        if idx:
            mine = [jobs[i] for i in idx]

            def relay(done_, total_, job):
                progress(done_, total, job)

            out = engine(mine, progress=None if progress is None else relay)
            for i, res in zip(idx, out):
                res = dict(res)
                res["controller"] = jobs[i].controller
                results[i] = res
            done += len(idx)
    for i, job in enumerate(jobs):
        if results[i] is not None:
            continue
        results[i] = run_one(job, scenarios[job.scenario])
        done += 1
        if progress is not None:
            progress(done, total, job)
    return results


def default_engine():
    """``"batch"`` where numpy is installed (the fast path), else ``"scalar"``."""
    try:
        import numpy  # noqa: F401
    except ImportError:
        return "scalar"
    return "batch"


# -- statistics ----------------------------------------------------------------------------

def _median(values):
    return statistics.median(values)


def bootstrap_median(values, resamples=DEFAULT_BOOTSTRAP, rng=None, level=LEVEL):
    """``(median, low, high)``: the sample median and its percentile-bootstrap interval.

    ``resamples`` samples of ``len(values)`` drawn with replacement
    (``rng.choices``), the median of each, sorted: ``low`` is element
    ``floor((1 - level)/2 * B)`` and ``high`` element ``ceil((1 + level)/2 * B) - 1``.
    ``values`` may hold ``math.inf`` (a run that never arrived); ``rng`` is a
    ``random.Random`` (default seeded with 0). The interval is widened to include
    the sample median if it does not already (possible only with a handful of
    resamples). Empty ``values`` give ``(None, None, None)``.
    """
    values = list(values)
    if not values:
        return None, None, None
    if isinstance(resamples, bool) or not isinstance(resamples, int) or resamples < 1:
        raise BadParameter("resamples=%r is invalid: expected an integer >= 1" % (resamples,))
    if not 0.0 < level < 1.0:
        raise BadParameter("level=%r is invalid: expected 0 < level < 1" % (level,))
    rng = random.Random(0) if rng is None else rng
    n = len(values)
    meds = _resampled_medians(values, resamples, rng)
    lo = meds[int(math.floor((1.0 - level) / 2.0 * resamples))]
    hi = meds[int(math.ceil((1.0 + level) / 2.0 * resamples)) - 1]
    med = _median(values)
    return med, min(lo, med), max(hi, med)


def _resampled_medians(values, resamples, rng):
    """The sorted medians of ``resamples`` resamples ``rng.choices(values, k=len(values))``.

    With numpy, the same draws in one go: numpy's legacy generator is the same Mersenne
    Twister as ``random.Random`` and its doubles are ``random()``'s, so ``rng``'s state is
    handed over and back and the indices ``floor(random() * n)`` are ``choices``' own; the
    median of each row is :func:`statistics.median`'s (the middle value, or the two
    middle ones added and halved). The same numbers as the loop, many times faster."""
    n = len(values)
    try:
        import numpy as np
    except ImportError:
        np = None
    state = rng.getstate() if np is not None and type(rng) is random.Random else None
    if state is None or state[0] != 3:
        return sorted(_median(rng.choices(values, k=n)) for _ in range(resamples))
    gen = np.random.RandomState()
    gen.set_state(("MT19937", np.array(state[1][:624], dtype=np.uint32), state[1][624]))
    out = []
    arr = np.array(values, dtype=np.float64)
    rows = max(1, (1 << 22) // n)  # bounded memory
    for start in range(0, resamples, rows):
        count = min(rows, resamples - start)
        idx = np.floor(gen.random_sample(count * n) * float(n)).astype(np.int64)
        draws = np.sort(arr[idx.reshape(count, n)], axis=1)
        mid = n // 2
        meds = draws[:, mid] if n % 2 else (draws[:, mid - 1] + draws[:, mid]) / 2
        out.extend(meds.tolist())
    back = gen.get_state()
    rng.setstate((3, tuple(int(k) for k in back[1]) + (int(back[2]),), state[2]))
    return sorted(out)


def _finite(v):
    return None if v is None or math.isinf(v) else v


def summarize(results, seed=0, scenario="", controller="", resamples=DEFAULT_BOOTSTRAP):
    """The comparison's summary of one controller's runs in one scenario (JSON-compatible)."""

    def boot(values, metric):
        rng = random.Random("minitaxis-compare/%d/%s/%s/%s" % (seed, scenario, controller, metric))
        return bootstrap_median(values, resamples, rng)

    arrivals = [math.inf if r["arrival_s"] is None else r["arrival_s"] for r in results]
    retention = [r["retention"] for r in results if r["retention"] is not None]
    closest = [r["closest_m"] for r in results]
    a_med, a_lo, a_hi = boot(arrivals, "arrival")
    r_med, r_lo, r_hi = boot(retention, "retention")
    reached = sum(1 for r in results if r["arrival_s"] is not None)
    return {
        "runs": len(results),
        "reached": reached,
        "reach_ci": wilson_interval(reached, len(results)),
        "crossed": sum(1 for r in results if r["crossing_s"] is not None),
        "ended_at_decoy": sum(1 for r in results if r.get("ended_at") == "decoy"),
        "arrival_median_s": _finite(a_med),
        "arrival_ci_s": [_finite(a_lo), _finite(a_hi)] if results else [None, None],
        "retention_median": r_med,
        "retention_ci": [r_lo, r_hi],
        "closest_median_m": _median(closest) if closest else None,
    }


def summaries(results, controllers, scenarios, seed=0, resamples=DEFAULT_BOOTSTRAP):
    """``{scenario: {controller: summary}}`` in the given orders."""
    out = {}
    for name in scenarios:
        out[name] = {}
        for c in controllers:
            mine = [r for r in results if r["scenario"] == name and r["controller"] == c]
            out[name][c] = summarize(mine, seed, name, c, resamples)
    return out


# -- the table -----------------------------------------------------------------------------

def _s(v, fmt):
    return "n.r." if v is None else fmt % v


def _interval(lo, hi, fmt):
    if lo is None and hi is None:
        return ""
    return "[%s, %s]" % (_s(lo, fmt), _s(hi, fmt))


def format_tables(summary, scenarios, seeds=None):
    """The text tables, one per scenario. ``n.r.``: not reached (see the module docstring);
    reached with its Wilson 95 % interval; a room with decoys adds the runs that ended at
    one."""
    lines = []
    for name, per in summary.items():
        scen = scenarios[name]
        decoys = bool(getattr(scen, "decoys", ()))
        header = ("controller", "reached [95% CI]", "arrival median s [95% CI]", "crossed",
                  "retention median % [95% CI]", "closest median m") + (
                      ("ended at decoy",) if decoys else ())
        rows = []
        for c, s in per.items():
            n = s["runs"]
            arrival = _s(s["arrival_median_s"], "%.1f")
            ci = _interval(s["arrival_ci_s"][0], s["arrival_ci_s"][1], "%.1f")
            ret = "-" if s["retention_median"] is None else "%.1f" % (100 * s["retention_median"])
            rci = "" if s["retention_median"] is None else "[%.1f, %.1f]" % (
                100 * s["retention_ci"][0], 100 * s["retention_ci"][1])
            rows.append((c, format_count(s["reached"], n), (arrival + " " + ci).strip(),
                         "%d/%d" % (s["crossed"], n), (ret + " " + rci).strip(),
                         "-" if s["closest_median_m"] is None else "%.3f" % s["closest_median_m"])
                        + ((format_count(s["ended_at_decoy"], n),) if decoys else ()))
        widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
        fmt = "  ".join(["%%-%ds" % widths[0]] + ["%%%ds" % w for w in widths[1:]])
        note = ""
        if seeds is not None:
            starts = len(scen.starts)
            note = " (%d runs per controller: %d starts x %d seed%s)" % (
                starts * seeds, starts, seeds, "" if seeds == 1 else "s")
        lines.append("%s: %s%s" % (name, scen.description, note))
        lines.append((fmt % header).rstrip())
        lines.extend(fmt % r for r in rows)
        lines.append("")
    lines.append("n.r. = not reached: more than half the runs (or the runs at that bound) never "
                 "entered the 1 m zone.")
    lines.append("")
    lines.extend(legend(dict((name, scenarios[name]) for name in summary), over_all_runs=True))
    return "\n".join(lines) + "\n"
