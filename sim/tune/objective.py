"""What a tuning trial runs and how it is judged: the same objective for every controller.

Two objectives (:data:`OBJECTIVES`), chosen with ``minitaxis tune --objective``:

``arrival`` (the default)
    The mean over the scenarios of the arrival median, in seconds (the median
    over all runs; a run that never arrived counts as the whole duration),
    lower is better, **subject to** two constraints on every scenario: the
    share of runs that reached the 1 m zone is at least ``min_reach``
    (default :data:`DEFAULT_MIN_REACH`) and the median retention over the
    runs that arrived (0 when none did) is at least ``min_retention``
    (default :data:`DEFAULT_MIN_RETENTION`). The constraints go to Optuna's
    constraints support (``Trial.set_constraint``, one value per scenario
    and bound, ``bound - measured``, feasible when every value is <= 0);
    an infeasible trial ranks after every feasible one, by how far it
    misses (the sum of the positive values), then by its arrival.
``reach-retention`` (the score tuning used before the arrival objective)
    Per scenario the reach share times the median retention over the runs
    that arrived; the score is the mean of that over the scenarios, minus
    ``TIE_WEIGHT`` (0.001) times the mean arrival median as a fraction of
    the run's duration. Higher is better; arriving sooner only breaks
    near-ties. No constraints unless ``min_reach``/``min_retention`` are given.

Every trial runs the same runs: each scenario from each start ``seeds`` times,
run ``k`` from start ``i`` with seed ``seed + i*seeds + k`` (the layout of
``minitaxis sim``/``compare``; tuning seeds default to :data:`DEFAULT_SEED`,
far from the evaluation seeds). With ``starts="random"`` (``tune``'s default)
each run starts from a pose of :mod:`sim.tune.starts`, drawn from the run's
seed on a stream of its own, so tuning never starts where an evaluation does.
The runs go through :func:`simulate` on the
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
from minitaxis.errors import BadParameter
from minitaxis.setting import check_number, short
from sim import presets

__all__ = ["DEFAULT_SEED", "TIE_WEIGHT", "BATCH_MIN_RUNS", "BATCH_ROBOTS", "MAX_BATCH_TRIALS",
           "ENGINES", "OBJECTIVES", "DEFAULT_OBJECTIVE", "DEFAULT_MIN_REACH",
           "DEFAULT_MIN_RETENTION", "DIRECTIONS", "STARTS", "Stopped", "score", "judge",
           "check_objective", "check_seed", "check_rooms", "rank_key", "engine_for",
           "default_engine", "batch_trials",
           "runs_per_trial", "plan_trial", "simulate", "evaluate", "evaluate_many", "make_task"]

DEFAULT_SEED = 100000  # tuning seeds: far from the study's evaluation seeds (0 on)
MAX_SEED = 2 ** 62  # the largest first tuning seed: its runs' seeds stay within 64 bits
TIE_WEIGHT = 0.001
BATCH_MIN_RUNS = 200  # learner runs per trial from which the batch engine is faster (bench_tune)
BATCH_ROBOTS = 1000  # robots per batch of trials: the engine's cost per robot is flat from here
MAX_BATCH_TRIALS = 16  # at most this many trials per batch: TPE still learns between batches
ENGINES = ("scalar", "batch")

OBJECTIVES = ("arrival", "reach-retention")
DEFAULT_OBJECTIVE = "arrival"
DIRECTIONS = {"arrival": "minimize", "reach-retention": "maximize"}
DEFAULT_MIN_REACH = 0.95
"""``arrival``'s reach bound: at most 1 run in 20 may miss the zone, in every scenario."""
DEFAULT_MIN_RETENTION = 0.9
"""``arrival``'s retention bound: the thesis's worst simulated run held 88.8 %."""
STARTS = ("random", "listed")
"""Where tuning runs start: ``random`` (:mod:`sim.tune.starts`) or the rooms' listed starts."""


class Stopped(Exception):
    """The tuning was asked to stop (a signal) in the middle of a trial."""


def _bound(name, value, default):
    if value is None:
        return default
    try:  # the core's one numeric check: numpy scalars too, never a bool, NaN or infinity
        return check_number(name, value, 0.0, 1.0)
    except BadParameter:
        raise BadParameter("%s%s%s is invalid: expected a share from 0 to 1"
                           % (name, " " if name.startswith("-") else "=", short(value)))


def check_objective(objective=DEFAULT_OBJECTIVE, min_reach=None, min_retention=None,
                    names=("objective", "min_reach", "min_retention")):
    """``(objective, min_reach, min_retention)`` checked, the bounds' defaults filled in
    (``arrival``: :data:`DEFAULT_MIN_REACH`, :data:`DEFAULT_MIN_RETENTION`;
    ``reach-retention``: 0, no constraint); a :class:`BadParameter` names a bad one. The one
    check of every way in (``tune``'s options, the tuning suite file, the API); ``names``:
    how messages name the three (``tune`` names its options)."""
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise BadParameter("%s %r is unknown: expected one of %s"
                           % (names[0], objective, ", ".join(OBJECTIVES)))
    arrival = objective == "arrival"
    return (objective,
            _bound(names[1], min_reach, DEFAULT_MIN_REACH if arrival else 0.0),
            _bound(names[2], min_retention, DEFAULT_MIN_RETENTION if arrival else 0.0))


