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
far from the evaluation seeds). The runs go through :func:`simulate` on the
study's engine: ``"batch"`` (the default where numpy is installed; the controllers
with a batch form, the registry's ``batch``) or ``"scalar"`` (the reference). A
trial is a plain dict (:func:`make_task`), so it can be sent to another process;
:func:`evaluate` runs it wherever it is, and :func:`evaluate_many` runs several
trials' runs as one batch of the batch engine
(:class:`sim.tune.executors.BatchExecutor` asks Optuna for ``k`` trials at a time,
``k`` from :func:`batch_trials`: enough trials to fill :data:`BATCH_ROBOTS`
robots, at most :data:`MAX_BATCH_TRIALS`).
"""

import statistics
import time

from minitaxis import controllers as registry
from sim import presets

__all__ = ["DEFAULT_SEED", "TIE_WEIGHT", "BATCH_MIN_RUNS", "BATCH_ROBOTS", "MAX_BATCH_TRIALS",
           "ENGINES", "Stopped", "score", "engine_for", "default_engine", "batch_trials",
           "runs_per_trial", "plan_trial", "simulate", "evaluate", "evaluate_many", "make_task"]

DEFAULT_SEED = 100000  # tuning seeds: far from the study's evaluation seeds (0 on)
TIE_WEIGHT = 0.001
BATCH_MIN_RUNS = 200  # learner runs per trial from which the batch engine is faster (bench_tune)
BATCH_ROBOTS = 1000  # robots per batch of trials: the engine's cost per robot is flat from here
MAX_BATCH_TRIALS = 16  # at most this many trials per batch: TPE still learns between batches
ENGINES = ("scalar", "batch")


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
    batch form when numpy is installed, else ``"scalar"`` (the choice for one trial at a
    time when no engine is given; :func:`default_engine` is tune's default)."""
    if registry.get(controller).batch is not None and runs >= BATCH_MIN_RUNS:
        return default_engine()
    return "scalar"


def default_engine():
    """``"batch"`` where numpy is installed, else ``"scalar"``."""
    from sim.compare import default_engine as compare_default

    return compare_default()


def batch_trials(runs_per_trial):
    """``k``, the trials one batch evaluates: enough to fill :data:`BATCH_ROBOTS` robots, at
    least 1, at most :data:`MAX_BATCH_TRIALS`."""
    return max(1, min(MAX_BATCH_TRIALS, -(-BATCH_ROBOTS // max(1, runs_per_trial))))


def runs_per_trial(scenario_specs, seeds):
    """The number of runs of one trial."""
    return seeds * sum(len(s.starts) for s in _scenarios(scenario_specs).values())


def plan_trial(controller, settings, scenario_specs, seeds, seed, duration):
    """``(runs, scenarios)`` of one trial: ``minitaxis compare``'s runs
    (:func:`sim.presets.plan`) of ``controller`` with own ``settings``."""
    scens = _scenarios(scenario_specs)
    own, motion, interval = registry.get(controller).split(settings)
    runs = presets.plan([controller], scens, seeds, seed, duration, interval, None, motion,
                        dict(scenario_specs), {controller: own} if own else {})
    return runs, scens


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

    runs, scens = plan_trial(controller, settings, scenario_specs, seeds, seed, duration)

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


def evaluate_many(tasks, stop=None):
    """Several trials at once on the batch engine: every run of every task in one call of
    the engine (one batch per controller kind), then each task scored as :func:`evaluate`
    scores it; the outcomes in order (a trial with a run that failed: the
    :class:`sim.batch.RunFailed` instead; the other trials keep their outcomes)."""
    from sim.batch import RunFailed
    from sim.engine import get_engine

    t0 = time.perf_counter()
    if stop is not None and stop():
        raise Stopped()
    jobs, spans, plans = [], [], []
    for task in tasks:
        specs = [(name, dict(s)) for name, s in task["scenarios"]]
        runs, _ = plan_trial(task["controller"], task["settings"], specs, task["seeds"],
                             task["seed"], task["duration"])
        spans.append((len(jobs), len(jobs) + len(runs)))
        plans.append((specs, runs))
        jobs += runs
    failure = None
    try:
        results = get_engine("batch")(jobs)
    except RunFailed as e:  # only the trials with a failed run fail
        results, failure = e.results, e
    seconds = (time.perf_counter() - t0) / max(1, len(tasks))
    out = []
    for task, (lo, hi), (specs, runs) in zip(tasks, spans, plans):
        if any(r is None for r in results[lo:hi]):
            out.append(failure)
            continue
        mine = [dict(r, controller=job.controller) for r, job in zip(results[lo:hi], runs)]
        value, per = score(mine, [n for n, _ in specs], task["duration"])
        out.append({"score": value, "scenarios": per, "seconds": seconds, "engine": "batch"})
    return out


def make_task(controller, settings, scenario_specs, seeds, seed, duration, engine=None):
    """The plain dict :func:`evaluate` takes (picklable, sent to workers); ``engine`` None:
    :func:`engine_for` the trial's size."""
    if engine is None:
        engine = engine_for(controller, runs_per_trial(scenario_specs, seeds))
    return {"controller": controller, "settings": dict(settings),
            "scenarios": [[n, dict(s)] for n, s in scenario_specs], "seeds": seeds,
            "seed": seed, "duration": float(duration), "engine": engine}
