"""What a tuning trial runs and how it is scored: the same objective for every controller.

Per scenario: the share of runs that reached the 1 m zone times the median
retention over the runs that arrived (0 when none arrived); the score is the
mean of that over the scenarios, minus ``TIE_WEIGHT`` (0.001) times the mean
over the scenarios of the arrival median as a fraction of the run's duration
(the median over all runs, a run that never arrived counting as the whole
duration). Higher is better: reaching and staying count, arriving sooner only
breaks near-ties (it moves the score by at most 0.001).

Every trial runs the same runs: each scenario from each start ``seeds`` times,
run ``k`` from start ``i`` with seed ``seed + i*seeds + k`` (the layout of
``minitaxis sim``/``compare``; tuning seeds default to :data:`DEFAULT_SEED`,
far from the evaluation seeds). The runs go through :func:`simulate`; a learner
trial with at least :data:`BATCH_MIN_RUNS` runs of a controller with a batch
form uses the batch engine (numpy), which is faster from that size on
(``tools/bench_tune.py``); the others run on the scalar engine. A trial is a plain dict (:func:`make_task`),
so it can be sent to another process; :func:`evaluate` runs it wherever it is.
"""

import statistics
import time

from minitaxis import controllers as registry
from sim import presets

__all__ = ["DEFAULT_SEED", "TIE_WEIGHT", "BATCH_MIN_RUNS", "Stopped", "score", "engine_for",
           "simulate", "evaluate", "make_task"]

DEFAULT_SEED = 100000  # tuning seeds: far from the study's evaluation seeds (0 on)
TIE_WEIGHT = 0.001
BATCH_MIN_RUNS = 200  # learner runs per trial from which the batch engine is faster (bench_tune)


class Stopped(Exception):
    """The tuning was asked to stop (a signal) in the middle of a trial."""


def score(results, scenario_names, duration):
    """``(score, {scenario: summary})`` of one trial's results (see the module docstring)."""
    per = {}
    for name in scenario_names:
        mine = [r for r in results if r["scenario"] == name]
        arrived = [r for r in mine if r["arrival_s"] is not None]
        share = len(arrived) / len(mine)
        ret = statistics.median([r["retention"] for r in arrived]) if arrived else 0.0
        arrival = statistics.median([duration if r["arrival_s"] is None else r["arrival_s"]
                                     for r in mine])
        per[name] = {"runs": len(mine), "reached": len(arrived), "retention_median": ret,
                     "arrival_median_s": arrival, "score": share * ret}
    main = statistics.fmean(p["score"] for p in per.values())
    tie = statistics.fmean(p["arrival_median_s"] / duration for p in per.values())
    return main - TIE_WEIGHT * tie, per


_SCENARIOS = {}  # per process (a Dask worker builds each scenario once)


def _scenarios(specs):
    from sim.scenarios import scenario

    out = {}
    for name, settings in specs:
        key = (name, tuple(sorted(settings.items())))
        if key not in _SCENARIOS:
            _SCENARIOS[key] = scenario(name, **settings)
        out[name] = _SCENARIOS[key]
    return out


def engine_for(controller, runs):
    """``"batch"`` for a trial of at least :data:`BATCH_MIN_RUNS` runs of a controller with a
    batch form, when numpy is installed; else ``"scalar"``."""
    if registry.get(controller).batch is not None and runs >= BATCH_MIN_RUNS:
        try:
            import numpy  # noqa: F401
        except ImportError:
            return "scalar"
        return "batch"
    return "scalar"


def simulate(controller, settings, scenario_specs, seeds, seed, duration, engine="scalar",
             stop=None):
    """The results of ``controller`` with own ``settings`` on every run of a trial.

    The one place tuning builds and runs simulations: the runs are
    ``minitaxis compare``'s (:func:`sim.presets.plan` over :func:`sim.compare.plan`,
    the same seed layout and the registry's controllers), each run
    through :func:`sim.engine.simulate`, the one assembly point of a simulated run
    (the batch engine for a large trial of a controller with a batch form). ``scenario_specs``:
    ``[(name, scenario settings)]``; ``stop``: a callable, true when the trial
    should stop (checked between runs; raises :class:`Stopped`).
    """
    from sim import compare
    from sim.engine import get_engine

    scens = _scenarios(scenario_specs)
    own, motion, interval = registry.get(controller).split(settings)
    runs = presets.plan([controller], scens, seeds, seed, duration, interval, None, motion,
                        dict(scenario_specs), {controller: own} if own else {})

    def check(done, total, run):
        if stop is not None and stop():
            raise Stopped()

    return compare.run_comparison(runs, scens, progress=check,
                                  engine=None if engine == "scalar" else get_engine(engine))


def evaluate(task, stop=None):
    """One trial: ``task`` (a plain dict, see :func:`make_task`) -> ``{"score", "scenarios",
    "seconds", "engine"}``. Runs wherever it is sent (this process or a Dask worker)."""
    t0 = time.perf_counter()
    specs = [(name, dict(s)) for name, s in task["scenarios"]]
    results = simulate(task["controller"], task["settings"], specs, task["seeds"],
                       task["seed"], task["duration"], task["engine"], stop)
    value, per = score(results, [n for n, _ in specs], task["duration"])
    return {"score": value, "scenarios": per, "seconds": time.perf_counter() - t0,
            "engine": task["engine"]}


def make_task(controller, settings, scenario_specs, seeds, seed, duration):
    """The plain dict :func:`evaluate` takes (picklable, sent to workers)."""
    runs = seeds * sum(len(s.starts) for s in _scenarios(scenario_specs).values())
    return {"controller": controller, "settings": dict(settings),
            "scenarios": [[n, dict(s)] for n, s in scenario_specs], "seeds": seeds,
            "seed": seed, "duration": float(duration), "engine": engine_for(controller, runs)}