def check_seed(seed, name="seed"):
    """``seed`` as a first tuning seed, :data:`DEFAULT_SEED` to :data:`MAX_SEED`, else a
    :class:`BadParameter` naming it: every evaluation (``compare``, ``sim``,
    ``tools/heldout.py``) runs seeds from 0, so tuning runs none below :data:`DEFAULT_SEED`
    and no tuned setting was chosen on an evaluation's own runs. The one check of every way
    in (``tune --seed``, the tuning suite's ``seed`` and ``validation_seed``, the API);
    ``name``: how the message names it."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not DEFAULT_SEED <= seed <= MAX_SEED:
        raise BadParameter("%s%s%s is invalid: expected a tuning seed from %d to %d (the "
                           "evaluation seeds 0 to %d are never tuned on)"
                           % (name, " " if name.startswith("-") else "=", short(seed),
                              DEFAULT_SEED, MAX_SEED, DEFAULT_SEED - 1))
    return seed


def check_rooms(scenario_specs, name="room"):
    """:class:`BadParameter` when a scenario of ``scenario_specs`` (``[(name, settings)]``)
    is a room file of the held-out suite (:func:`sim.tune.heldout.check_tuning_room`): the
    held-out suite shares nothing with tuning. ``name``: how the message names the file."""
    from sim.scenarios import ROOM
    from sim.tune.heldout import check_tuning_room

    for _, settings in scenario_specs:
        if ROOM in settings:
            check_tuning_room(settings[ROOM], name)


def score(results, scenario_names, duration):
    """``(score, {scenario: summary})`` of one trial's results: the ``reach-retention``
    score (see the module docstring)."""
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


def judge(results, scenario_names, duration, objective=DEFAULT_OBJECTIVE, min_reach=None,
          min_retention=None):
    """``{"value", "scenarios", "constraints", "violation"}`` of one trial's results under
    ``objective`` (module docstring): ``value`` the objective (``arrival``: seconds, lower
    is better; ``reach-retention``: higher is better), ``constraints`` ``{"reach:NAME" |
    "retention:NAME": bound - measured}`` for each bound above 0 (feasible: every value <=
    0), ``violation`` the sum of their positive parts (0: feasible)."""
    objective, min_reach, min_retention = check_objective(objective, min_reach, min_retention)
    old, per = score(results, scenario_names, duration)
    if objective == "arrival":
        value = statistics.fmean(p["arrival_median_s"] for p in per.values())
    else:
        value = old
    constraints = {}
    for name, p in per.items():
        if min_reach > 0:
            constraints["reach:" + name] = min_reach - p["reached"] / p["runs"]
        if min_retention > 0:
            constraints["retention:" + name] = min_retention - p["retention_median"]
    violation = sum(v for v in constraints.values() if v > 0)
    return {"value": value, "scenarios": per, "constraints": constraints,
            "violation": violation}


def rank_key(direction, value, violation):
    """Sort key of a trial (smaller ranks first): every feasible trial (``violation`` 0)
    before every infeasible one, infeasible ones by how far they miss, then ``value`` in
    ``direction`` (``"minimize"`` or ``"maximize"``, :data:`DIRECTIONS`)."""
    return (violation > 0, violation, value if direction == "minimize" else -value)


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


def _check_starts(starts):
    if starts not in STARTS:
        raise BadParameter("starts=%r is unknown: expected one of %s"
                           % (starts, ", ".join(STARTS)))


def plan_trial(controller, settings, scenario_specs, seeds, seed, duration, starts="listed"):
    """``(runs, scenarios)`` of one trial: ``minitaxis compare``'s runs
    (:func:`sim.presets.plan`) of ``controller`` with own ``settings``; ``starts``:
    ``"listed"`` (the rooms' own starts, as ``compare`` runs them) or ``"random"`` (each run
    from :func:`sim.tune.starts.pose` of its seed: never an evaluation's start)."""
    _check_starts(starts)
    check_seed(seed)
    check_rooms(scenario_specs)
    scens = _scenarios(scenario_specs)
    own, motion, interval = registry.get(controller).split(settings)
    runs = presets.plan([controller], scens, seeds, seed, duration, interval, None, motion,
                        dict(scenario_specs), {controller: own} if own else {})
    if starts == "random":
        from sim.tune.starts import place

        runs = place(runs, scens)
    return runs, scens


def simulate(controller, settings, scenario_specs, seeds, seed, duration, engine="scalar",
             stop=None, starts="listed"):
    """The results of ``controller`` with own ``settings`` on every run of a trial.

    The one place tuning builds and runs simulations: the runs are
    ``minitaxis compare``'s (:func:`sim.presets.plan` over :func:`sim.compare.plan`,
    the same seed layout and the registry's controllers), each run
    through :func:`sim.engine.simulate`, the one assembly point of a simulated run
    (the batch engine for a large trial of a controller with a batch form). ``scenario_specs``:
    ``[(name, scenario settings)]``; ``stop``: a callable, true when the trial
    should stop (checked between runs; raises :class:`Stopped`); ``starts``: ``"listed"``
    (the rooms' own starts, as ``compare`` runs them) or ``"random"`` (each run from
    :func:`sim.tune.starts.pose` of its seed: never an evaluation's start).
    """
    from sim import compare
    from sim.engine import get_engine

    runs, scens = plan_trial(controller, settings, scenario_specs, seeds, seed, duration,
                             starts)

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
    if task.get("swarm"):  # several robots in one room: every robot scored
        from sim.tune.team import simulate_team

        check_seed(task["seed"])  # as plan_trial checks a single robot's trial
        check_rooms(specs)

        def check():
            if stop is not None and stop():
                raise Stopped()

        results = simulate_team(task, _scenarios(specs), check)
    else:
        results = simulate(task["controller"], task["settings"], specs, task["seeds"],
                           task["seed"], task["duration"], task["engine"], stop,
                           task["starts"])
    out = judge(results, [n for n, _ in specs], task["duration"], task["objective"],
                task["min_reach"], task["min_retention"])
    return _with_summaries(task, results, specs, {
        "score": out["value"], "scenarios": out["scenarios"],
        "constraints": out["constraints"], "violation": out["violation"],
        "seconds": time.perf_counter() - t0, "engine": task["engine"]})


def _with_summaries(task, results, specs, out):
    """``out``, and with ``task["summaries"]`` each room's :func:`sim.compare.summarize` of the
    trial's runs (its intervals: what the validation's dominance check needs) as
    ``out["summaries"]``."""
    if task.get("summaries"):
        from sim.compare import summarize

        out["summaries"] = {
            name: summarize([r for r in results if r["scenario"] == name], task["seed"], name,
                            task["controller"]) for name, _ in specs}
    return out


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
    swarm = any(task.get("swarm") for task in tasks)
    if swarm:  # several robots in one room: the batch swarm, every robot scored
        from sim.batch_swarm import run_swarm_jobs as engine
        from sim.swarm_stats import flat_robots
        from sim.tune.team import team_jobs
    else:
        engine = get_engine("batch")
    for task in tasks:
        specs = [(name, dict(s)) for name, s in task["scenarios"]]
        if swarm:
            check_seed(task["seed"])  # as plan_trial checks a single robot's trial
            check_rooms(specs)
            runs = team_jobs(task, _scenarios(specs))
        else:
            runs, _ = plan_trial(task["controller"], task["settings"], specs, task["seeds"],
                                 task["seed"], task["duration"], task["starts"])
        spans.append((len(jobs), len(jobs) + len(runs)))
        plans.append((specs, runs))
        jobs += runs
    failure = None
    try:
        results = engine(jobs)
    except RunFailed as e:  # only the trials with a failed run fail
        results, failure = e.results, e
    seconds = (time.perf_counter() - t0) / max(1, len(tasks))
    out = []
    for task, (lo, hi), (specs, runs) in zip(tasks, spans, plans):
        if any(r is None for r in results[lo:hi]):
            out.append(failure)
            continue
        if swarm:
            mine = flat_robots(results[lo:hi])
        else:
            mine = [dict(r, controller=job.controller) for r, job in zip(results[lo:hi], runs)]
        judged = judge(mine, [n for n, _ in specs], task["duration"], task["objective"],
                       task["min_reach"], task["min_retention"])
        out.append(_with_summaries(task, mine, specs, {
            "score": judged["value"], "scenarios": judged["scenarios"],
            "constraints": judged["constraints"], "violation": judged["violation"],
            "seconds": seconds, "engine": "batch"}))
    return out


def make_task(controller, settings, scenario_specs, seeds, seed, duration, engine=None,
              objective=DEFAULT_OBJECTIVE, min_reach=None, min_retention=None, starts="random",
              swarm=None, summaries=False):
    """The plain dict :func:`evaluate` takes (picklable, sent to workers); ``engine`` None:
    :func:`engine_for` the trial's size; the objective and its bounds are checked
    (:func:`check_objective`); ``swarm``: several robots in one room
    (``{"robots", "share", "team", "network"}``, :mod:`sim.tune.team`, whose robots are
    placed as ``sim --robots`` places them; ``engine`` None: the scalar swarm engine);
    ``summaries``: the outcome also holds each room's summary with its intervals."""
    objective, min_reach, min_retention = check_objective(objective, min_reach, min_retention)
    _check_starts(starts)
    check_seed(seed)
    check_rooms(scenario_specs)
    if swarm:
        from minitaxis.sharing import check_team

        check_team(swarm["share"], swarm["robots"])
        engine = engine or "scalar"
    elif engine is None:
        engine = engine_for(controller, runs_per_trial(scenario_specs, seeds))
    return {"controller": controller, "settings": dict(settings),
            "scenarios": [[n, dict(s)] for n, s in scenario_specs], "seeds": seeds,
            "seed": seed, "duration": float(duration), "engine": engine,
            "objective": objective, "min_reach": min_reach, "min_retention": min_retention,
            "starts": starts, "swarm": dict(swarm) if swarm else None,
            "summaries": bool(summaries)}
